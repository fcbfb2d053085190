"""Drawing live, without a window: a stroke's samples ``(x, y, t,
pressure)`` as the pen gives them, in Croquis pixels through ``camera``
(top-left, y down; ``t`` in seconds). The modal operators only turn
events into these calls; the tests make the same calls.

At the first sample the edit is set up once (the action is read, the
bone chosen); every later sample previews the whole stroke so far (the
trajectory's trail and the pose at the shown frame, what the overlay
draws); frame changes re-pose the preview; release commits, cancel
leaves the action as it was. Pen timestamps are the samples' times, so
the Drawing rhythm timing follows the pen.
"""

import croquis
import numpy as np

from . import edits, mapping
from .errors import MappingError

TOOLS = ("trajectory", "line_of_action", "pick")


class LiveStroke:
    """One stroke of a live tool (``TOOLS``) on the active armature."""

    def __init__(self, context, tool, camera):
        if tool not in TOOLS:
            raise ValueError(f"tool {tool!r} is not one of {TOOLS}")
        self.context, self.tool, self.camera = context, tool, camera
        self.samples = []
        self.edit = None
        self.frame = context.scene.frame_current
        # What the overlay draws (Blender world): the trajectory's trail
        # (frames, 3), the pose at ``frame`` (bones, 4, 4) and the picked
        # bones' names.
        self.trail = self.pose = self.picked = None
        self.score = None
        self.error = None  # why the last pen move could not be previewed
        self.timings = {"setup_ms": None, "move_ms": [], "commit_ms": None}

    @property
    def drawing(self):
        return self.edit is not None

    def press(self, x, y, t, pressure=1.0):
        """The first sample: the bone it starts on (the active one if
        within reach, else the nearest joint within reach) and the edit,
        set up once. Raises ``MappingError`` where it cannot start."""
        self.samples = [(x, y, t, pressure)]
        self.edit, self.timings["setup_ms"] = edits.timed(self._set_up, x, y)

    def _set_up(self, x, y):
        bone = self._bone_at(x, y)
        if self.tool == "trajectory":
            return edits.Trajectory(self.context, self.camera, bone)
        kind = edits.LineOfAction if self.tool == "line_of_action" else edits.Pick
        return kind(self.context, self.camera)

    def move(self, x, y, t, pressure=1.0):
        """A pen move: previews the stroke so far. A stroke Croquis cannot
        solve yet (its first samples on one pixel, say) keeps the last
        preview and says why in ``error``; release reports it."""
        if not self.drawing:
            return
        self.samples.append((x, y, t, pressure))
        try:
            _, ms = edits.timed(self._preview)
        except croquis.CroquisError as e:
            self.error = e
            return
        self.error = None
        self.timings["move_ms"].append(ms)

    def frame_changed(self, frame):
        """The timeline moved: a pending trajectory preview is shown at
        ``frame`` (a line of action keeps the frame it was drawn at)."""
        self.frame = frame
        if self.tool == "trajectory" and self.trail is not None:
            self.pose = self.edit.pose(frame)

    def release(self):
        """Commits the stroke (one undo step for the operator); returns
        what the edit's ``commit`` returns. A stroke of one sample, or one
        Croquis cannot solve, is an error: the preview is dropped and
        nothing is written."""
        if not self.drawing:
            raise MappingError("no stroke: press to draw")
        if len(self.samples) < 2:
            self.cancel()
            raise MappingError("a stroke of one point: draw a line")
        stroke = self.stroke()
        try:
            if self.tool == "trajectory":
                if self.trail is None or self.error is not None:
                    self.edit.preview(stroke)  # the whole stroke, or its error
                out, ms = edits.timed(self.edit.commit)
            else:
                out, ms = edits.timed(self.edit.commit, stroke)
        except Exception:
            self.cancel()
            raise
        self.timings["commit_ms"] = ms
        self.edit = None
        return out

    def cancel(self):
        """Drops the preview; the action is as it was."""
        if self.tool == "trajectory" and self.edit is not None:
            self.edit.cancel()
        self.edit = None
        self.trail = self.pose = self.picked = None

    def stroke(self):
        """The samples as a Croquis stroke ``(n, 3)``: pixels and seconds
        since the first sample."""
        s = np.array(self.samples, dtype=np.float64)
        return np.column_stack([s[:, :2], s[:, 2] - s[0, 2]])

    def _preview(self):
        stroke = self.stroke()
        if self.tool == "trajectory":
            self.edit.preview(stroke)
            self.trail = self.edit.trail()
            self.pose = self.edit.pose(self.frame)
        elif self.tool == "line_of_action":
            self.pose = self.edit.preview(stroke)
        else:
            self.picked, self.score = self.edit.preview(stroke)

    def _bone_at(self, x, y):
        """The bone a stroke starting at ``(x, y)`` is for: the active
        pose bone if its head is within the reach, else the bone whose
        head is nearest, within the reach."""
        obj = self.context.object
        if obj is None or obj.type != "ARMATURE":
            raise MappingError("select an armature in pose mode")
        shown = obj.evaluated_get(self.context.evaluated_depsgraph_get())
        world = np.array(shown.matrix_world)
        names = [pb.name for pb in shown.pose.bones]
        heads = np.array([pb.head for pb in shown.pose.bones]).reshape(-1, 3) @ world[:3, :3].T + world[:3, 3]
        px = self.camera.project(heads @ mapping.Y_UP[:3, :3].T)
        distance = np.linalg.norm(px - [x, y], axis=1)
        distance[np.isnan(distance)] = np.inf
        reach = self.context.scene.croquis.reach
        active = self.context.active_pose_bone
        if active is not None and distance[names.index(active.name)] <= reach:
            return active.name
        nearest = int(np.argmin(distance))
        if distance[nearest] > reach:
            raise MappingError(
                f"the stroke starts off every bone: start within {reach:g} px of a joint")
        return names[nearest]
