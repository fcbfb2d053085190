"""The live tools inside Blender (tests/blender/run.py runs this after
test_addon.py, on its CMU armature), driven through ``live.LiveStroke``,
the class the modal operators feed events to, with the overlay's
frame-change handler on.

Each live tool is driven through the whole stroke a button tool reads:
the committed keys must equal the button operator's, bit for bit (on a
copy of the action made before), and the overlay's trail must match the
committed trail. Pen timestamps must steer the Drawing rhythm timing.
Bad input while drawing must leave the action bit for bit as it was.
The pen moves' latency is printed beside the button operator's, for
120- and 240-frame wrist edits with the arm following.
"""

import os
from types import SimpleNamespace

import bpy
import numpy as np

import helpers as h
from helpers import action_fingerprint, check, evaluated_heads, framing_camera, select_bone, stroke_at, to_pixel

PEN_HZ = 120.0  # a tablet's report rate: the samples' timestamps


def samples_of(pixels, times=None):
    times = np.arange(len(pixels)) / PEN_HZ if times is None else times
    return [(float(x), float(y), float(t), 1.0) for (x, y), t in zip(pixels, times)]


def drive(tool, samples, during=None):
    """One stroke through a ``LiveStroke`` as the modal operator drives
    it; ``during(i, live)`` runs before sample ``i`` and may return
    "cancel" (Esc). Returns ``(live, what release returned)``; errors
    propagate, with the overlay hidden."""
    camera = h.ADDON.view.scene_camera(h.ADDON.operators.croquis, bpy.context.scene)
    live = h.ADDON.live.LiveStroke(bpy.context, tool, camera)
    h.ADDON.overlay.show(live, [])
    try:
        live.press(*samples[0])
        for i, sample in enumerate(samples[1:], 1):
            if during and during(i, live) == "cancel":
                live.cancel()
                return live, None
            live.move(*sample)
        return live, live.release()
    finally:
        h.ADDON.overlay.hide()


def overlay_picture(path, obj, live, samples):
    """docs/blender.md's picture of the overlay: what the draw handler
    draws (``overlay.draw_world`` and ``draw_pixels``) into an offscreen
    buffer through the scene camera, over the armature as Blender poses
    it now (grey), mid-stroke."""
    import gpu
    from mathutils import Matrix

    scene, (width, height) = bpy.context.scene, (960, 540)
    # A headless Blender starts its GPU with the first render (EGL, Mesa's
    # software rasteriser here): a 4 x 4 Workbench render brings it up.
    engine, size = scene.render.engine, (scene.render.resolution_x, scene.render.resolution_y)
    scene.render.engine, (scene.render.resolution_x, scene.render.resolution_y) = "BLENDER_WORKBENCH", (4, 4)
    bpy.ops.render.render()
    scene.render.engine, (scene.render.resolution_x, scene.render.resolution_y) = engine, size
    offscreen = gpu.types.GPUOffScreen(width, height)
    view = scene.camera.matrix_world.inverted()
    projection = scene.camera.calc_matrix_camera(bpy.context.evaluated_depsgraph_get(), x=width, y=height)
    shown = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    heads = np.array([shown.matrix_world @ pb.head for pb in shown.pose.bones])
    tails = np.array([shown.matrix_world @ pb.tail for pb in shown.pose.bones])
    scale = width / 1280
    with offscreen.bind():
        framebuffer = gpu.state.active_framebuffer_get()
        framebuffer.clear(color=(0.16, 0.16, 0.16, 1.0))
        with gpu.matrix.push_pop():
            gpu.matrix.load_matrix(view)
            gpu.matrix.load_projection_matrix(projection)
            shader = gpu.shader.from_builtin("POLYLINE_UNIFORM_COLOR")
            shader.uniform_float("viewportSize", (width, height))
            shader.uniform_float("lineWidth", 2.0)
            shader.uniform_float("color", (0.55, 0.55, 0.55, 1.0))
            from gpu_extras.batch import batch_for_shader

            lines = np.stack([heads, tails], axis=1).reshape(-1, 3).astype(np.float32)
            batch_for_shader(shader, "LINES", {"pos": lines}).draw(shader)
            h.ADDON.overlay.draw_world(live, (width, height))
            gpu.matrix.load_matrix(Matrix.Identity(4))
            gpu.matrix.load_projection_matrix(Matrix(((2 / width, 0, 0, -1), (0, 2 / height, 0, -1), (0, 0, 1, 0), (0, 0, 0, 1))))
            h.ADDON.overlay.draw_pixels([(x * scale, height - y * scale) for x, y, _, _ in samples], (width, height))
        pixels = np.array(framebuffer.read_color(0, 0, width, height, 4, 0, "FLOAT").to_list(), dtype=np.float32)
    offscreen.free()
    image = bpy.data.images.new("Croquis overlay", width, height)
    image.pixels.foreach_set(pixels.ravel())
    image.filepath_raw, image.file_format = str(path), "PNG"
    image.save()
    print(f"overlay picture: {path}")


