"""Blender armatures <-> Croquis rigs and clips, with NumPy only.

Conventions (docs/blender.md):
- One Croquis controller per pose bone, at the bone's head, with the
  bone's own rest frame (``bone.matrix_local``), so a controller's local
  transform is ``rel_rest @ matrix_basis`` where ``rel_rest`` is the bone's
  rest relative to its parent's. Bone rests are rigid (Blender keeps no
  scale in them), so this splits into translation, rotation and scale
  exactly.
- Croquis's world is Y up, Blender's Z up: ``Y_UP`` maps Blender world
  coordinates to Croquis's, and it is put above the armature's object
  matrix (the rig's root parent) and below the camera.
- Quaternions are ``w x y z`` on Blender's side, ``x y z w`` in Croquis
  transform rows ``tx ty tz qx qy qz qw sx sy sz``.
"""

import re

import numpy as np

from . import compat
from .errors import MappingError

# Blender (x, y, z) -> Croquis (x, z, -y).
Y_UP = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)
TO_BLENDER = Y_UP.T  # its inverse (a rotation)

CHANNEL = re.compile(r'^pose\.bones\["((?:[^"\\]|\\.)*)"\]\.(location|rotation_quaternion|rotation_euler|rotation_axis_angle|scale)$')


# Quaternions, w x y z, vectorised over leading axes.

def qmul(a, b):
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def qconj(q):
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def qrot(q, v):
    """Rotates vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4)."""
    p = np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], axis=-1)
    return qmul(qmul(q, p), qconj(q))[..., 1:]


def qnormalize(q):
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def matrix_to_quat(m):
    """Unit quaternions of rotation matrices (..., 3, 3)."""
    m = np.asarray(m, dtype=np.float64)
    t = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cands = np.stack([
        np.stack([1 + t, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
        np.stack([m[..., 2, 1] - m[..., 1, 2], 1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2], m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1),
        np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2], m[..., 1, 2] + m[..., 2, 1]], -1),
        np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1], 1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2]], -1),
    ], axis=-2)
    # The candidate with the largest norm is the well-conditioned one.
    best = np.argmax(np.linalg.norm(cands, axis=-1), axis=-1)
    q = np.take_along_axis(cands, best[..., None, None], axis=-2)[..., 0, :]
    q = qnormalize(q)
    return np.where(q[..., :1] < 0, -q, q)


