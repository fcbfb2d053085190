"""The add-on's three edits, each set up once and previewed as often as
the stroke changes: the button operators preview once with the whole
stroke, the live ones (``live.py``) at every pen move, and both commit
through the same code, so a drawn stroke and a finished one give the
same keys.

Strokes are Croquis pixels through ``camera`` (top-left, y down):
``(n, 2)``, or ``(n, 3)`` with each sample's time in seconds.
"""

import time

import croquis
import numpy as np

from . import compat, keys, mapping
from .errors import MappingError

_sessions = {}


def session(backend):
    """One resident session per backend: the runner stays warm, and each
    armature keeps its character slot."""
    if backend not in _sessions:
        _sessions[backend] = {"session": croquis.Session(backend), "characters": {}}
    return _sessions[backend]


def frame_interval(scene):
    if scene.use_preview_range:
        return scene.frame_preview_start, scene.frame_preview_end
    return scene.frame_start, scene.frame_end


def animated_armature(context):
    """The active armature, its action and the action's pose curves
    (``mapping.channel_curves``: read once per edit)."""
    obj = context.object
    if obj is None or obj.type != "ARMATURE":
        raise MappingError("select an armature in pose mode")
    ad = obj.animation_data
    if ad is None or ad.action is None:
        raise MappingError(f"armature '{obj.name}' has no animation: key it or assign an action first")
    curves = mapping.channel_curves(obj, ad.action)
    if not curves:
        raise MappingError(f"action '{ad.action.name}' keys no bone of '{obj.name}' (in its assigned slot)")
    return obj, ad.action, curves


def lock_axes(props):
    """Croquis axis locks from Blender's axes: scene axes go through the
    Y-up change (Blender Z is Croquis y); local axes are the bone's own,
    which are the controller's."""
    if props.lock_local:
        return {"x": props.lock_x, "y": props.lock_y, "z": props.lock_z, "local": True}
    return {"x": props.lock_x, "y": props.lock_z, "z": props.lock_y, "local": False}


class Edit:
    """An armature sampled into the resident session over ``first..last``
    (one character slot per armature, replaced at every set-up, since the
    user may have changed the action meanwhile); ``bones``: only these
    bones' curves are read (``mapping.sample``)."""

    def __init__(self, context, camera, first, last, bones=None):
        self.obj, self.action, self.curves = animated_armature(context)
        self.camera, self.first, self.last = camera, first, last
        scene = context.scene
        self.props = scene.croquis
        state = session(self.props.backend)
        self.rest, locals_ = mapping.sample(self.obj, self.curves, first, last, bones)
        self.s = state["session"]
        self.ch = self.s.add_sampled(
            self.rest.names, self.rest.parents, self.rest.rows(), locals_, float(first),
            scene.render.fps / scene.render.fps_base, self.rest.root, self.action.name,
            state["characters"].get(self.obj.name_full))
        state["characters"][self.obj.name_full] = self.ch
        self.names = self.s.controllers(self.ch)
        # The bones a preview poses rightly (the others hold their pose).
        self.drawn = set(self.names) if bones is None else set(bones)
        self._world = np.empty((len(self.names), 4, 4), dtype=np.float32)

    def pose(self, frame):
        """Every controller's world matrix at ``frame`` in Blender's world
        (the preview's where one is pending)."""
        self.s.pose_at(self.ch, float(frame), self._world)
        return mapping.TO_BLENDER @ self._world

    def write(self, first, last):
        return keys.write_back(self.obj, self.action, self.curves, self.rest, self.s, self.ch, first, last)


class Trajectory(Edit):
    """Redraws ``bone``'s trail over ``first..last`` (the chain follows by
    FABRIK): reads the bone and its ancestors' curves, sets up the
    session's edit."""

    def __init__(self, context, camera, bone):
        scene = context.scene
        first, last = frame_interval(scene)
        pb = context.object.pose.bones.get(bone) if context.object and context.object.pose else None
        if pb is None:
            raise MappingError(f"no bone '{bone}' in the active armature")
        # The bone's trail and its chain depend on its ancestors only.
        super().__init__(context, camera, first, last, {bone, *(b.name for b in pb.parent_recursive)})
        if not any(k[0] == bone for k in self.curves):
            raise MappingError(f"bone '{bone}' is not in action '{self.action.name}': key it first")
        self.bone, self.controller = bone, self.names.index(bone)
        props = self.props
        spec = {
            "controllers": [bone],
            "first": first,
            "last": last,
            "current": min(max(scene.frame_current, first), last),
            "follow": props.follow,
            "space": {"kind": "global"},
            "options": {
                "keep_drawing_rhythm": props.timing == "RHYTHM",
                "rdp_tolerance": props.rdp_tolerance,
                "keep_existing_keyframes": props.keep_keys,
                "allow_keyframe_addition": props.allow_key_addition,
                "lock": lock_axes(props),
            },
        }
        self.edit = self.s.trajectory_edit(self.ch, spec, camera)
        self.info = None

    def preview(self, stroke):
        self.info = self.s.preview(self.edit, stroke)
        return self.info

    def trail(self):
        """The bone's head at every frame of the interval ``(frames, 3)``,
        Blender world, as previewed."""
        out = np.empty((self.last - self.first + 1, 3), dtype=np.float32)
        world, c = self._world, self.controller
        for i, frame in enumerate(range(self.first, self.last + 1)):
            self.s.pose_at(self.ch, float(frame), world)
            out[i] = world[c, :3, 3]
        return out.astype(np.float64) @ mapping.TO_BLENDER[:3, :3].T

    def commit(self):
        """Writes the preview into the action; returns the keys written."""
        self.s.commit()
        return self.write(self.first, self.last)

    def cancel(self):
        self.s.cancel_preview()


class LineOfAction(Edit):
    """Poses the bodyline a stroke's ends choose at the current frame."""

    def __init__(self, context, camera):
        self.frame = context.scene.frame_current
        super().__init__(context, camera, self.frame, self.frame)

    def _pose_by(self, stroke):
        p = self.props
        return self.s.pose_by_stroke(self.ch, float(self.frame), self.camera, np.asarray(stroke)[:, :2],
                                     fit=p.fit_stroke, stretch=p.stretch, in_place=p.in_place)

    def preview(self, stroke):
        """The posed character's world matrices, the session left as it
        was (the pose is undone at once)."""
        self._pose_by(stroke)
        try:
            return self.pose(self.frame)
        finally:
            self.s.undo(self.ch)

    def commit(self, stroke):
        self._pose_by(stroke)
        return self.write(self.frame, self.frame)


class Pick(Edit):
    """Picks the bodyline a stroke means at the current frame."""

    def __init__(self, context, camera):
        self.frame = context.scene.frame_current
        super().__init__(context, camera, self.frame, self.frame)

    def preview(self, stroke):
        """``(bone names, score in px)`` of the bodyline ``stroke`` means."""
        pick = self.s.select(float(self.frame), self.camera, np.asarray(stroke)[:, :2])
        if pick["character"] != self.ch:
            raise MappingError("the stroke means another armature's bodyline: select that armature")
        return {self.names[i] for i in pick["controllers"]}, pick["score"]

    def commit(self, stroke):
        chosen, score = self.preview(stroke)
        compat.select_bones(self.obj, chosen)
        return chosen, score


def timed(step, *args):
    """``step(*args)`` and its duration in ms."""
    t0 = time.perf_counter()
    out = step(*args)
    return out, 1e3 * (time.perf_counter() - t0)