def restore(obj, action):
    """Gives ``obj`` back ``action`` (a copy made before an edit)."""
    ad = obj.animation_data
    ad.action = action
    if h.ADDON.compat.LAYERED_ACTIONS and ad.action_slot is None:
        ad.action_slot = action.slots[0]


def expect_refused(what, text, obj, tool, samples, during=None):
    """The live stroke is refused with ``text`` and the action is as it
    was, bit for bit."""
    action = obj.animation_data.action
    before = action_fingerprint(obj, action)
    try:
        drive(tool, samples, during)
    except h.ADDON.operators.ERRORS as e:
        check(text in str(e), f"live {what}: refused ({e})")
    else:
        check(text is None, f"live {what}: {'ended' if text is None else 'not refused'}")
    check(action_fingerprint(obj, action) == before, f"live {what}: the action is untouched")


def percentiles(values):
    v = np.asarray(values)
    return f"median {np.median(v):.2f} ms, p95 {np.percentile(v, 95):.2f} ms, max {v.max():.2f} ms ({len(v)} moves)"


def trajectory_stroke(obj, first, last):
    """A test stroke 40 px below the wrist's trail over ``first..last``,
    through a camera framing the edit; returns its pixels as the button
    tool reads them."""
    scene = bpy.context.scene
    scene.use_preview_range = True
    scene.frame_preview_start, scene.frame_preview_end = first, last
    inside = list(range(first, last + 1))
    heads = evaluated_heads(obj, [b.name for b in obj.pose.bones], inside)
    cam = framing_camera(scene, heads.reshape(-1, 3))
    trail = evaluated_heads(obj, ["RightWrist"], inside)[:, 0]
    pixels = np.array([to_pixel(scene, cam, p) for p in trail]) + (0.0, 40.0)
    inv = np.array(cam.matrix_world.inverted())
    scene.frame_current = first
    stroke_at(scene, cam, pixels, -(trail @ inv[:3, :3].T + inv[:3, 3])[:, 2])
    select_bone(obj, "RightWrist")
    return h.ADDON.operators.scene_stroke(bpy.context)[1]


def live_trajectory(obj, first, last):
    """Draw Trajectory against Redraw Trajectory on the same stroke."""
    label = f"Draw Trajectory, frames {first}-{last}"
    scene = bpy.context.scene
    pixels = trajectory_stroke(obj, first, last)
    scene.croquis.timing, scene.croquis.rdp_tolerance = "UNIFORM", 0.2
    action = obj.animation_data.action
    copy = action.copy()
    check(bpy.ops.croquis.redraw_trajectory() == {"FINISHED"}, f"{label}: the button operator finished")
    by_button = action_fingerprint(obj, action)
    button = [dict(scene["croquis_last_timing"])]
    for _ in range(4):  # warm runs, for the timings only
        bpy.ops.croquis.redraw_trajectory()
        button.append(dict(scene["croquis_last_timing"]))
    restore(obj, copy)
    samples = samples_of(pixels)
    checked = {}

    def scrub(i, live):
        # Halfway: the timeline moves; the preview is shown there, the
        # action is untouched.
        if i == 3 * len(samples) // 4 and os.environ.get("CROQUIS_BLENDER_OVERLAY_PICTURE") and first + 119 == last:
            overlay_picture(os.environ["CROQUIS_BLENDER_OVERLAY_PICTURE"], obj, live, samples[:i])
        if i == len(samples) // 2:
            untouched = action_fingerprint(obj, copy) == by_copy
            scene.frame_set(first + 30)
            checked["scrub"] = (untouched, live.frame == first + 30 and np.array_equal(
                live.pose[live.edit.controller, :3, 3], live.trail[30]))

    by_copy = action_fingerprint(obj, copy)
    scene.frame_set(first)
    live, written = drive("trajectory", samples, scrub)
    scene.frame_set(first)
    check(checked["scrub"][0], f"{label}: a frame change mid-stroke leaves the action untouched")
    check(checked["scrub"][1], f"{label}: after a frame change the overlay shows the preview at the new frame")
    check(action_fingerprint(obj, copy) == by_button,
          f"{label}: the committed keys equal the button operator's, bit for bit ({written} keys)")
    inside = list(range(first, last + 1))
    committed = evaluated_heads(obj, ["RightWrist"], inside)[:, 0]
    cam = scene.camera
    gap = max(float(np.linalg.norm(to_pixel(scene, cam, a) - to_pixel(scene, cam, b)))
              for a, b in zip(live.trail, committed))
    drawn = h.ADDON.overlay.world_lines(live)[0][0]
    check(np.array_equal(drawn[0::2], live.trail[:-1]) and np.array_equal(drawn[1::2], live.trail[1:]),
          f"{label}: the overlay draws the previewed trail")
    check(gap <= 2.0, f"{label}: the overlay's trail is the committed trail within 2 px ({gap:.3f} px: "
                      "the overlay shows the solve, the commit its keys reduced at the 0.2 % key tolerance)")
    median = {k: float(np.median([r[k] for r in button])) for k in button[0]}
    print(f"{label} on Blender {bpy.app.version_string}: button operator (median of 5): read {median['read_ms']:.2f}, "
          f"solve {median['solve_ms']:.2f}, write {median['write_ms']:.2f} ms; live: set-up (first sample) "
          f"{live.timings['setup_ms']:.2f} ms, pen move (preview + trail + pose) {percentiles(live.timings['move_ms'])}, "
          f"commit {live.timings['commit_ms']:.2f} ms")
    return samples


