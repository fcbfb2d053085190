"""Makes the ``croquis`` module importable.

Blender 4.2+ installs the wheels that ``blender_manifest.toml`` lists. A
legacy add-on (Blender 3.4, Debian's) carries the same wheel in
``wheels/``: it is unpacked once into Blender's user data and put on
``sys.path``.
"""

import pathlib
import sys
import zipfile

try:
    import croquis
except ImportError:
    import bpy

    wheels = sorted((pathlib.Path(__file__).parent / "wheels").glob("croquis-*.whl"))
    if not wheels:
        raise ImportError("the croquis wheel is missing: put it in the add-on's wheels/ folder") from None
    target = pathlib.Path(bpy.utils.user_resource("SCRIPTS", path="croquis_vendor")) / wheels[-1].stem
    if not target.exists():
        partial = target.with_name(target.name + ".partial")
        with zipfile.ZipFile(wheels[-1]) as whl:
            whl.extractall(partial)
        partial.rename(target)
    sys.path.insert(0, str(target))
    import croquis  # noqa: F401

__all__ = ["croquis"]
