"""The scene camera as a Croquis camera, and strokes as its pixels."""

import math

import numpy as np

from . import compat
from .errors import MappingError
from .mapping import Y_UP


def render_size(scene):
    r = scene.render
    scale = r.resolution_percentage / 100.0
    return r.resolution_x * scale, r.resolution_y * scale


def scene_camera(croquis, scene):
    """``croquis.Camera`` of the scene camera at the current frame, with
    the render resolution as its viewport (pixels top-left, y down, as
    ``world_to_camera_view`` scaled by the resolution and flipped in y)."""
    cam = scene.camera
    if cam is None or cam.type != "CAMERA":
        raise MappingError("the scene has no camera: Croquis reads strokes through the scene camera")
    data = cam.data
    if data.shift_x or data.shift_y:
        raise MappingError("camera shift is not supported: set Shift X and Y to 0")
    if scene.render.pixel_aspect_x != scene.render.pixel_aspect_y:
        raise MappingError("non-square pixels are not supported")
    w, h = render_size(scene)
    fit = data.sensor_fit
    if fit == "AUTO":
        fit = "HORIZONTAL" if w >= h else "VERTICAL"
        size = data.sensor_width
    else:
        size = data.sensor_width if fit == "HORIZONTAL" else data.sensor_height
    view = np.linalg.inv(Y_UP @ np.array(cam.matrix_world))
    near, far = data.clip_start, data.clip_end
    if data.type == "ORTHO":
        height = data.ortho_scale * (h / w if fit == "HORIZONTAL" else 1.0)
        return croquis.Camera.orthographic(view, height, w, h, near, far)
    if data.type != "PERSP":
        raise MappingError(f"a {data.type.lower()} camera is not supported")
    half = size / (2.0 * data.lens)
    fov_y = 2.0 * math.atan(half * h / w) if fit == "HORIZONTAL" else 2.0 * math.atan(half)
    return croquis.Camera.perspective(view, fov_y, w, h, near, far)


def viewport_camera(croquis, region, rv3d):
    """``(croquis.Camera, to_pixels)`` of a 3D viewport region as it is
    drawn (a user view or a camera view with its zoom and offset):
    ``to_pixels(x, y)`` maps region coordinates (x right, y up) to the
    camera's pixels. The camera is the region's projection without its
    off-centre shift; ``to_pixels`` takes the shift out of the points
    instead, which leaves the rays they stand for unchanged."""
    w, h = float(region.width), float(region.height)
    p = np.array(rv3d.window_matrix, dtype=np.float64)
    view = np.array(rv3d.view_matrix, dtype=np.float64) @ Y_UP.T
    if rv3d.is_perspective:
        near, far = p[2, 3] / (p[2, 2] - 1.0), p[2, 3] / (p[2, 2] + 1.0)
        camera = croquis.Camera.perspective(view, 2.0 * math.atan(1.0 / p[1, 1]), w, h, near, far)
        shift = p[0, 2], p[1, 2]
    else:
        near, far = (p[2, 3] + 1.0) / p[2, 2], (p[2, 3] - 1.0) / p[2, 2]
        camera = croquis.Camera.orthographic(view, 2.0 / p[1, 1], w, h, near, far)
        shift = -p[0, 3], -p[1, 3]

    def to_pixels(x, y):
        nx = (2.0 * x / w - 1.0 + shift[0]) * p[1, 1] * h / (p[0, 0] * w)
        ny = 2.0 * y / h - 1.0 + shift[1]
        return (nx + 1.0) * w / 2.0, (1.0 - ny) * h / 2.0

    return camera, to_pixels


def last_stroke(context):
    """World points ``(n, 3)`` of the stroke to read: the last stroke of
    the active annotation layer, else of the active layer of a selected
    Grease Pencil object, at the current frame."""
    now = context.scene.frame_current
    notes = compat.annotation(context.scene)
    points = compat.legacy_layer_stroke(notes.layers.active, now, np.eye(4)) if notes else None
    for obj in context.selected_objects:
        if points is None:
            points = compat.object_stroke(obj, now)
    if points is None:
        raise MappingError("no stroke: draw an annotation (or a Grease Pencil stroke) first")
    return points


def pixels(camera, world_points):
    """Pixels of Blender world points through a Croquis camera."""
    p = np.asarray(world_points, dtype=np.float64)
    croquis_points = p @ Y_UP[:3, :3].T
    px = camera.project(croquis_points)
    if np.isnan(px).any():
        raise MappingError("part of the stroke is behind the camera")
    return px
