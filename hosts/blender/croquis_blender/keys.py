"""Writing a committed Croquis edit back into a Blender action.

Only the channels Croquis changed are touched, and only inside the edit
interval: their keys in ``[first, last]`` are replaced by Croquis's reduced
keys, and a guard key holding the old value is put at ``first - 1`` and
``last + 1`` (where the curve had none), so every frame outside the
interval evaluates as before. Rotations are keyed LINEAR (Blender blends
quaternion components; Croquis slerps: the two agree to well under a
pixel between keys a few frames apart); locations and scales are Bézier
keys with FREE handles at a third of each span, which is Croquis's Hermite
cubic exactly.
"""

import mathutils
import numpy as np

from .mapping import basis_from_rows, channel_curves, continuous, qconj, qrot

# Keyframe point attributes, rewritten as whole arrays (foreach_get/set):
# per-key calls would each move every key after the one touched.
ATTRIBUTES = {
    "co": (2, np.float32), "handle_left": (2, np.float32), "handle_right": (2, np.float32),
    "interpolation": (1, np.int32), "handle_left_type": (1, np.int32),
    "handle_right_type": (1, np.int32), "easing": (1, np.int32), "back": (1, np.float32),
    "amplitude": (1, np.float32), "period": (1, np.float32), "type": (1, np.int32),
}
# Raw enum values: interpolation LINEAR / BEZIER, handle type FREE.
LINEAR, BEZIER, FREE = 1, 2, 0
# A new key's other attributes: Blender's defaults (easing AUTO, back,
# amplitude, period of the elastic/back easings, type KEYFRAME).
DEFAULTS = {"easing": 0, "back": 1.70158, "amplitude": 0.8, "period": 4.1, "type": 0}

# Blender treats keys this close (in frames) as one (BEZT_BINARYSEARCH_THRESH);
# imported keys often sit a hair off whole frames (glTF seconds × fps).
SAME_FRAME = 0.01


def write_back(obj, action, rest, session, character, first, last):
    """Writes the character's last edit into ``action``; returns the keys
    written."""
    names = session.controllers(character)
    curves = channel_curves(action)
    written = 0
    for controller, channels in session.edited_channels(character).items():
        bone = rest.names.index(names[controller])
        pb = obj.pose.bones[bone]
        for channel in channels:
            keys = session.keys_between(character, controller, first, last, [channel])
            frames = keys["frames"].astype(np.float64)
            if len(frames) == 0:
                continue
            loc, quat, scl = basis_from_rows(rest, bone, keys["locals"])
            if channel == "translation":
                if rest.connected[bone]:
                    continue
                inv = np.broadcast_to(qconj(rest.q[bone]), (len(frames), 2, 4))
                slopes = qrot(inv, keys["translation_slopes"].astype(np.float64))
                _write(action, curves, pb, "location", frames, loc, slopes, (first, last))
            elif channel == "scale":
                slopes = keys["scale_slopes"].astype(np.float64)
                _write(action, curves, pb, "scale", frames, scl, slopes, (first, last))
            else:
                prop, values = _rotation(pb, curves, quat, first)
                _write(action, curves, pb, prop, frames, values, None, (first, last))
            written += len(frames)
    return written


def _rotation(pb, curves, quat, first):
    """The rotation keys in the bone's own rotation mode."""
    mode = pb.rotation_mode
    if mode == "QUATERNION":
        before = _value_at(pb, curves, "rotation_quaternion", 4, first - 1)
        return "rotation_quaternion", continuous(quat, before)
    if mode == "AXIS_ANGLE":
        out = []
        for q in quat:
            axis, angle = mathutils.Quaternion(q).to_axis_angle()
            out.append([angle, *axis])
        return "rotation_axis_angle", np.array(out)
    out, prev = [], mathutils.Euler(_value_at(pb, curves, "rotation_euler", 3, first - 1), mode)
    for q in quat:
        prev = mathutils.Quaternion(q).to_euler(mode, prev)
        out.append(list(prev))
    return "rotation_euler", np.array(out)


