"""The button tools inside Blender (tests/blender/run.py runs this in
each PyPI ``bpy`` build after installing the extension zip).

CesiumMan.glb comes in through Blender's glTF importer, a CMU BVH
through the add-on's importer (checked against the Croquis session's own
pose). A test stroke is the wrist's projected trail 40 px away (an
annotation in 4.2; a Grease Pencil v3 drawing from 4.3 on, where
annotation strokes cannot be made from Python); the trajectory operator
runs, and Blender's own evaluation (depsgraph, every frame) checks that
the wrist follows the stroke through the scene camera, the arm keeps its
bone lengths and every frame outside the interval is unchanged bit for
bit. Then a line-of-action pose, a bodyline pick, Euler and axis-angle
bones, and bad input, which must give an error report and leave the
action as it was.
"""

import json
import os
import pathlib

import bpy
import numpy as np
from mathutils import Quaternion

import helpers as h
from helpers import (DATA, MAX_LENGTH_CHANGE, MAX_PX, action_fingerprint, check, clear_scene, distance_to_polyline,
                     evaluated_heads, expect_error, framing_camera, pose_matrices, select_bone, stroke_at, to_pixel)


def trajectory_case(label, obj, wrist, chain, first, last, offset):
    """Redraws ``wrist``'s trail ``offset`` pixels away over
    ``first..last``; checks it frame by frame with Blender's evaluation;
    returns the timings."""
    scene = bpy.context.scene
    scene.use_preview_range = True  # first: turning it on resets the range
    scene.frame_preview_start, scene.frame_preview_end = first, last
    scene.frame_current = first
    action = obj.animation_data.action
    lo, hi = (int(round(x)) for x in action.frame_range)
    every = list(range(lo, hi + 1))
    inside = list(range(first, last + 1))
    heads = evaluated_heads(obj, [b.name for b in obj.pose.bones], inside)
    cam = framing_camera(scene, heads.reshape(-1, 3))
    before = pose_matrices(obj, every)
    trail = evaluated_heads(obj, [wrist], inside)[:, 0]
    pixels = np.array([to_pixel(scene, cam, p) for p in trail]) + offset
    inv = np.array(cam.matrix_world.inverted())
    depths = -(trail @ inv[:3, :3].T + inv[:3, 3])[:, 2]
    scene.frame_current = first  # drawn where the animator stands
    points = stroke_at(scene, cam, pixels, depths)
    back = np.array([to_pixel(scene, cam, p) for p in points])
    check(np.abs(back - pixels).max() < 1e-3, f"{label}: the test stroke projects onto its pixels")
    scene.frame_current = first
    scene.croquis.timing, scene.croquis.rdp_tolerance = "RHYTHM", 0.2
    select_bone(obj, wrist)
    result = bpy.ops.croquis.redraw_trajectory()
    check(result == {"FINISHED"}, f"{label}: operator finished ({result})")
    timing = dict(scene["croquis_last_timing"])
    print(f"{label}: read {timing['read_ms']:.1f} ms, solve {timing['solve_ms']:.1f} ms, "
          f"write {timing['write_ms']:.1f} ms")
    print(f"{label}: {dict(scene['croquis_last_edit'])}")
    after = pose_matrices(obj, every)
    names = [b.name for b in obj.pose.bones]
    after_heads = evaluated_heads(obj, [wrist, *chain], inside)
    rest_heads = heads[:, [names.index(n) for n in [wrist, *chain]]]
    worst_px = max(distance_to_polyline(to_pixel(scene, cam, p), pixels) for p in after_heads[:, 0])
    lengths = lambda h: np.linalg.norm(h[:, :-1] - h[:, 1:], axis=-1)  # noqa: E731
    worst_len = float(np.abs(lengths(after_heads) - lengths(rest_heads)).max())
    reach = float(lengths(rest_heads).sum(axis=1).max())
    outside = [i for i, f in enumerate(every) if f < first or f > last]
    worst_out = float(np.abs(after[outside] - before[outside]).max()) if outside else 0.0
    moved = float(np.abs(after - before).max())
    print(f"{label}: frames {first}-{last} ({len(inside)} checked), max wrist distance to the stroke "
          f"{worst_px:.3f} px, max bone-length change {worst_len:.2e} ({worst_len / reach:.1e} of the arm), "
          f"frames outside changed by at most {worst_out:.1e}; timing {json.dumps(timing)}")
    check(moved > 1e-3, f"{label}: the edit moved the arm")
    check(worst_px <= MAX_PX, f"{label}: wrist within {MAX_PX} px of the stroke ({worst_px:.3f})")
    check(worst_len / reach <= MAX_LENGTH_CHANGE, f"{label}: bone lengths kept ({worst_len:.2e})")
    check(worst_out == 0.0, f"{label}: frames outside the interval unchanged bit for bit ({worst_out:.1e})")
    if os.environ.get("CROQUIS_BLENDER_PICTURE") and label.startswith("CesiumMan") and h.STROKES.obj:
        picture(pathlib.Path(os.environ["CROQUIS_BLENDER_PICTURE"]), trail, after_heads[:, 0], (first + last) // 2)
    return timing, cam


def picture(path, before, after, frame):
    """docs/blender.md's picture: Blender's Workbench render through the
    scene camera at ``frame``, with the stroke (blue), the wrist's trail
    before (grey) and after (orange) as Grease Pencil strokes."""
    def material(name, rgba):
        m = bpy.data.materials.new(name)
        bpy.data.materials.create_gpencil_data(m)
        m.grease_pencil.color = rgba
        return m

    h.STROKES.obj.data.materials.append(material("Stroke", (0.1, 0.35, 1.0, 1.0)))
    data = (bpy.data.grease_pencils_v3 if hasattr(bpy.data, "grease_pencils_v3") else bpy.data.grease_pencils).new("Trails")
    obj = bpy.data.objects.new("Trails", data)
    bpy.context.scene.collection.objects.link(obj)
    data.materials.append(material("Before", (0.45, 0.45, 0.45, 1.0)))
    data.materials.append(material("After", (1.0, 0.45, 0.0, 1.0)))
    drawing = data.layers.new("Trails").frames.new(frame).drawing
    for index, trail in enumerate((before, after)):
        drawing.add_strokes([len(trail)])
        stroke = drawing.strokes[-1]
        stroke.material_index = index
        for point, p in zip(stroke.points, trail):
            point.position, point.radius = p, 0.008
    for point in h.STROKES.frame.drawing.strokes[-1].points:
        point.radius = 0.008
    scene = bpy.context.scene
    camera = scene.camera
    centre = np.concatenate([before, after]).mean(axis=0)
    framing_camera(scene, np.concatenate([before, after, centre + 2.5 * (before - centre)]))
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.show_xray, scene.display.shading.xray_alpha = True, 0.35
    scene.render.resolution_percentage = 60
    scene.render.filepath = str(path)
    scene.frame_set(frame)
    bpy.ops.render.render(write_still=True)
    scene.render.resolution_percentage = 100
    bpy.data.objects.remove(scene.camera)
    scene.camera = camera
    bpy.data.objects.remove(obj)


def line_of_action_case(obj, frame):
    """A stroke from the head to the right toe, 30 px to the right: Pick
    selects that bodyline, Pose keys it at ``frame`` and nowhere else."""
    scene = bpy.context.scene
    scene.frame_current = frame
    cam = scene.camera
    names = [b.name for b in obj.pose.bones]
    heads = evaluated_heads(obj, names, [frame])[0]
    ends = [heads[names.index(n)] for n in ("Head_end", "RightToe_end")]
    pixels = np.linspace(to_pixel(scene, cam, ends[0]), to_pixel(scene, cam, ends[1]), 20) + [30.0, 0.0]
    inv = np.array(cam.matrix_world.inverted())
    depth = -(inv[:3, :3] @ heads[names.index("Hips")] + inv[:3, 3])[2]
    scene.frame_current = frame
    stroke_at(scene, cam, pixels, [depth] * len(pixels))
    bpy.context.view_layer.objects.active = obj
    check(bpy.ops.croquis.pick_bodyline() == {"FINISHED"}, "Pick Bodyline finished")
    picked = {b.name for b in obj.data.bones if h.ADDON.compat.bone_selected(obj, b.name)}
    check({"Head", "Hips", "RightKnee"} <= picked and "LeftKnee" not in picked,
          f"Pick Bodyline selects the head-to-right-toe bodyline ({len(picked)} bones)")
    around = list(range(frame - 10, frame + 11))
    before = pose_matrices(obj, around)
    scene.frame_current = frame
    check(bpy.ops.croquis.pose_line_of_action() == {"FINISHED"}, "Pose With Line of Action finished")
    after = pose_matrices(obj, around)
    at = around.index(frame)
    others = [i for i in range(len(around)) if i != at]
    moved = float(np.abs(after[at] - before[at]).max())
    elsewhere = float(np.abs(after[others] - before[others]).max())
    print(f"line of action at frame {frame}: the pose moved by {moved:.3f}, frames {around[0]}-{around[-1]} "
          f"besides it by at most {elsewhere:.1e}")
    check(moved > 1e-2, "the line of action poses the bodyline")
    check(elsewhere == 0.0, "keys only at the posed frame: the frames around it unchanged bit for bit")


def import_case(bvh):
    """The add-on's importer: one bone per controller, each head on the
    Croquis session's own joint at every 25th frame."""
    check(bpy.ops.croquis.import_file(filepath=str(bvh)) == {"FINISHED"}, "BVH imported through Croquis")
    obj = bpy.context.view_layer.objects.active
    s = h.ADDON.operators.croquis.Session("cpu")
    ch = s.load_path(str(bvh))
    names = s.controllers(ch)
    check(sorted(b.name for b in obj.data.bones) == sorted(names), f"one bone per controller ({len(names)})")
    frames = list(range(0, int(s.frame_range(ch)[0][1]) + 1, 25))
    ours = evaluated_heads(obj, names, frames)
    theirs = np.stack([s.pose_at(ch, float(f))[:, :3, 3] for f in frames]) @ h.ADDON.mapping.Y_UP[:3, :3]
    size = float(np.ptp(theirs.reshape(-1, 3), axis=0).max())
    worst = float(np.abs(ours - theirs).max())
    check(worst <= 1e-5 * size, f"imported heads on Croquis's joints over {len(frames)} frames "
          f"({worst:.1e}, {worst / size:.1e} of the figure)")
    return obj


def other_rotation_modes(obj, modes):
    """Re-keys bones in other rotation modes (``{bone: mode}``) at every
    keyed frame of their quaternion curves, which stay but no longer
    drive them, as an animator's Euler or axis-angle rig would."""
    curves = h.ADDON.mapping.channel_curves(obj, obj.animation_data.action)
    for bone, mode in modes.items():
        quat = curves[(bone, "rotation_quaternion")]
        frames = h.ADDON.mapping.key_array(quat[0].keyframe_points)[:, 0]
        q = np.stack([h.ADDON.mapping.key_array(quat[i].keyframe_points)[:, 1] for i in range(4)], axis=1)
        prop = "rotation_axis_angle" if mode == "AXIS_ANGLE" else "rotation_euler"
        values, prev = [], None
        for row in q:
            rotation = Quaternion(row)
            if mode == "AXIS_ANGLE":
                axis, angle = rotation.to_axis_angle()
                values.append([angle, *axis])
            else:
                prev = rotation.to_euler(mode, prev) if prev else rotation.to_euler(mode)
                values.append(list(prev))
        values = np.array(values)
        for i in range(values.shape[1]):
            fc = h.ADDON.compat.new_curve(obj, obj.animation_data.action, f'pose.bones["{bone}"].{prop}', i, bone)
            fc.keyframe_points.add(len(frames))
            co = np.empty(2 * len(frames))
            co[0::2], co[1::2] = frames, values[:, i]
            fc.keyframe_points.foreach_set("co", co)
            fc.update()
        obj.pose.bones[bone].rotation_mode = mode


def unanimated_cesium(folder):
    """CesiumMan.glb without its animations (a rigged character never
    animated), as a GLB in ``folder``."""
    import struct

    glb = (DATA / "gltf" / "CesiumMan.glb").read_bytes()
    (json_len,) = struct.unpack_from("<I", glb, 12)
    doc = json.loads(glb[20:20 + json_len])
    del doc["animations"]
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    rest = glb[20 + json_len:]
    out = glb[:8] + struct.pack("<II", 20 + len(text) + len(rest), len(text)) + b"JSON" + text + rest
    path = pathlib.Path(folder) / "cesium-rest.glb"
    path.write_bytes(out)
    return path


def rest_character_read_back():
    """A character with no animation, posed at rest (frame 0) by a line of
    action in the Croquis session and exported, is read by Blender's glTF
    importer with every joint where Croquis put it, within 1e-4 of the
    figure's size."""
    import tempfile

    clear_scene()
    folder = tempfile.mkdtemp()
    s = h.ADDON.operators.croquis.Session("cpu")
    ch = s.load_path(str(unanimated_cesium(folder)))
    names = s.controllers(ch)
    camera = s.framing_camera(ch, 0, 0)
    rest = s.pose_at(ch, 0.0).copy()
    ends = camera.project(rest[[names.index("leg_joint_L_5"), names.index("Skeleton_neck_joint_2")], :3, 3])
    bow = np.sin(np.linspace(0, np.pi, 24))[:, None] * [60.0, 0.0]
    keyed = s.pose_by_stroke(ch, 0.0, camera, (np.linspace(ends[0], ends[1], 24) + bow).astype(np.float32))
    posed = s.pose_at(ch, 0.0)[:, :3, 3] @ h.ADDON.mapping.Y_UP[:3, :3]
    out = pathlib.Path(folder) / "posed.glb"
    s.export(ch, str(out))
    bpy.ops.import_scene.gltf(filepath=str(out))
    obj = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    bpy.context.scene.frame_set(0)
    ours = evaluated_heads(obj, names, [0])[0]
    size = float(np.ptp(posed, axis=0).max())
    worst = float(np.abs(ours - posed).max())
    moved = float(np.abs(posed - rest[:, :3, 3] @ h.ADDON.mapping.Y_UP[:3, :3]).max())
    print(f"posed rest character: {keyed} keys, the pose moved a joint {moved:.3f} m; Blender's glTF importer "
          f"puts every joint within {worst:.1e} m ({worst / size:.1e} of the figure)")
    check(moved > 0.05 * size, "the line of action posed the rest character")
    check(worst <= 1e-4 * size, f"Blender reads the posed rest character back ({worst / size:.1e} of its size)")


def bad_input(cmu):
    """Each bad input: an error report, the action as it was."""
    select_bone(cmu, "RightWrist")
    h.STROKES.add([h.STROKES.first_point()])
    expect_error("a stroke of one point", "Croquis:", cmu)
    expect_error("Pose With Line of Action, a stroke of one point", "Croquis:", cmu,
                 bpy.ops.croquis.pose_line_of_action)
    h.STROKES.remove_last()

    camera, bpy.context.scene.camera = bpy.context.scene.camera, None
    expect_error("no scene camera", "no camera", cmu)
    bpy.context.scene.camera = camera

    bpy.ops.object.mode_set(mode="EDIT")
    extra = cmu.data.edit_bones.new("Prop")
    extra.head, extra.tail = cmu.data.edit_bones["RightWrist"].head, cmu.data.edit_bones["RightWrist"].tail
    extra.parent = cmu.data.edit_bones["RightWrist"]
    bpy.ops.object.mode_set(mode="POSE")
    select_bone(cmu, "Prop")
    expect_error("a bone that is not in the clip", "is not in action", cmu)

    bpy.ops.object.mode_set(mode="OBJECT")
    arm = bpy.data.objects.new("Still", bpy.data.armatures.new("Still"))
    bpy.context.scene.collection.objects.link(arm)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    b = arm.data.edit_bones.new("Bone")
    b.head, b.tail = (0, 0, 0), (0, 0, 1)
    bpy.ops.object.mode_set(mode="POSE")
    select_bone(arm, "Bone")
    expect_error("an armature with no animation", "has no animation")
    arm.animation_data_create().action = bpy.data.actions.new("Empty")
    expect_error("an action keying no bone", "keys no bone", arm)


def run():
    h.ADDON.edits.session("cpu")  # the host keeps its session resident
    rest_character_read_back()

    # CesiumMan through Blender's glTF importer.
    clear_scene()
    bpy.ops.import_scene.gltf(filepath=str(DATA / "gltf" / "CesiumMan.glb"))
    cesium = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    bpy.context.scene.render.fps = 24
    trajectory_case("CesiumMan (glTF importer)", cesium, "Skeleton_arm_joint_L__2_",
                    ["Skeleton_arm_joint_L__3_", "Skeleton_arm_joint_L__4_"], 5, 44, (0.0, -40.0))

    # A CMU walk through the add-on's importer; a 120-frame wrist edit.
    clear_scene()
    cmu = import_case(DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh")
    timing, _ = trajectory_case("CMU 131_01 (add-on importer)", cmu, "RightWrist",
                                ["RightElbow", "RightShoulder"], 200, 319, (0.0, 40.0))
    runs = []
    for _ in range(5):
        bpy.ops.croquis.redraw_trajectory()
        runs.append(dict(bpy.context.scene["croquis_last_timing"]))
    median = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
    print(f"CMU 120-frame edit, median of 5 warm runs on {bpy.app.version_string}: read "
          f"{median['read_ms']:.1f} ms, solve {median['solve_ms']:.1f} ms, write {median['write_ms']:.1f} ms")

    line_of_action_case(cmu, 100)
    other_rotation_modes(cmu, {"RightShoulder": "XZY", "RightElbow": "ZYX", "RightWrist": "AXIS_ANGLE"})
    trajectory_case("CMU 131_01, Euler and axis-angle arm", cmu, "RightWrist", ["RightElbow", "RightShoulder"],
                    400, 459, (0.0, 40.0))
    bad_input(cmu)

    return cmu
