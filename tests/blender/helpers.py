"""What the Blender tests share: the checks' log, the installed
extension, test strokes, cameras, Blender's own evaluation of poses.
``FAILURES`` gathers failed checks; ``ADDON`` is the installed
extension's package (``install``); ``STROKES`` the current test stroke."""

import importlib
import math
import os
import pathlib

import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

DATA = pathlib.Path(os.environ["CROQUIS_TEST_DATA"])
FAILURES = []
MAX_PX, MAX_LENGTH_CHANGE = 0.5, 1e-4
ADDON = None
STROKES = None


def install(zip_path):
    """The extension zip through Blender's own installer, enabled."""
    global ADDON
    result = bpy.ops.extensions.package_install_files(filepath=str(zip_path), repo="user_default",
                                                      enable_on_install=True)
    check(result == {"FINISHED"}, f"the extension installs on Blender {bpy.app.version_string} ({result})")
    ADDON = importlib.import_module("bl_ext.user_default.croquis")
    for module in ("compat", "edits", "live", "mapping", "operators", "overlay", "view"):
        setattr(ADDON, module, importlib.import_module(f"bl_ext.user_default.croquis.{module}"))
    check(hasattr(bpy.ops.croquis, "redraw_trajectory") and hasattr(bpy.types.Scene, "croquis"),
          "the extension registered its operators and settings")


def check(ok, message):
    print(("ok   " if ok else "FAIL ") + message)
    if not ok:
        FAILURES.append(message)


def clear_scene():
    global STROKES
    STROKES = None
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    for action in list(bpy.data.actions):
        bpy.data.actions.remove(action)
    if ADDON.compat.annotation(bpy.context.scene) is not None:
        setattr(bpy.context.scene, ADDON.compat.ANNOTATION, None)


class TestStrokes:
    """Strokes as an animator leaves them: annotation strokes in 4.2,
    the drawing of a Grease Pencil v3 object from 4.3 on (what Blender
    draws there; Python can no longer add annotation strokes)."""

    def __init__(self, scene, points):
        self.scene = scene
        if hasattr(bpy.data, "grease_pencils_v3") or hasattr(bpy.data, "annotations"):
            store = bpy.data.grease_pencils_v3 if hasattr(bpy.data, "grease_pencils_v3") else bpy.data.grease_pencils
            data = store.new("Strokes")
            self.obj = bpy.data.objects.new("Strokes", data)
            scene.collection.objects.link(self.obj)
            self.obj.select_set(True)
            layer = data.layers.new("Lines", set_active=True)
            # Off the origin, so that the object's and layer's transforms count.
            self.obj.location, self.obj.rotation_euler = (0.3, -0.2, 0.1), (0.1, 0.0, 0.2)
            layer.translation = (0.05, 0.02, -0.03)
            bpy.context.view_layer.update()
            self.to_local = np.linalg.inv(np.array(self.obj.matrix_world) @ np.array(layer.matrix_local))
            self.frame = layer.frames.new(scene.frame_current)
        else:
            data = bpy.data.grease_pencils.new("Annotations")
            setattr(scene, ADDON.compat.ANNOTATION, data)
            self.obj = None
            self.frame = data.layers.new("Note", set_active=True).frames.new(scene.frame_current)
        self.add(points)

    def add(self, points):
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if self.obj is None:
            stroke = self.frame.strokes.new()
            stroke.points.add(len(points))
            stroke.points.foreach_set("co", points.ravel())
        else:
            self.frame.drawing.add_strokes([len(points)])
            local = points @ self.to_local[:3, :3].T + self.to_local[:3, 3]
            for point, p in zip(self.frame.drawing.strokes[-1].points, local):
                point.position = p

    def first_point(self):
        if self.obj is None:
            return np.array(self.frame.strokes[-1].points[0].co)
        world = np.linalg.inv(self.to_local)
        return world[:3, :3] @ np.array(self.frame.drawing.strokes[-1].points[0].position) + world[:3, 3]

    def remove_last(self):
        if self.obj is None:
            self.frame.strokes.remove(self.frame.strokes[-1])
        else:
            self.frame.drawing.remove_strokes(indices=[len(self.frame.drawing.strokes) - 1])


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
    global STROKES
    if STROKES is not None and STROKES.obj is not None:
        bpy.data.objects.remove(STROKES.obj)
    STROKES = TestStrokes(scene, pts)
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


def action_fingerprint(obj, action):
    """Every key and handle of the curves driving ``obj``, as bytes."""
    out = []
    for fc in ADDON.compat.pose_curves(obj, action):
        keys = []
        for attribute in ("co", "handle_left", "handle_right"):
            co = np.empty(2 * len(fc.keyframe_points))
            fc.keyframe_points.foreach_get(attribute, co)
            keys.append(co.tobytes())
        out.append((fc.data_path, fc.array_index, *keys))
    return out


def expect_error(what, text, obj=None, operator=None):
    """``operator`` (Redraw Trajectory by default) reports an error with
    ``text`` and leaves ``obj``'s action bit for bit as it was."""
    action = obj.animation_data.action if obj else None
    before = action_fingerprint(obj, action) if action else None
    try:
        (operator or bpy.ops.croquis.redraw_trajectory)()
    except RuntimeError as e:
        check(text in str(e), f"{what}: error report ({str(e).strip()})")
    else:
        check(False, f"{what}: no error report")
    if action:
        check(action_fingerprint(obj, action) == before, f"{what}: the action is untouched")
