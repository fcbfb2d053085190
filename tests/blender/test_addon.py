"""The Blender add-on in Blender itself (run by scripts/test_hosts.sh):

    blender -b --factory-startup --python-exit-code 1 \
        --python tests/blender/test_addon.py -- ADDONS_DIR

CesiumMan.glb comes in through Blender's own glTF importer, a CMU BVH
through the add-on's importer (Blender 3.4's BVH importer fails on Python
3.11). A stroke is made from the wrist's projected trail 40 px down (within the arm's reach), the
trajectory operator runs, and Blender's own evaluation (depsgraph, every
frame) checks that the wrist follows the stroke through the scene camera,
the arm keeps its bone lengths and frames outside the interval are
unchanged. Bad input must give an error report and leave the action as it
was. Exits non-zero on any failure.
"""

import json
import math
import os
import pathlib
import sys
import time

import bpy
import numpy

numpy.bool = bool  # NumPy 1.24 dropped the alias Blender 3.4's glTF importer uses.

import addon_utils  # noqa: E402
import numpy as np  # noqa: E402
from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
from mathutils import Matrix, Vector  # noqa: E402

sys.path.insert(0, sys.argv[sys.argv.index("--") + 1])
DATA = pathlib.Path(os.environ["CROQUIS_TEST_DATA"])
FAILURES = []
MAX_PX, MAX_LENGTH_CHANGE, MAX_OUTSIDE = 0.5, 1e-4, 1e-5


def check(ok, message):
    print(("ok   " if ok else "FAIL ") + message)
    if not ok:
        FAILURES.append(message)


def clear_scene():
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    for action in list(bpy.data.actions):
        bpy.data.actions.remove(action)
    bpy.context.scene.grease_pencil = None


def evaluated_heads(obj, names, frames):
    """World heads ``(frames, bones, 3)`` by Blender's evaluation."""
    scene = bpy.context.scene
    out = np.zeros((len(frames), len(names), 3))
    for i, f in enumerate(frames):
        scene.frame_set(f)
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        world = ev.matrix_world
        for j, n in enumerate(names):
            out[i, j] = world @ ev.pose.bones[n].head
    return out


def pose_matrices(obj, frames):
    scene = bpy.context.scene
    out = []
    for f in frames:
        scene.frame_set(f)
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        out.append([np.array(ev.matrix_world @ pb.matrix) for pb in ev.pose.bones])
    return np.array(out)


def to_pixel(scene, cam, p):
    w = scene.render.resolution_x * scene.render.resolution_percentage / 100
    h = scene.render.resolution_y * scene.render.resolution_percentage / 100
    c = world_to_camera_view(scene, cam, Vector(p))
    return np.array([c.x * w, (1 - c.y) * h])


