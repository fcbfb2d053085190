"""A Blender armature and action from a Croquis character (files
Blender's own importers read differently or not at all)."""

import math

import bpy
import numpy as np

from . import compat
from .mapping import TO_BLENDER, matrix_to_quat, quoted

MIN_BONE = 1e-3


def _fk(rest_rows, parents, root):
    """World matrices of transform rows (parents come first)."""
    out = np.zeros((len(parents), 4, 4))
    for i, (r, p) in enumerate(zip(rest_rows, parents)):
        x, y, z, w = r[3:7]
        m = np.eye(4)
        m[:3, :3] = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]) * r[7:10]
        m[:3, 3] = r[:3]
        out[i] = (out[p] if p >= 0 else root) @ m
    return out


def build(context, session, character, name):
    """Creates the armature object ``name`` with one bone per controller
    (heads at the rest joints, tails toward the children) and an action
    keyed at every frame of the character's clip; returns the object."""
    names, parents = session.controllers(character), session.parents(character)
    (lo, hi), fps = session.frame_range(character)
    first, last = int(math.floor(lo)), int(math.ceil(hi))
    rest = TO_BLENDER @ _fk(session.rest(character), parents, session.root(character))
    heads = rest[:, :3, 3]
    children = [[c for c, p in enumerate(parents) if p == i] for i in range(len(names))]

    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    context.scene.collection.objects.link(obj)
    context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    edit = []
    for i, n in enumerate(names):
        b = arm.edit_bones.new(n)
        tail = heads[children[i]].mean(axis=0) if children[i] else None
        if tail is None or np.linalg.norm(tail - heads[i]) < MIN_BONE:
            up = rest[i, :3, 1] / max(np.linalg.norm(rest[i, :3, 1]), 1e-9)
            parent_len = np.linalg.norm(heads[i] - heads[parents[i]]) if parents[i] >= 0 else 0.1
            tail = heads[i] + up * max(0.3 * parent_len, 10 * MIN_BONE)
        b.head, b.tail = heads[i], tail
        edit.append(b)
    for i, p in enumerate(parents):
        if p >= 0:
            edit[i].parent = edit[p]
    bpy.ops.object.mode_set(mode="OBJECT")

    bones = np.array([np.array(arm.bones[n].matrix_local) for n in names])
    offset = np.linalg.inv(rest) @ bones  # controller frame -> bone frame
    frames = np.arange(first, last + 1)
    world = np.stack([session.pose_at(character, float(f)) for f in frames]).astype(np.float64)
    pose = TO_BLENDER @ world @ offset
    basis = np.empty_like(pose)
    for i, p in enumerate(parents):
        rel = bones[i] if p < 0 else np.linalg.inv(bones[p]) @ bones[i]
        above = pose[:, p] if p >= 0 else np.eye(4)
        basis[:, i] = np.linalg.inv(rel) @ np.linalg.inv(above) @ pose[:, i]
    scale = np.linalg.norm(basis[:, :, :3, :3], axis=-2)
    quat = matrix_to_quat(basis[:, :, :3, :3] / scale[:, :, None, :])
    # Neighbouring keys in one hemisphere: Blender blends components.
    flips = np.einsum("fbi,fbi->fb", quat[1:], quat[:-1]) < 0
    parity = np.concatenate([np.zeros((1, len(names)), int), np.cumsum(flips, axis=0) % 2])
    quat = np.where(parity[..., None] == 1, -quat, quat)
    loc = basis[:, :, :3, 3]

    action = bpy.data.actions.new(name)
    obj.animation_data_create().action = action
    for i, n in enumerate(names):
        obj.pose.bones[n].rotation_mode = "QUATERNION"
        channels = [("rotation_quaternion", quat[:, i])]
        if np.abs(loc[:, i]).max() > 1e-6:
            channels.append(("location", loc[:, i]))
        if np.abs(scale[:, i] - 1).max() > 1e-6:
            channels.append(("scale", scale[:, i]))
        for prop, values in channels:
            for axis in range(values.shape[1]):
                fc = compat.new_curve(obj, action, f'pose.bones["{quoted(n)}"].{prop}', axis, n)
                fc.keyframe_points.add(len(frames))
                co = np.empty(2 * len(frames))
                co[0::2], co[1::2] = frames, values[:, axis]
                fc.keyframe_points.foreach_set("co", co)
                fc.update()
    scene = context.scene
    scene.render.fps = max(1, round(fps))
    scene.frame_start, scene.frame_end = first, last
    return obj
