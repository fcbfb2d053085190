"""The add-on's operators: the button tools read the last annotation or
Grease Pencil stroke (redraw a trajectory, pose with a line of action,
pick a bodyline), the live tools are drawn in the viewport (``live.py``),
and an importer reads a file through Croquis."""

import time

import bpy
import croquis
from bpy.props import StringProperty

from . import build, edits, live, overlay, view
from .errors import MappingError

ERRORS = (croquis.CroquisError, MappingError)
# Keys that move the timeline while a live stroke is drawn (the other hand
# scrubs; the overlay shows the preview at the new frame).
SCRUB = {"LEFT_ARROW", "RIGHT_ARROW", "UP_ARROW", "DOWN_ARROW"}


class CroquisOperator(bpy.types.Operator):
    """Runs ``run`` and turns every Croquis or mapping error into an error
    report, with the action untouched (nothing is written before the
    solve has succeeded)."""

    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            return self.run(context)
        except ERRORS as e:
            self.report({"ERROR"}, f"Croquis: {e}")
            return {"CANCELLED"}


def scene_stroke(context):
    """The scene camera and the last stroke's pixels through it."""
    camera = view.scene_camera(croquis, context.scene)
    return camera, view.pixels(camera, view.last_stroke(context))


def report_trajectory(operator, scene, info, written, timing):
    scene["croquis_last_timing"] = timing
    scene["croquis_last_edit"] = {"frames": info["frames"], "keys": written, "max_end_error": info["max_end_error"]}
    reach = "" if info["max_end_error"] < 1e-3 else (
        f"; the stroke is out of reach by up to {info['max_end_error']:.3g} m")
    operator.report({"INFO"}, (
        f"Croquis: {info['frames']} frames, {written} keys; " + ", ".join(
            f"{k[:-3]} {v:.1f} ms" for k, v in timing.items()) + reach))


class CROQUIS_OT_redraw_trajectory(CroquisOperator):
    """Redraw the active pose bone's trajectory with the last stroke over
    the preview range (the chain follows by FABRIK) and key the result"""

    bl_idname = "croquis.redraw_trajectory"
    bl_label = "Redraw Trajectory"

    @classmethod
    def poll(cls, context):
        return context.active_pose_bone is not None

    def run(self, context):
        t0 = time.perf_counter()
        camera, stroke = scene_stroke(context)
        edit = edits.Trajectory(context, camera, context.active_pose_bone.name)
        t1 = time.perf_counter()
        info = edit.preview(stroke)
        t2 = time.perf_counter()
        written = edit.commit()
        t3 = time.perf_counter()
        timing = {"read_ms": 1e3 * (t1 - t0), "solve_ms": 1e3 * (t2 - t1), "write_ms": 1e3 * (t3 - t2)}
        report_trajectory(self, context.scene, info, written, timing)
        return {"FINISHED"}


class CROQUIS_OT_pose_line_of_action(CroquisOperator):
    """Pose the bodyline the last stroke's ends choose with the stroke as a
    line of action, keyed at the current frame"""

    bl_idname = "croquis.pose_line_of_action"
    bl_label = "Pose With Line of Action"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.type == "ARMATURE"

    def run(self, context):
        camera, stroke = scene_stroke(context)
        edit = edits.LineOfAction(context, camera)
        written = edit.commit(stroke)
        self.report({"INFO"}, f"Croquis: posed, {written} keys at frame {edit.frame}")
        return {"FINISHED"}


class CROQUIS_OT_pick_bodyline(CroquisOperator):
    """Select the bones of the bodyline the last stroke means"""

    bl_idname = "croquis.pick_bodyline"
    bl_label = "Pick Bodyline"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.type == "ARMATURE"

    def run(self, context):
        camera, stroke = scene_stroke(context)
        chosen, score = edits.Pick(context, camera).commit(stroke)
        self.report({"INFO"}, f"Croquis: bodyline of {len(chosen)} bones, score {score:.1f} px")
        return {"FINISHED"}