def rigid_inverse(m):
    """Inverses of rigid 4x4 matrices (..., 4, 4), such as bone rests
    (one vectorised transpose: ``np.linalg.inv`` per matrix costs
    milliseconds when NumPy's BLAS threads compete for the cores)."""
    out = np.zeros_like(m)
    rt = np.swapaxes(m[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rt, m[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def euler_to_quat(angles, order):
    """Quaternions of Blender Euler angles (..., 3) in ``order`` (e.g. 'XYZ':
    X is applied first)."""
    axes = {"X": 0, "Y": 1, "Z": 2}
    q = None
    for axis in order:
        a = angles[..., axes[axis]]
        r = np.zeros(a.shape + (4,))
        r[..., 0] = np.cos(a / 2)
        r[..., 1 + axes[axis]] = np.sin(a / 2)
        q = r if q is None else qmul(r, q)
    return q


def axis_angle_to_quat(aa):
    angle, axis = aa[..., 0], aa[..., 1:]
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    axis = np.where(norm > 0, axis / np.where(norm > 0, norm, 1), [0.0, 1.0, 0.0])
    return np.concatenate([np.cos(angle / 2)[..., None], axis * np.sin(angle / 2)[..., None]], axis=-1)


def rows(t, q_wxyz, s):
    """Croquis transform rows from translations, w-first quaternions, scales."""
    return np.concatenate([t, q_wxyz[..., 1:], q_wxyz[..., :1], s], axis=-1).astype(np.float32)


def check_bones(obj):
    for b in obj.data.bones:
        if not b.use_inherit_rotation or b.inherit_scale != "FULL" or not b.use_local_location:
            raise MappingError(
                f"bone '{b.name}': Croquis maps bones that inherit rotation and scale "
                "fully and use local location (the Blender defaults)"
            )


class Rest:
    """The armature's bones in pose-bone order and their relative rests."""

    def __init__(self, obj):
        check_bones(obj)
        self.names = [pb.name for pb in obj.pose.bones]
        index = {n: i for i, n in enumerate(self.names)}
        self.parents = [index[pb.parent.name] if pb.parent else -1 for pb in obj.pose.bones]
        self.connected = np.array([pb.bone.use_connect for pb in obj.pose.bones])
        bones = np.array([np.array(pb.bone.matrix_local) for pb in obj.pose.bones])
        rel = bones.copy()
        child = np.array(self.parents) >= 0
        rel[child] = rigid_inverse(bones[np.array(self.parents)[child]]) @ bones[child]
        self.t = rel[:, :3, 3]
        self.q = matrix_to_quat(rel[:, :3, :3])
        self.root = Y_UP @ np.array(obj.matrix_world)

    def rows(self):
        return rows(self.t, self.q, np.ones_like(self.t))


def quoted(name):
    """A bone name as it is quoted inside an F-curve's data path."""
    return name.replace("\\", "\\\\").replace('"', '\\"')


def channel_curves(obj, action):
    """``{(bone, property): {index: fcurve}}`` of the pose channels by
    which ``action`` drives ``obj``."""
    out = {}
    for fc in compat.pose_curves(obj, action):
        m = CHANNEL.match(fc.data_path)
        if m:
            bone = m.group(1).replace('\\"', '"')
            out.setdefault((bone, m.group(2)), {})[fc.array_index] = fc
    return out


def key_array(points, attribute="co"):
    """``(n, 2)`` float32 pairs of keyframe points (float32: Blender's
    foreach fast path)."""
    out = np.empty(2 * len(points), dtype=np.float32)
    points.foreach_get(attribute, out)
    return out.reshape(-1, 2)


# One evaluation costs about as much as reading this many keys.
EVALUATED = 20


def curve_values(fc, frames):
    """An F-curve at whole ``frames``: its keys' values where it has a key
    at every one of them (baked curves), else Blender's evaluation (also
    for a few frames of a long curve, where reading every key would cost
    more)."""
    evaluate = fc.evaluate
    if len(frames) * EVALUATED < len(fc.keyframe_points):
        return [evaluate(x) for x in frames]
    co = key_array(fc.keyframe_points)
    at = np.searchsorted(co[:, 0], frames)
    if len(co) and (at < len(co)).all() and np.array_equal(co[np.minimum(at, len(co) - 1), 0], frames):
        return co[at, 1]
    return [evaluate(x) for x in frames]


def sample(obj, curves, first, last, bones=None):
    """Local transforms ``(frames, bones, 10)`` of ``obj`` driven by the
    pose ``curves`` (``channel_curves``) at the whole frames
    ``first..last``, evaluated by Blender's own F-curves (a channel without a curve keeps the pose bone's value).
    With ``bones`` (names), only those bones' curves are read; the others
    hold their current pose (what a tool that moves nothing else needs)."""
    rest = Rest(obj)
    frames = np.arange(first, last + 1, dtype=np.float64)
    n, f = len(rest.names), len(frames)

    def channel(pb, prop, size):
        static = np.array(getattr(pb, prop), dtype=np.float64)
        values = np.repeat(static[None], f, axis=0)
        if bones is not None and pb.name not in bones:
            return values
        for i, fc in curves.get((pb.name, prop), {}).items():
            if i < size:
                values[:, i] = curve_values(fc, frames)
        return values

    loc = np.zeros((f, n, 3))
    rot = np.zeros((f, n, 4))
    scl = np.zeros((f, n, 3))
    for b, pb in enumerate(obj.pose.bones):
        loc[:, b] = 0.0 if rest.connected[b] else channel(pb, "location", 3)
        scl[:, b] = channel(pb, "scale", 3)
        mode = pb.rotation_mode
        if mode == "QUATERNION":
            rot[:, b] = qnormalize(channel(pb, "rotation_quaternion", 4))
        elif mode == "AXIS_ANGLE":
            rot[:, b] = axis_angle_to_quat(channel(pb, "rotation_axis_angle", 4))
        else:
            rot[:, b] = euler_to_quat(channel(pb, "rotation_euler", 3), mode)
    t = rest.t[None] + qrot(np.broadcast_to(rest.q, rot.shape), loc)
    q = qmul(np.broadcast_to(rest.q, rot.shape), rot)
    return rest, rows(t, q, scl)


def basis_from_rows(rest, bone, local_rows):
    """``matrix_basis`` parts (location, w-first quaternion, scale) of
    Croquis local rows of one bone."""
    t, q = local_rows[:, :3].astype(np.float64), local_rows[:, 3:7].astype(np.float64)
    q = np.concatenate([q[:, 3:], q[:, :3]], axis=1)
    inv = np.broadcast_to(qconj(rest.q[bone]), q.shape)
    loc = qrot(inv, t - rest.t[bone])
    return loc, qmul(inv, q), local_rows[:, 7:10].astype(np.float64)


def continuous(quats, before=None):
    """Flips signs so that each quaternion lies in the hemisphere of the
    one before (Blender interpolates quaternion components)."""
    out = quats.copy()
    prev = before
    for i in range(len(out)):
        if prev is not None and np.dot(prev, out[i]) < 0:
            out[i] = -out[i]
        prev = out[i]
    return out
