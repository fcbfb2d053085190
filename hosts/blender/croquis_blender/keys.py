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
    kind = "LINEAR" if slopes is None else "BEZIER"
    for i in range(values.shape[1]):
        fc = existing.get(i)
        if fc is None:
            path = f'pose.bones["{_quoted(pb.name)}"].{prop}'
            fc = action.fcurves.new(path, index=i, action_group=pb.name)
            guards = [(first - 1, static[i]), (last + 1, static[i])]
        else:
            guards = _guards(fc, first, last)
        points = fc.keyframe_points
        keyed = _co(points)[:, 0]
        inside = np.nonzero((first - SAME_FRAME <= keyed) & (keyed <= last + SAME_FRAME))[0]
        # From the last: removing a key moves the ones after it.
        for j in inside[::-1]:
            points.remove(points[int(j)], fast=True)
        added = [(g, v, "LINEAR") for g, v in guards]
        added += [(f, values[k, i], kind) for k, f in enumerate(frames)]
        start = len(points)
        points.add(len(added))
        co = _co(points)
        co[start:] = [(f, v) for f, v, _ in added]
        points.foreach_set("co", co.ravel())
        for side, shift in (("handle_left", -1.0), ("handle_right", 1.0)):
            h = _co(points, side)
            h[start:] = co[start:] + [shift, 0.0]
            points.foreach_set(side, h.ravel())
        for j, (_, _, interpolation) in enumerate(added):
            points[start + j].interpolation = interpolation
        fc.update()
        if slopes is not None:
            _handles(fc, frames, values[:, i], slopes[:, :, i])


def _co(points, attribute="co"):
    out = np.empty(2 * len(points))
    points.foreach_get(attribute, out)
    return out.reshape(-1, 2)


def _guards(fc, first, last):
    """Old values just outside the interval, where the curve has no key
    but its keys reach."""
    keyed = _co(fc.keyframe_points)[:, 0]
    if len(keyed) == 0:
        return []
    lo, hi = keyed.min(), keyed.max()
    return [
        (g, fc.evaluate(g))
        for g in (first - 1, last + 1)
        if lo <= g <= hi and np.abs(keyed - g).min() > SAME_FRAME
    ]


def _handles(fc, frames, values, slopes):
    """FREE handles at a third of each span with Croquis's slopes."""
    points = fc.keyframe_points
    keyed = _co(points)[:, 0]
    for k, frame in enumerate(frames):
        j = int(np.searchsorted(keyed, frame))
        kp = points[j]
        left = frame - keyed[j - 1] if j > 0 else 1.0
        right = keyed[j + 1] - frame if j + 1 < len(keyed) else 1.0
        kp.handle_left_type = kp.handle_right_type = "FREE"
        kp.handle_left = (frame - left / 3, values[k] - slopes[k, 0] * left / 3)
        kp.handle_right = (frame + right / 3, values[k] + slopes[k, 1] * right / 3)


def _quoted(name):
    return name.replace("\\", "\\\\").replace('"', '\\"')
