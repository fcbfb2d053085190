"""Croquis for Blender: redraw a bone's trajectory, pose a bodyline with a
line of action, pick a bodyline, all from strokes drawn in the viewport
(docs/blender.md)."""

bl_info = {
    "name": "Croquis",
    "author": "Croquis developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "3D Viewport > Sidebar > Croquis",
    "description": "Sketch-based character animation: trajectories, lines of action, bodylines",
    "category": "Animation",
}

import bpy  # noqa: E402

from . import operators, panel  # noqa: E402

CLASSES = (panel.CroquisSettings, panel.CROQUIS_PT_panel, *operators.CLASSES)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.croquis = bpy.props.PointerProperty(type=panel.CroquisSettings)


def unregister():
    del bpy.types.Scene.croquis
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
