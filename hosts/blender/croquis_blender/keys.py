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

from . import compat
from .mapping import basis_from_rows, continuous, quoted, qconj, qrot

# Keyframe point attributes, moved as whole arrays (foreach_get/set) when a
# curve gains keys. A curve that loses keys loses them by removal, which
# moves every attribute of the keys after them, and then rewrites only
# WRITTEN (easing, back, amplitude and period, which LINEAR and BEZIER keys
# never read, and selection stay as they were on the reused keys).
ATTRIBUTES = {
    "co": (2, np.float32), "handle_left": (2, np.float32), "handle_right": (2, np.float32),
    "interpolation": (1, np.int32), "handle_left_type": (1, np.int32),
    "handle_right_type": (1, np.int32), "easing": (1, np.int32), "back": (1, np.float32),
    "amplitude": (1, np.float32), "period": (1, np.float32), "type": (1, np.int32),
    "select_control_point": (1, bool), "select_left_handle": (1, bool), "select_right_handle": (1, bool),
}
WRITTEN = ("co", "handle_left", "handle_right", "interpolation", "handle_left_type", "handle_right_type", "type")
# Raw enum values: interpolation LINEAR / BEZIER, handle type FREE.
LINEAR, BEZIER, FREE = 1, 2, 0
# A new key's other attributes: Blender's defaults (easing AUTO, back,
# amplitude, period of the elastic/back easings, type KEYFRAME).
DEFAULTS = {"easing": 0, "back": 1.70158, "amplitude": 0.8, "period": 4.1, "type": 0}

# Blender treats keys this close (in frames) as one (BEZT_BINARYSEARCH_THRESH);
# imported keys often sit a hair off whole frames (glTF seconds × fps).
SAME_FRAME = 0.01


def write_back(obj, action, curves, rest, session, character, first, last):
    """Writes the character's last edit into ``action``, whose pose
    curves are ``curves`` (``channel_curves``); returns the keys written."""
    names = session.controllers(character)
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
                _write(obj, action, curves, pb, "location", frames, loc, slopes, (first, last))
            elif channel == "scale":
                slopes = keys["scale_slopes"].astype(np.float64)
                _write(obj, action, curves, pb, "scale", frames, scl, slopes, (first, last))
            else:
                prop, values = _rotation(pb, curves, quat, first)
                _write(obj, action, curves, pb, prop, frames, values, None, (first, last))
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


def _write(obj, action, curves, pb, prop, frames, values, slopes, interval):
    first, last = interval
    static = np.array(getattr(pb, prop), dtype=np.float64)
    existing = curves.get((pb.name, prop), {})
    for i in range(values.shape[1]):
        fc = existing.get(i)
        if fc is None:
            path = f'pose.bones["{quoted(pb.name)}"].{prop}'
            fc = compat.new_curve(obj, action, path, i, pb.name)
        keyed = _array(fc.keyframe_points, "co")[:, 0].astype(np.float64)
        if len(keyed) == 0:
            guards = [(first - 1, static[i]), (last + 1, static[i])]
        else:
            guards = _guards(fc, keyed, first, last)
        new = [(f, v, LINEAR, 0.0, 0.0) for f, v in guards]
        for k, f in enumerate(frames):
            ins, outs = (0.0, 0.0) if slopes is None else slopes[k, :, i]
            new.append((f, values[k, i], LINEAR if slopes is None else BEZIER, ins, outs))
        new.sort()
        inside = (first - SAME_FRAME <= keyed) & (keyed <= last + SAME_FRAME)
        if _room_in_place(keyed, inside, len(new), last):
            _replace_in_place(fc.keyframe_points, keyed, new, inside, last)
        else:
            _replace_all(fc.keyframe_points, keyed, new, inside)
        fc.update()


def _handles(new, before, after):
    """Keys ``new`` (frame, value, interpolation, slope in, slope out) as
    ``co``, ``handle_left``, ``handle_right`` rows: handles a third of
    the way to the neighbouring keys (``before`` / ``after``: the frames
    of the kept keys around them, or None), along the slopes."""
    frames = np.array([n[0] for n in new], dtype=np.float64)
    values = np.array([n[1] for n in new], dtype=np.float64)
    ins, outs = np.array([n[3] for n in new]), np.array([n[4] for n in new])
    prev = np.concatenate([[frames[0] - 1.0 if before is None else before], frames[:-1]])
    succ = np.concatenate([frames[1:], [frames[-1] + 1.0 if after is None else after]])
    left, right = (frames - prev) / 3, (succ - frames) / 3
    co = np.stack([frames, values], axis=1)
    return co, np.stack([frames - left, values - ins * left], 1), np.stack([frames + right, values + outs * right], 1)


