"""Croquis for Blender: redraw a bone's trajectory, pose a bodyline with a
line of action, pick a bodyline, all from strokes drawn in the viewport
(docs/blender.md)."""

import bpy

from . import operators, overlay, panel

CLASSES = (panel.CroquisSettings, panel.CROQUIS_PT_panel, *operators.CLASSES)
_keymaps = []


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.croquis = bpy.props.PointerProperty(type=panel.CroquisSettings)
    keyconfig = bpy.context.window_manager.keyconfigs.addon
    if keyconfig is not None:  # None in a headless Blender
        keymap = keyconfig.keymaps.new(name="Pose", space_type="EMPTY")
        for idname, key in operators.KEYS:
            _keymaps.append((keymap, keymap.keymap_items.new(idname, key, "PRESS", shift=True, alt=True)))


def unregister():
    for keymap, item in _keymaps:
        keymap.keymap_items.remove(item)
    _keymaps.clear()
    overlay.hide()
    del bpy.types.Scene.croquis
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
