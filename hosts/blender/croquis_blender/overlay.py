"""The live tools' viewport overlay (a ``gpu`` draw handler): the stroke
under the pen, the trajectory's new trail, and the previewed pose or the
picked bodyline at the shown frame; while a stroke is live, a frame
change re-poses the preview (a frame-change handler).
"""

import bpy
import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader

STROKE, TRAIL, POSE, PICKED = (0.3, 0.5, 1.0, 0.9), (1.0, 0.45, 0.0, 1.0), (0.2, 0.85, 1.0, 1.0), (1.0, 0.9, 0.2, 1.0)
# Line widths in px: the pen's stroke is drawn over the trail that
# follows it, so it is the thinner one.
WIDTH, STROKE_WIDTH = 4.0, 1.5

_state = {"live": None, "region_points": None, "region": None, "handlers": []}


def world_lines(live):
    """What the overlay draws in the world: ``[(segments (2k, 3), colour)]``,
    the trail as consecutive segments, each previewed bone (those the
    edit read: ``Edit.drawn``) or picked bone head to tail."""
    out = []
    if live.trail is not None and len(live.trail) > 1:
        out.append((np.repeat(live.trail, 2, axis=0)[1:-1], TRAIL))
    pose = live.pose
    if pose is None and live.picked is not None and live.edit is not None:
        pose = live.edit.pose(live.frame)
    if pose is not None and live.edit is not None:
        names = live.edit.names
        bones = live.edit.obj.data.bones
        shown = live.edit.drawn if live.picked is None else live.picked
        chosen = [i for i, n in enumerate(names) if n in shown]
        heads = pose[chosen, :3, 3]
        tails = heads + pose[chosen, :3, 1] * np.array([bones[names[i]].length for i in chosen])[:, None]
        out.append((np.stack([heads, tails], axis=1).reshape(-1, 3), PICKED if live.picked is not None else POSE))
    return out


def draw_world(live, viewport_size):
    """Draws ``world_lines`` with the current view and projection."""
    shader = gpu.shader.from_builtin("POLYLINE_UNIFORM_COLOR")
    gpu.state.blend_set("ALPHA")
    gpu.state.depth_test_set("NONE")
    shader.uniform_float("viewportSize", viewport_size)
    shader.uniform_float("lineWidth", WIDTH)
    for segments, colour in world_lines(live):
        shader.uniform_float("color", colour)
        batch_for_shader(shader, "LINES", {"pos": segments.astype(np.float32)}).draw(shader)
    gpu.state.blend_set("NONE")


def draw_pixels(points, viewport_size):
    """The stroke under the pen, in region pixels (x right, y up)."""
    if points is None or len(points) < 2:
        return
    shader = gpu.shader.from_builtin("POLYLINE_UNIFORM_COLOR")
    gpu.state.blend_set("ALPHA")
    shader.uniform_float("viewportSize", viewport_size)
    shader.uniform_float("lineWidth", STROKE_WIDTH)
    shader.uniform_float("color", STROKE)
    coords = np.column_stack([np.asarray(points, dtype=np.float32), np.zeros(len(points), np.float32)])
    batch_for_shader(shader, "LINE_STRIP", {"pos": coords}).draw(shader)
    gpu.state.blend_set("NONE")


def _draw_view():
    if _state["live"] is not None:
        draw_world(_state["live"], (bpy.context.region.width, bpy.context.region.height))


def _draw_region():
    region = bpy.context.region
    if _state["region"] in (None, region.as_pointer()):
        draw_pixels(_state["region_points"], (region.width, region.height))


def _frame_changed(scene, _depsgraph=None):
    if _state["live"] is not None:
        _state["live"].frame_changed(scene.frame_current)
        redraw()


def show(live, region_points, region=None):
    """Draws ``live`` in every 3D viewport, and the pen's
    ``region_points`` (a list the operator appends to) in ``region``,
    until ``hide``."""
    hide()
    _state["live"], _state["region_points"] = live, region_points
    _state["region"] = region.as_pointer() if region is not None else None
    space = bpy.types.SpaceView3D
    _state["handlers"] = [
        space.draw_handler_add(_draw_view, (), "WINDOW", "POST_VIEW"),
        space.draw_handler_add(_draw_region, (), "WINDOW", "POST_PIXEL"),
    ]
    bpy.app.handlers.frame_change_post.append(_frame_changed)


def hide():
    for handler in _state["handlers"]:
        bpy.types.SpaceView3D.draw_handler_remove(handler, "WINDOW")
    _state["handlers"] = []
    if _frame_changed in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.remove(_frame_changed)
    _state["live"] = _state["region_points"] = _state["region"] = None
    redraw()


def redraw():
    wm = bpy.context.window_manager
    for window in wm.windows if wm else ():
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()
