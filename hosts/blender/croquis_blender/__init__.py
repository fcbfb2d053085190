"""Croquis for Blender: redraw a bone's trajectory, pose a bodyline with a
line of action, pick a bodyline, all from strokes drawn in the viewport
(docs/blender.md)."""

import bpy

from . import operators, panel

CLASSES = (panel.CroquisSettings, panel.CROQUIS_PT_panel, *operators.CLASSES)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.croquis = bpy.props.PointerProperty(type=panel.CroquisSettings)


def unregister():
    del bpy.types.Scene.croquis
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