class LiveOperator(bpy.types.Operator):
    """A live tool: press in the 3D viewport and draw; every pen move
    previews (the overlay shows it, the timeline scrubs it); release
    commits as one undo step; Esc or right click cancels."""

    bl_options = {"REGISTER", "UNDO", "BLOCKING"}
    tool = None

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.type == "ARMATURE"

    def invoke(self, context, event):
        # Started from the sidebar or a key: the stroke is drawn in the
        # area's main region, through its view.
        area = context.area
        region = area and next((r for r in area.regions if r.type == "WINDOW"), None)
        if area is None or area.type != "VIEW_3D" or region is None:
            self.report({"ERROR"}, "Croquis: draw in a 3D viewport")
            return {"CANCELLED"}
        self.region = region
        self.camera, self.to_pixels = view.viewport_camera(croquis, region, area.spaces.active.region_3d)
        self.live = live.LiveStroke(context, self.tool, self.camera)
        self.points = []
        overlay.show(self.live, self.points, region)
        context.window_manager.modal_handler_add(self)
        context.workspace.status_text_set(f"Croquis {self.bl_label}: press and draw; Esc or right click cancels")
        if event.type == "LEFTMOUSE" and event.value == "PRESS":
            return self.modal(context, event)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        try:
            return self._step(context, event)
        except ERRORS as e:
            self.live.cancel()
            self._end(context)
            self.report({"ERROR"}, f"Croquis: {e}")
            return {"CANCELLED"}

    def _step(self, context, event):
        if event.type in {"ESC", "RIGHTMOUSE"} and event.value == "PRESS":
            self.live.cancel()
            self._end(context)
            return {"CANCELLED"}
        pen = event.type == "LEFTMOUSE"  # a tablet's pen too, with its pressure
        if event.type in {"MOUSEMOVE", "INBETWEEN_MOUSEMOVE"} and self.live.drawing:
            self.live.move(*self._sample(event))
        elif pen and event.value == "PRESS" and not self.live.drawing and self._inside(event):
            self.live.press(*self._sample(event))
        elif pen and event.value == "RELEASE" and self.live.drawing:
            out = self.live.release()
            self._end(context)
            self.report({"INFO"}, f"Croquis {self.bl_label}: {self.done(out)}")
            return {"FINISHED"}
        elif not self.live.drawing or event.type in SCRUB or event.type.startswith("TIMER"):
            return {"PASS_THROUGH"}
        context.area.tag_redraw()
        return {"RUNNING_MODAL"}

    def _inside(self, event):
        x, y = event.mouse_x - self.region.x, event.mouse_y - self.region.y
        return 0 <= x < self.region.width and 0 <= y < self.region.height

    def _sample(self, event):
        x, y = event.mouse_x - self.region.x, event.mouse_y - self.region.y
        self.points.append((x, y))
        return (*self.to_pixels(x, y), time.perf_counter(), event.pressure)

    def _end(self, context):
        overlay.hide()
        context.workspace.status_text_set(None)

    def done(self, out):
        """The report of what ``LiveStroke.release`` returned."""
        if self.tool == "pick":
            chosen, score = out
            return f"bodyline of {len(chosen)} bones, score {score:.1f} px"
        return f"{'posed, ' if self.tool == 'line_of_action' else ''}{out} keys"


class CROQUIS_OT_draw_trajectory(LiveOperator):
    """Draw the trail of the bone the stroke starts on over the preview
    range; the chain follows by FABRIK while you draw"""

    bl_idname = "croquis.draw_trajectory"
    bl_label = "Draw Trajectory"
    tool = "trajectory"


class CROQUIS_OT_draw_line_of_action(LiveOperator):
    """Draw a line of action: the bodyline its ends choose is posed while
    you draw, keyed at the current frame"""

    bl_idname = "croquis.draw_line_of_action"
    bl_label = "Draw Line of Action"
    tool = "line_of_action"


class CROQUIS_OT_draw_bodyline_pick(LiveOperator):
    """Draw along a bodyline to select it: the overlay shows the pick
    while you draw"""

    bl_idname = "croquis.draw_bodyline_pick"
    bl_label = "Draw Bodyline Pick"
    tool = "pick"


class CROQUIS_OT_import(CroquisOperator):
    """Import a BVH or glTF animation through Croquis as an armature and action"""

    bl_idname = "croquis.import_file"
    bl_label = "Import Through Croquis"

    filepath: StringProperty(subtype="FILE_PATH")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def run(self, context):
        s = croquis.Session("cpu")
        ch = s.load_path(self.filepath)
        name = bpy.path.display_name_from_filepath(self.filepath)
        obj = build.build(context, s, ch, name)
        self.report({"INFO"}, f"Croquis: {len(obj.data.bones)} bones, frames "
                              f"{context.scene.frame_start}-{context.scene.frame_end}")
        return {"FINISHED"}


CLASSES = (
    CROQUIS_OT_redraw_trajectory,
    CROQUIS_OT_pose_line_of_action,
    CROQUIS_OT_pick_bodyline,
    CROQUIS_OT_draw_trajectory,
    CROQUIS_OT_draw_line_of_action,
    CROQUIS_OT_draw_bodyline_pick,
    CROQUIS_OT_import,
)

# Keymap entries (3D View, pose mode): Shift+Alt+T / L / P start the live tools.
KEYS = (("croquis.draw_trajectory", "T"), ("croquis.draw_line_of_action", "L"), ("croquis.draw_bodyline_pick", "P"))
