"""The add-on's operators: redraw a trajectory, pose with a line of
action, pick a bodyline, import a file through Croquis."""

import time

import bpy
import croquis
from bpy.props import StringProperty

from . import build, compat, keys, mapping, view

_session = {}


def session(backend):
    """One resident session per backend: the runner stays warm."""
    if backend not in _session:
        _session[backend] = {"session": croquis.Session(backend), "characters": {}}
    return _session[backend]


def frame_interval(scene):
    if scene.use_preview_range:
        return scene.frame_preview_start, scene.frame_preview_end
    return scene.frame_start, scene.frame_end


def animated_armature(context):
    """The active armature, its action and the action's pose curves
    (``mapping.channel_curves``: read once per operator)."""
    obj = context.object
    if obj is None or obj.type != "ARMATURE":
        raise mapping.MappingError("select an armature in pose mode")
    ad = obj.animation_data
    if ad is None or ad.action is None:
        raise mapping.MappingError(f"armature '{obj.name}' has no animation: key it or assign an action first")
    curves = mapping.channel_curves(obj, ad.action)
    if not curves:
        raise mapping.MappingError(f"action '{ad.action.name}' keys no bone of '{obj.name}' (in its assigned slot)")
    return obj, ad.action, curves


def load(context, obj, action, curves, first, last, bones=None):
    """The armature sampled over ``first..last`` into the resident session
    (one character slot per armature, replaced on every call, since the
    user may have changed the action meanwhile); ``bones``: only these
    bones' curves are read (``mapping.sample``)."""
    props = context.scene.croquis
    state = session(props.backend)
    rest, locals_ = mapping.sample(obj, curves, first, last, bones)
    s = state["session"]
    slot = state["characters"].get(obj.name_full)
    ch = s.add_sampled(rest.names, rest.parents, rest.rows(), locals_, float(first),
                       context.scene.render.fps / context.scene.render.fps_base,
                       rest.root, action.name, slot)
    state["characters"][obj.name_full] = ch
    return s, ch, rest


def at_current_frame(context):
    """What the line-of-action tools need: the armature and its action,
    the current frame, the scene camera, the stroke's pixels, and the
    armature loaded at that frame."""
    obj, action, curves = animated_armature(context)
    frame = context.scene.frame_current
    camera = view.scene_camera(croquis, context.scene)
    stroke = view.pixels(camera, view.last_stroke(context))
    return obj, action, curves, frame, camera, stroke, load(context, obj, action, curves, frame, frame)


class CroquisOperator(bpy.types.Operator):
    """Runs ``run`` and turns every Croquis or mapping error into an error
    report, with the action untouched (nothing is written before the
    solve has succeeded)."""

    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            return self.run(context)
        except (croquis.CroquisError, mapping.MappingError) as e:
            self.report({"ERROR"}, f"Croquis: {e}")
            return {"CANCELLED"}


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
        scene, props = context.scene, context.scene.croquis
        obj, action, curves = animated_armature(context)
        bone = context.active_pose_bone.name
        if not any(k[0] == bone for k in curves):
            raise mapping.MappingError(f"bone '{bone}' is not in action '{action.name}': key it first")
        first, last = frame_interval(scene)
        current = min(max(scene.frame_current, first), last)
        camera = view.scene_camera(croquis, scene)
        stroke = view.pixels(camera, view.last_stroke(context))
        # The bone's trail and its chain depend on its ancestors only.
        above = {bone, *(b.name for b in context.active_pose_bone.parent_recursive)}
        s, ch, rest = load(context, obj, action, curves, first, last, above)
        t1 = time.perf_counter()
        spec = {
            "controllers": [bone],
            "first": first,
            "last": last,
            "current": current,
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
        edit = s.trajectory_edit(ch, spec, camera)
        info = s.preview(edit, stroke)
        s.commit()
        t2 = time.perf_counter()
        written = keys.write_back(obj, action, curves, rest, s, ch, first, last)
        t3 = time.perf_counter()
        timing = {"read_ms": 1e3 * (t1 - t0), "solve_ms": 1e3 * (t2 - t1), "write_ms": 1e3 * (t3 - t2)}
        scene["croquis_last_timing"] = timing
        scene["croquis_last_edit"] = {"frames": info["frames"], "keys": written,
                                      "max_end_error": info["max_end_error"]}
        reach = "" if info["max_end_error"] < 1e-3 else (
            f"; the stroke is out of reach by up to {info['max_end_error']:.3g} m")
        self.report({"INFO"}, (
            f"Croquis: {info['frames']} frames, {written} keys; read {timing['read_ms']:.1f} ms, "
            f"solve {timing['solve_ms']:.1f} ms, keys {timing['write_ms']:.1f} ms{reach}"))
        return {"FINISHED"}


def lock_axes(props):
    """Croquis axis locks from Blender's axes: scene axes go through the
    Y-up change (Blender Z is Croquis y); local axes are the bone's own,
    which are the controller's."""
    if props.lock_local:
        return {"x": props.lock_x, "y": props.lock_y, "z": props.lock_z, "local": True}
    return {"x": props.lock_x, "y": props.lock_z, "z": props.lock_y, "local": False}


class CROQUIS_OT_pose_line_of_action(CroquisOperator):
    """Pose the bodyline the last stroke's ends choose with the stroke as a
    line of action, keyed at the current frame"""

    bl_idname = "croquis.pose_line_of_action"
    bl_label = "Pose With Line of Action"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.type == "ARMATURE"

    def run(self, context):
        props = context.scene.croquis
        obj, action, curves, frame, camera, stroke, (s, ch, rest) = at_current_frame(context)
        written = s.pose_by_stroke(ch, float(frame), camera, stroke, fit=props.fit_stroke,
                                   stretch=props.stretch, in_place=props.in_place)
        keys.write_back(obj, action, curves, rest, s, ch, frame, frame)
        self.report({"INFO"}, f"Croquis: posed, {written} keys at frame {frame}")
        return {"FINISHED"}


class CROQUIS_OT_pick_bodyline(CroquisOperator):
    """Select the bones of the bodyline the last stroke means"""

    bl_idname = "croquis.pick_bodyline"
    bl_label = "Pick Bodyline"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.type == "ARMATURE"

    def run(self, context):
        obj, _, _, frame, camera, stroke, (s, ch, _) = at_current_frame(context)
        pick = s.select(float(frame), camera, stroke)
        names = s.controllers(ch)
        chosen = {names[i] for i in pick["controllers"]}
        compat.select_bones(obj, chosen)
        self.report({"INFO"}, f"Croquis: bodyline of {len(chosen)} bones, score {pick['score']:.1f} px")
        return {"FINISHED"}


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
    CROQUIS_OT_import,
)