def _value_at(pb, curves, prop, size, frame):
    value = np.array(getattr(pb, prop), dtype=np.float64)
    for i, fc in curves.get((pb.name, prop), {}).items():
        if i < size:
            value[i] = fc.evaluate(frame)
    return value


def _write(action, curves, pb, prop, frames, values, slopes, interval):
    first, last = interval
    static = np.array(getattr(pb, prop), dtype=np.float64)
    existing = curves.get((pb.name, prop), {})
    for i in range(values.shape[1]):
        fc = existing.get(i)
        if fc is None:
            path = f'pose.bones["{_quoted(pb.name)}"].{prop}'
            fc = action.fcurves.new(path, index=i, action_group=pb.name)
            guards = [(first - 1, static[i]), (last + 1, static[i])]
        else:
            guards = _guards(fc, first, last)
        new = [(f, v, LINEAR, 0.0, 0.0) for f, v in guards]
        for k, f in enumerate(frames):
            ins, outs = (0.0, 0.0) if slopes is None else slopes[k, :, i]
            new.append((f, values[k, i], LINEAR if slopes is None else BEZIER, ins, outs))
        _replace_inside(fc.keyframe_points, sorted(new), first, last)
        fc.update()


def _replace_inside(points, new, first, last):
    """Replaces the keys in ``[first, last]`` by ``new`` (frame, value,
    interpolation, slope in, slope out), frame-sorted, rewriting the point
    arrays once."""
    old = {a: _array(points, a) for a in ATTRIBUTES}
    keyed = old["co"][:, 0]
    keep = ~((first - SAME_FRAME <= keyed) & (keyed <= last + SAME_FRAME))
    frames = np.array([n[0] for n in new], dtype=np.float64)
    at = np.searchsorted(keyed[keep], frames)
    count = int(keep.sum()) + len(new)
    out = {}
    for a, (width, dtype) in ATTRIBUTES.items():
        fresh = np.zeros((len(new), width), dtype=dtype)
        if a in DEFAULTS:
            fresh[:] = DEFAULTS[a]
        out[a] = np.insert(old[a][keep], at, fresh, axis=0)
    slots = at + np.arange(len(new))
    all_frames = out["co"][:, 0].astype(np.float64)
    for (frame, value, interpolation, ins, outs), j in zip(new, slots):
        left = frame - all_frames[j - 1] if j > 0 else 1.0
        right = all_frames[j + 1] - frame if j + 1 < count else 1.0
        out["co"][j] = frame, value
        out["handle_left"][j] = frame - left / 3, value - ins * left / 3
        out["handle_right"][j] = frame + right / 3, value + outs * right / 3
        out["interpolation"][j] = interpolation
        out["handle_left_type"][j] = out["handle_right_type"][j] = FREE
    if count > len(points):
        points.add(count - len(points))
    while len(points) > count:
        points.remove(points[len(points) - 1], fast=True)
    for a, values in out.items():
        points.foreach_set(a, values.ravel())


def _array(points, attribute):
    width, dtype = ATTRIBUTES[attribute]
    out = np.empty(width * len(points), dtype=dtype)
    points.foreach_get(attribute, out)
    return out.reshape(-1, width)


def _guards(fc, first, last):
    """Old values just outside the interval, where the curve has no key
    but its keys reach."""
    keyed = _array(fc.keyframe_points, "co")[:, 0]
    if len(keyed) == 0:
        return []
    lo, hi = keyed.min(), keyed.max()
    return [
        (g, fc.evaluate(g))
        for g in (first - 1, last + 1)
        if lo <= g <= hi and np.abs(keyed - g).min() > SAME_FRAME
    ]


def _quoted(name):
    return name.replace("\\", "\\\\").replace('"', '\\"')