def framing_camera(scene, points):
    """A 1280×720 camera in front of the points (Blender -Y side)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, size = (lo + hi) / 2, np.maximum(hi - lo, 1e-3)
    data = bpy.data.cameras.new("Camera")
    cam = bpy.data.objects.new("Camera", data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 1280, 720, 100
    fov_x = data.angle
    fov_y = 2 * math.atan(math.tan(fov_x / 2) * 720 / 1280)
    distance = 1.4 * max(size[0] / (2 * math.tan(fov_x / 2)), size[2] / (2 * math.tan(fov_y / 2))) + size[1]
    data.clip_start, data.clip_end = distance * 1e-3, distance * 100
    cam.location = Vector((centre[0], centre[1] - distance, centre[2]))
    cam.rotation_euler = (math.pi / 2, 0, 0)
    bpy.context.view_layer.update()
    return cam


def stroke_at(scene, cam, pixels, depths):
    """World points that the camera sees at ``pixels``, ``depths`` metres
    in front of it; an annotation stroke through them."""
    frame = cam.data.view_frame(scene=scene)  # tr, br, bl, tl at z = -d0
    tr, br, bl, tl = (np.array(v) for v in frame)
    d0 = -bl[2]
    w, h = 1280, 720
    pts = []
    for (x, y), d in zip(pixels, depths):
        u, v = x / w, 1 - y / h
        local = (bl + u * (br - bl) + v * (tl - bl)) * (d / d0)
        pts.append(np.array(cam.matrix_world @ Vector(local)))
    pts = np.array(pts)
    gp = bpy.data.grease_pencils.new("Annotations")
    scene.grease_pencil = gp
    layer = gp.layers.new("Note", set_active=True)
    stroke = layer.frames.new(scene.frame_current).strokes.new()
    stroke.points.add(len(pts))
    stroke.points.foreach_set("co", pts.ravel())
    return pts


def distance_to_polyline(p, line):
    a, b = line[:-1], line[1:]
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-12), 0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * d - p, axis=1)))


def select_bone(obj, name):
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    if obj.mode != "POSE":
        bpy.ops.object.mode_set(mode="POSE")
    obj.data.bones.active = obj.data.bones[name]


def action_fingerprint(action):
    out = []
    for fc in action.fcurves:
        co = np.empty(2 * len(fc.keyframe_points))
        fc.keyframe_points.foreach_get("co", co)
        out.append((fc.data_path, fc.array_index, co.tobytes()))
    return out


def expect_error(what, text, action=None):
    before = action_fingerprint(action) if action else None
    try:
        bpy.ops.croquis.redraw_trajectory()
    except RuntimeError as e:
        check(text in str(e), f"{what}: error report ({str(e).strip()})")
    else:
        check(False, f"{what}: no error report")
    if action:
        check(action_fingerprint(action) == before, f"{what}: the action is untouched")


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
    points = stroke_at(scene, cam, pixels, depths)
    back = np.array([to_pixel(scene, cam, p) for p in points])
    check(np.abs(back - pixels).max() < 1e-3, f"{label}: the test stroke projects onto its pixels")
    scene.frame_current = first
    scene.croquis.timing, scene.croquis.rdp_tolerance = "RHYTHM", 0.2
    select_bone(obj, wrist)
    result = bpy.ops.croquis.redraw_trajectory()
    check(result == {"FINISHED"}, f"{label}: operator finished ({result})")
    timing = dict(scene["croquis_last_timing"])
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
    check(worst_out <= MAX_OUTSIDE, f"{label}: frames outside the interval unchanged ({worst_out:.1e})")
    return timing, cam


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
    picked = {b.name for b in obj.data.bones if b.select}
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
    check(elsewhere <= MAX_OUTSIDE, "keys only at the posed frame: the frames around it are unchanged")


def main():
    ok = addon_utils.enable("croquis_blender", default_set=True, handle_error=lambda e: print(e))
    check(ok is not None, "the add-on registers on Blender " + bpy.app.version_string)
    from croquis_blender import operators

    operators.session("cpu")  # the host keeps its session resident

    # CesiumMan through Blender's glTF importer.
    clear_scene()
    bpy.ops.import_scene.gltf(filepath=str(DATA / "gltf" / "CesiumMan.glb"))
    cesium = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    bpy.context.scene.render.fps = 24
    trajectory_case("CesiumMan (glTF importer)", cesium, "Skeleton_arm_joint_L__2_",
                    ["Skeleton_arm_joint_L__3_", "Skeleton_arm_joint_L__4_"], 5, 44, (0.0, -40.0))

    # A CMU walk through the add-on's importer; a 120-frame wrist edit.
    clear_scene()
    bvh = DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"
    check(bpy.ops.croquis.import_file(filepath=str(bvh)) == {"FINISHED"}, "BVH imported through Croquis")
    cmu = bpy.context.view_layer.objects.active
    timing, _ = trajectory_case("CMU 131_01 (add-on importer)", cmu, "RightWrist",
                                ["RightElbow", "RightShoulder"], 200, 319, (0.0, 40.0))
    total = sum(timing.values())
    check(total < 1000, f"CMU 120-frame edit took {total:.1f} ms in all")
    runs = []
    for _ in range(3):
        bpy.ops.croquis.redraw_trajectory()
        runs.append(dict(bpy.context.scene["croquis_last_timing"]))
    print("CMU 120-frame edit, warm runs: " + json.dumps(runs))

    line_of_action_case(cmu, 100)

    # Bad input: an error report, the action as it was.
    action = cmu.animation_data.action
    gp = bpy.context.scene.grease_pencil
    drawing = gp.layers.active.frames[0]
    one = drawing.strokes[-1].points[0].co.copy()
    single = drawing.strokes.new()
    single.points.add(1)
    single.points[0].co = one
    select_bone(cmu, "RightWrist")
    expect_error("a stroke of one point", "Croquis:", action)
    drawing.strokes.remove(single)

    bpy.ops.object.mode_set(mode="EDIT")
    extra = cmu.data.edit_bones.new("Prop")
    extra.head, extra.tail = cmu.data.edit_bones["RightWrist"].head, cmu.data.edit_bones["RightWrist"].tail
    extra.parent = cmu.data.edit_bones["RightWrist"]
    bpy.ops.object.mode_set(mode="POSE")
    select_bone(cmu, "Prop")
    expect_error("a bone that is not in the clip", "is not in action", action)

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

    if FAILURES:
        print(f"{len(FAILURES)} failure(s)")
        sys.exit(1)
    print("all Blender checks passed")


start = time.perf_counter()
try:
    main()
except Exception:
    import traceback

    traceback.print_exc()
    sys.exit(1)
print(f"Blender test: {time.perf_counter() - start:.1f} s")
