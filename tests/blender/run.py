"""The Blender tests in one Blender (scripts/test_blender.sh runs this in
each PyPI ``bpy`` build):

    BLENDER_USER_RESOURCES=DIR python tests/blender/run.py ZIP

installs the extension zip through Blender's own installer, runs the
button tools' tests (test_addon.py), then the live tools' (test_live.py);
exits non-zero on any failed check or error.
"""

import pathlib
import sys
import time
import traceback

sys.path.insert(0, str(pathlib.Path(__file__).parent))

import bpy  # noqa: E402

import helpers  # noqa: E402
import test_addon  # noqa: E402
import test_live  # noqa: E402

start = time.perf_counter()
try:
    helpers.install(pathlib.Path(sys.argv[1]).resolve())
    cmu = test_addon.run()
    test_live.run(cmu)
except Exception:
    traceback.print_exc()
    sys.exit(1)
version = bpy.app.version_string
if helpers.FAILURES:
    print(f"{len(helpers.FAILURES)} failure(s) on Blender {version}:")
    for failure in helpers.FAILURES:
        print(f"  {failure}")
    sys.exit(1)
print(f"all Blender checks passed on {version} in {time.perf_counter() - start:.1f} s")