def exact_trail(obj, first, last, samples):
    """At key tolerance 0 every frame is a key: the overlay's trail is
    the committed trail (to float32 rounding)."""
    scene = bpy.context.scene
    scene.croquis.rdp_tolerance = 0.0
    scene.frame_set(first)
    live, _ = drive("trajectory", samples)
    committed = evaluated_heads(obj, ["RightWrist"], list(range(first, last + 1)))[:, 0]
    gap = float(np.abs(live.trail - committed).max())
    size = float(np.ptp(committed, axis=0).max())
    check(gap <= 1e-5 * size, f"Draw Trajectory at key tolerance 0: the overlay's trail is the committed "
                              f"trail ({gap:.1e} m, {gap / size:.1e} of its size)")
    scene.croquis.rdp_tolerance = 0.2


def rhythm(obj, first, last, samples):
    """Drawing rhythm from the pen's timestamps: the first half of the
    stroke drawn in three quarters of the time puts the interval's middle
    frame on the stroke's first half."""
    scene = bpy.context.scene
    scene.croquis.timing = "RHYTHM"
    n = len(samples)
    times = np.concatenate([np.linspace(0.0, 0.75, n // 2, endpoint=False), np.linspace(0.75, 1.0, n - n // 2)])
    pixels = np.array([s[:2] for s in samples])
    scene.frame_set(first)
    drive("trajectory", samples_of(pixels, times))
    middle = (first + last) // 2
    wrist = to_pixel(scene, scene.camera, evaluated_heads(obj, ["RightWrist"], [middle])[0, 0])
    nearest = int(np.argmin(np.linalg.norm(pixels - wrist, axis=1)))
    check(nearest < n // 2 - n // 10, f"Draw Trajectory, drawing rhythm: at frame {middle} the wrist is at "
                                      f"sample {nearest} of {n} (slow first half)")
    scene.croquis.timing = "UNIFORM"


def live_line_of_action(obj, frame):
    """Draw Line of Action and Draw Bodyline Pick against their buttons
    on a stroke from the head to the right toe, 30 px to its right."""
    scene = bpy.context.scene
    scene.frame_set(frame)
    names = [b.name for b in obj.pose.bones]
    heads = evaluated_heads(obj, names, [frame])[0]
    ends = [to_pixel(scene, scene.camera, heads[names.index(n)]) for n in ("Head_end", "RightToe_end")]
    pixels = np.linspace(ends[0], ends[1], 40) + [30.0, 0.0]
    inv = np.array(scene.camera.matrix_world.inverted())
    stroke_at(scene, scene.camera, pixels, [-(inv[:3, :3] @ heads[names.index("Hips")] + inv[:3, 3])[2]] * 40)
    bpy.context.view_layer.objects.active = obj
    pixels = h.ADDON.operators.scene_stroke(bpy.context)[1]

    check(bpy.ops.croquis.pick_bodyline() == {"FINISHED"}, "Pick Bodyline finished")
    picked = {b.name for b in obj.data.bones if h.ADDON.compat.bone_selected(obj, b.name)}
    h.ADDON.compat.select_bones(obj, set())
    shown = {}

    def look_pick(i, live):
        if i == len(pixels) - 1:
            shown["bones"] = len(h.ADDON.overlay.world_lines(live)[0][0]) // 2
            shown["selected"] = any(h.ADDON.compat.bone_selected(obj, b.name) for b in obj.data.bones)

    live, (chosen, _) = drive("pick", samples_of(pixels), look_pick)
    now = {b.name for b in obj.data.bones if h.ADDON.compat.bone_selected(obj, b.name)}
    check(chosen == picked == now, f"Draw Bodyline Pick selects the button's bodyline ({len(now)} bones)")
    check(shown["bones"] == len(picked) and not shown["selected"],
          f"Draw Bodyline Pick: while drawing the overlay shows the pick ({shown['bones']} bones), nothing selected")

    action = obj.animation_data.action
    copy = action.copy()
    check(bpy.ops.croquis.pose_line_of_action() == {"FINISHED"}, "Pose With Line of Action finished")
    by_button = action_fingerprint(obj, action)
    restore(obj, copy)
    before = action_fingerprint(obj, copy)
    seen = {}

    def look(i, live):
        if i == len(pixels) - 1:
            seen["lines"] = len(h.ADDON.overlay.world_lines(live)[0][0]) // 2
            seen["untouched"] = action_fingerprint(obj, copy) == before

    live, written = drive("line_of_action", samples_of(pixels), look)
    check(seen["untouched"], "Draw Line of Action: the action is untouched while drawing")
    check(seen["lines"] == len(names), f"Draw Line of Action: the overlay draws the previewed pose ({seen['lines']} bones)")
    check(action_fingerprint(obj, copy) == by_button,
          f"Draw Line of Action: the committed keys equal the button operator's, bit for bit ({written} keys)")
    print(f"Draw Line of Action on Blender {bpy.app.version_string}: set-up {live.timings['setup_ms']:.2f} ms, "
          f"pen move {percentiles(live.timings['move_ms'])}, commit {live.timings['commit_ms']:.2f} ms")


def bad_input(obj, samples):
    """Bad input while drawing: each refused or cancelled, the action
    bit for bit as it was."""
    select_bone(obj, "RightWrist")
    expect_refused("a one-point stroke", "one point", obj, "trajectory", samples[:1])
    expect_refused("a stroke started off every bone", "starts off every bone", obj, "trajectory",
                   [(2.0 + i, 2.0, i / PEN_HZ, 1.0) for i in range(10)])
    expect_refused("Esc mid-stroke", None, obj, "trajectory", samples,
                   lambda i, live: "cancel" if i == len(samples) // 2 else None)
    expect_refused("Esc mid-stroke, line of action", None, obj, "line_of_action", samples,
                   lambda i, live: "cancel" if i == len(samples) // 2 else None)
    select_bone(obj, "Prop")  # test_addon.bad_input's bone, on the wrist, keyed nowhere
    expect_refused("a bone not in the action", "is not in action", obj, "trajectory", samples)
    select_bone(obj, "RightWrist")
    expect_refused("a stroke of one repeated pixel", "", obj, "trajectory", [samples[0]] * 8)


def viewport_camera(obj):
    """``view.viewport_camera`` on a viewport drawn through the scene
    camera, shifted (as a camera view's zoom and offset shift it): its
    Croquis camera and ``to_pixels`` put a world point on the pixel the
    viewport's own matrices put it."""
    scene = bpy.context.scene
    cam = scene.camera
    for shift, ortho in ((0.0, False), (0.12, False), (0.12, True)):
        cam.data.shift_x, cam.data.shift_y = shift, -shift / 2
        cam.data.type = "ORTHO" if ortho else "PERSP"
        bpy.context.view_layer.update()
        region = SimpleNamespace(width=1280, height=720)
        window = cam.calc_matrix_camera(bpy.context.evaluated_depsgraph_get(), x=1280, y=720)
        rv3d = SimpleNamespace(window_matrix=window, view_matrix=cam.matrix_world.inverted(), is_perspective=not ortho)
        camera, to_pixels = h.ADDON.view.viewport_camera(h.ADDON.operators.croquis, region, rv3d)
        worst = 0.0
        for p in np.array([obj.matrix_world @ pb.head for pb in obj.pose.bones]):
            clip = np.array(window) @ np.array(rv3d.view_matrix) @ np.append(p, 1.0)
            region_xy = ((clip[0] / clip[3] + 1) * 640, (clip[1] / clip[3] + 1) * 360)
            ours = camera.project((p @ h.ADDON.mapping.Y_UP[:3, :3].T)[None])[0]
            worst = max(worst, float(np.abs(np.array(to_pixels(*region_xy)) - ours).max()))
        check(worst < 1e-2, f"viewport camera ({'orthographic' if ortho else 'perspective'}, shift {shift}): "
                            f"region pixels map onto the Croquis camera's ({worst:.1e} px)")
    cam.data.shift_x = cam.data.shift_y = 0.0
    cam.data.type = "PERSP"


def operator_events(obj, samples):
    """The modal operator's event handling (``LiveOperator._step``, which
    a headless Blender cannot send events to) on events as Blender sends
    them: press, moves, release commit; Esc cancels; other events pass
    through before the press."""
    operator = h.ADDON.operators.LiveOperator
    scene = bpy.context.scene
    scene.frame_set(200)
    camera = h.ADDON.view.scene_camera(h.ADDON.operators.croquis, scene)
    reports = []
    fake = SimpleNamespace(region=SimpleNamespace(x=0, y=0, width=1280, height=720), to_pixels=lambda x, y: (x, 720 - y), points=[],
                           bl_label="Draw Trajectory", report=lambda kind, text: reports.append(text),
                           tool="trajectory", _end=lambda context: None)
    fake.done = lambda out: operator.done(fake, out)
    fake._sample = lambda event: operator._sample(fake, event)
    fake._inside = lambda event: operator._inside(fake, event)
    area = SimpleNamespace(tag_redraw=lambda: None)
    context = SimpleNamespace(area=area)

    def event(kind, value, xy):
        return SimpleNamespace(type=kind, value=value, mouse_x=xy[0], mouse_y=720 - xy[1], pressure=0.5)

    action = obj.animation_data.action
    before = action_fingerprint(obj, action)
    fake.live = h.ADDON.live.LiveStroke(bpy.context, "trajectory", camera)
    steps = [operator._step(fake, context, event("WHEELUPMOUSE", "PRESS", samples[0][:2])),
             operator._step(fake, context, event("LEFTMOUSE", "PRESS", (-20.0, 300.0)))]
    outside = steps[-1] == {"PASS_THROUGH"} and not fake.live.drawing
    steps.append(operator._step(fake, context, event("LEFTMOUSE", "PRESS", samples[0][:2])))
    steps += [operator._step(fake, context, event("MOUSEMOVE", "NOTHING", s[:2])) for s in samples[1:30]]
    scrub = operator._step(fake, context, event("RIGHT_ARROW", "PRESS", samples[30][:2]))
    held = operator._step(fake, context, event("G", "PRESS", samples[30][:2]))
    steps.append(operator._step(fake, context, event("ESC", "PRESS", samples[30][:2])))
    check(steps[0] == {"PASS_THROUGH"} and outside and steps[-1] == {"CANCELLED"} and fake.live.timings["move_ms"]
          and action_fingerprint(obj, action) == before,
          f"the live operator: a wheel event and a press outside the viewport pass through, "
          f"{len(fake.live.timings['move_ms'])} moves preview, Esc cancels with the action untouched")
    check(scrub == {"PASS_THROUGH"} and held == {"RUNNING_MODAL"},
          "the live operator: while drawing, the arrow keys scrub the timeline; other keys are held")
    fake.live = h.ADDON.live.LiveStroke(bpy.context, "trajectory", camera)
    operator._step(fake, context, event("LEFTMOUSE", "PRESS", samples[0][:2]))
    for s in samples[1:]:
        operator._step(fake, context, event("INBETWEEN_MOUSEMOVE", "NOTHING", s[:2]))
    done = operator._step(fake, context, event("LEFTMOUSE", "RELEASE", samples[-1][:2]))
    check(done == {"FINISHED"} and action_fingerprint(obj, action) != before and reports[-1].endswith("keys"),
          f"the live operator: press, moves and release commit ({reports[-1]})")


def run(cmu):
    bpy.context.view_layer.objects.active = cmu
    cmu.select_set(True)
    samples = live_trajectory(cmu, 200, 319)
    exact_trail(cmu, 200, 319, samples)
    rhythm(cmu, 200, 319, samples)
    live_trajectory(cmu, 200, 439)
    live_line_of_action(cmu, 100)
    pixels = trajectory_stroke(cmu, 200, 319)
    bad_input(cmu, samples)
    viewport_camera(cmu)
    operator_events(cmu, samples_of(pixels))