def _neighbours(keyed, inside):
    at = np.flatnonzero(inside)
    if len(at) == 0:
        return None, None
    lo, hi = at[0], at[-1]
    return (keyed[lo - 1] if lo > 0 else None), (keyed[hi + 1] if hi + 1 < len(keyed) else None)


# Writing one key's attributes one by one costs about as much as moving
# this many keys' through the whole-curve arrays: fewer new keys than the
# curve's keys / KEY_BY_KEY are written key by key.
KEY_BY_KEY = 40
# At most this many keys are added in place, between ``last`` and
# ``last + 0.5``, spaced wider than SAME_FRAME.
MAX_ADDED_IN_PLACE = 16


def _room_in_place(keyed, inside, count, last):
    """Whether ``_replace_in_place`` can put ``count`` keys where the
    ``inside`` ones are: a sorted curve with keys in the interval, and
    few enough to add with nothing keyed just after ``last``."""
    if not inside.any() or not np.all(np.diff(keyed) >= 0):
        return False
    added = count - int(inside.sum())
    if added <= 0:
        return True
    after = keyed[(keyed > last + SAME_FRAME) & (keyed < last + 0.5 + SAME_FRAME)]
    return added <= MAX_ADDED_IN_PLACE and len(after) == 0


def _replace_in_place(points, keyed, new, inside, last):
    """The keys inside the interval become ``new`` without moving the
    other keys' attributes through Python: surplus keys are removed, and
    missing ones inserted right after the interval's run (Blender moves
    the keys after them whole); then only the attributes a LINEAR or
    BEZIER key reads are rewritten, key by key or as whole arrays,
    whichever moves less."""
    a, old = int(np.flatnonzero(inside)[0]), int(inside.sum())
    for _ in range(old - len(new)):
        points.remove(points[a], fast=True)
    added = len(new) - old
    for j in range(added):
        points.insert(last + 0.5 * (j + 1) / (added + 1), 0.0, options={"FAST"})
    co, left, right = _handles(new, *_neighbours(keyed, inside))
    if len(new) * KEY_BY_KEY < len(points):
        for j, n in enumerate(new):
            k = points[a + j]
            k.co, k.handle_left, k.handle_right = co[j], left[j], right[j]
            k.interpolation = "LINEAR" if n[2] == LINEAR else "BEZIER"
            k.handle_left_type = k.handle_right_type = "FREE"
            k.type = "KEYFRAME"
        return
    at = slice(a, a + len(new))
    out = {name: _array(points, name) for name in WRITTEN}
    out["co"][at], out["handle_left"][at], out["handle_right"][at] = co, left, right
    out["interpolation"][at, 0] = [n[2] for n in new]
    out["handle_left_type"][at] = out["handle_right_type"][at] = FREE
    out["type"][at] = DEFAULTS["type"]
    for name, values in out.items():
        points.foreach_set(name, values.ravel())


def _replace_all(points, keyed, new, inside):
    """The keys inside the interval replaced by ``new``, frame-sorted,
    rewriting every attribute array once (where ``_room_in_place`` says
    no)."""
    old = {a: _array(points, a) for a in ATTRIBUTES}
    keep = ~inside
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
    kept = keyed[keep]
    before = kept[at[0] - 1] if at[0] > 0 else None
    after = kept[at[-1]] if at[-1] < len(kept) else None
    out["co"][slots], out["handle_left"][slots], out["handle_right"][slots] = _handles(new, before, after)
    out["interpolation"][slots, 0] = [n[2] for n in new]
    out["handle_left_type"][slots] = out["handle_right_type"][slots] = FREE
    # Fewer keys: start from none (one removal per key would move the
    # whole array each time); every attribute is rewritten below.
    if count < len(points):
        points.clear()
    if count > len(points):
        points.add(count - len(points))
    for a, values in out.items():
        points.foreach_set(a, values.ravel())


def _array(points, attribute):
    width, dtype = ATTRIBUTES[attribute]
    out = np.empty(width * len(points), dtype=dtype)
    points.foreach_get(attribute, out)
    return out.reshape(-1, width)


def _guards(fc, keyed, first, last):
    """Old values just outside the interval, where the curve has no key
    but its keys reach."""
    lo, hi = keyed.min(), keyed.max()
    return [
        (g, fc.evaluate(g))
        for g in (first - 1, last + 1)
        if lo <= g <= hi and np.abs(keyed - g).min() > SAME_FRAME
    ]
