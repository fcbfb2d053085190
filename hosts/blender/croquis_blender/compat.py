"""Everything that differs between the Blender lines the add-on supports
(4.2 LTS, 4.5 LTS, 5.0), in one place; the other modules call these and
never test a version.

- Actions: legacy (one list of F-curves, 4.2) or layered (4.4+: slots,
  layers, strips, channelbags; the legacy ``Action.fcurves`` is gone in
  5.0). An armature plays the channelbag of the slot assigned to it.
- Bone selection: ``Bone.select`` up to 4.5, ``PoseBone.select`` in 5.0.
- Strokes: annotations are ``Scene.grease_pencil`` up to 4.5 and
  ``Scene.annotation`` in 5.0; Grease Pencil objects are type
  ``GPENCIL`` (frames of strokes, 4.2) or ``GREASEPENCIL`` (v3, 4.3+:
  layers of drawings, points with ``position``).
"""

import bpy
import numpy as np

from .errors import MappingError

LAYERED_ACTIONS = hasattr(bpy.types, "ActionSlot")
# The scene's annotation property.
ANNOTATION = "annotation" if "annotation" in bpy.types.Scene.bl_rna.properties else "grease_pencil"


def pose_curves(obj, action):
    """The F-curves of ``action`` that drive ``obj``: all of a legacy
    action's, a layered action's for the slot assigned to ``obj`` (none
    when no slot is)."""
    if not LAYERED_ACTIONS:
        return list(action.fcurves)
    from bpy_extras import anim_utils

    slot = obj.animation_data.action_slot if obj.animation_data else None
    bag = anim_utils.action_get_channelbag_for_slot(action, slot) if slot else None
    return list(bag.fcurves) if bag else []


def new_curve(obj, action, data_path, index, group):
    """A new F-curve of ``action`` for ``obj`` in the channel group
    ``group``; in a layered action, in the channelbag of ``obj``'s slot
    (a slot, layer and keyframe strip are made where missing)."""
    if not LAYERED_ACTIONS:
        return action.fcurves.new(data_path, index=index, action_group=group)
    bag = _channelbag(obj, action)
    fc = bag.fcurves.new(data_path, index=index)
    fc.group = bag.groups.get(group) or bag.groups.new(group)
    return fc


def _channelbag(obj, action):
    ad = obj.animation_data
    if ad.action_slot is None:
        ad.action_slot = action.slots.new(id_type="OBJECT", name=obj.name)
    layer = action.layers[0] if len(action.layers) else action.layers.new("Layer")
    strip = layer.strips[0] if len(layer.strips) else layer.strips.new(type="KEYFRAME")
    return strip.channelbag(ad.action_slot, ensure=True)


_POSE_SELECT = "select" in bpy.types.PoseBone.bl_rna.properties


def bone_selected(obj, name):
    bones = obj.pose.bones if _POSE_SELECT else obj.data.bones
    return bones[name].select


def select_bones(obj, names):
    """Selects exactly the bones ``names`` of ``obj``."""
    for b in obj.pose.bones if _POSE_SELECT else obj.data.bones:
        b.select = b.name in names


def annotation(scene):
    """The scene's annotation data (legacy Grease Pencil), or None."""
    return getattr(scene, ANNOTATION)


def object_stroke(obj, now):
    """World points ``(n, 3)`` of the last stroke of the active layer's
    drawing shown at frame ``now`` of a Grease Pencil object; None for
    any other object, or a Grease Pencil object with no stroke there."""
    if obj.type not in ("GPENCIL", "GREASEPENCIL"):
        return None
    layer = obj.data.layers.active
    if layer is None:
        return None
    if obj.type == "GPENCIL":
        return legacy_layer_stroke(layer, now, np.array(obj.matrix_world))
    if layer.parent is not None:
        raise MappingError(f"Grease Pencil layer '{layer.name}' has a parent: unparent it to draw with it")
    frame = layer.current_frame()
    if frame is None or frame.drawing is None or len(frame.drawing.strokes) == 0:
        return None
    points = frame.drawing.strokes[-1].points
    local = np.array([p.position for p in points], dtype=np.float64).reshape(-1, 3)
    matrix = np.array(obj.matrix_world) @ np.array(layer.matrix_local)
    return local @ matrix[:3, :3].T + matrix[:3, 3]


def legacy_layer_stroke(layer, now, matrix):
    """The last stroke of a legacy (annotation or 4.2 Grease Pencil)
    layer's frame shown at ``now``: the last one keyed at or before it
    (the first one before any), in world points; None if none."""
    if layer is None or len(layer.frames) == 0:
        return None
    frames = sorted(layer.frames, key=lambda f: f.frame_number)
    shown = [f for f in frames if f.frame_number <= now]
    frame = shown[-1] if shown else frames[0]
    if len(frame.strokes) == 0:
        return None
    stroke = frame.strokes[-1]
    co = np.empty(3 * len(stroke.points))
    stroke.points.foreach_get("co", co)
    return co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
