"""The Python module against the shared data: what a host does with it."""

import os
import pathlib
import threading

import numpy as np
import pytest

import croquis

DATA = pathlib.Path(
    os.environ.get(
        "CROQUIS_TEST_DATA",
        pathlib.Path(__file__).resolve().parents[3] / "shared" / "data",
    )
)
BVH = DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"
GLB = DATA / "gltf" / "CesiumMan.glb"
BACKEND = os.environ.get("CROQUIS_PY_BACKEND", "cpu")
FIRST, LAST = 200, 319  # 120 frames of the CMU walk
RDP = 0.2  # percent: the reduced keys keep the wrist within 0.5 px


@pytest.fixture()
def session():
    return croquis.Session(BACKEND)


def wrist_edit(s, ch, offset=(0.0, 40.0)):
    """The CMU right wrist's trail over FIRST..LAST, redrawn `offset` px
    away, one stroke sample per frame timed by the drawing rhythm (samples
    60 Hz apart: frame i is sample i), so every frame's target is its old
    position moved by `offset`, within the arm's reach."""
    camera = s.framing_camera(ch, FIRST, LAST)
    wrist = s.controllers(ch).index("RightWrist")
    heads = np.stack([s.pose_at(ch, f)[wrist, :3, 3] for f in range(FIRST, LAST + 1)])
    stroke = camera.project(heads) + np.asarray(offset, dtype=np.float32)
    spec = {"controllers": ["RightWrist"], "first": FIRST, "last": LAST,
            "options": {"keep_drawing_rhythm": True, "rdp_tolerance": RDP}}
    return camera, wrist, heads, stroke, s.trajectory_edit(ch, spec, camera)


def distance_to_polyline(p, line):
    """Pixels from `p` to the polyline `line` (n, 2)."""
    a, b = line[:-1], line[1:]
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-12), 0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * d - p, axis=1)))


def bone_lengths(world, parents):
    heads = world[:, :3, 3]
    return np.array([np.linalg.norm(heads[i] - heads[p]) for i, p in enumerate(parents) if p >= 0])


def test_loads_from_path_and_bytes_alike(session):
    a = session.load_path(BVH)
    b = session.load_bytes(BVH.read_bytes(), "bvh", "walk")
    assert len(session) == 2
    assert session.controllers(a) == session.controllers(b)
    assert np.array_equal(session.pose_at(a, 37.0), session.pose_at(b, 37.0))
    (first, last), fps = session.frame_range(a)
    assert fps == pytest.approx(120.0, rel=1e-3) and last - first == 993
    g = session.load_path(GLB)
    assert len(session.controllers(g)) == 19
    assert session.pose_at(g, 10.0).shape == (19, 4, 4)


def test_trajectory_edit_follows_the_stroke_keeps_bones_and_commits(session):
    ch = session.load_path(BVH)
    parents = session.parents(ch)
    camera, wrist, _, stroke, edit = wrist_edit(session, ch)
    assert (edit.first, edit.last, edit.follow) == (FIRST, LAST, True)
    before_out = session.pose_at(ch, LAST + 5).copy()
    rest_lengths = bone_lengths(session.pose_at(ch, FIRST), parents)
    info = session.preview(edit, stroke)
    assert info["frames"] == LAST - FIRST + 1
    for shown in ("preview", "committed"):
        worst_px, worst_len = 0.0, 0.0
        for f in range(FIRST, LAST + 1):
            world = session.pose_at(ch, f)
            px = camera.project(world[wrist : wrist + 1, :3, 3])[0]
            worst_px = max(worst_px, distance_to_polyline(px, stroke))
            worst_len = max(worst_len, float(np.abs(bone_lengths(world, parents) - rest_lengths).max()))
        print(f"{shown}: max wrist error {worst_px:.3f} px, max bone-length change {worst_len:.2e} m")
        assert worst_px < 0.5, shown
        assert worst_len < 1e-4, shown
        if shown == "preview":
            session.commit()
    # Outside the interval the re-keyed tracks differ only by float
    # rounding (a millionth of the character's size at most).
    size = np.ptp(before_out[:, :3, 3], axis=0).max()
    outside = np.abs(session.pose_at(ch, LAST + 5) - before_out).max()
    print(f"outside the interval: max change {outside:.1e} (character size {size:.1f})")
    assert outside <= 1e-6 * size, "outside the interval"
    edited = session.edited_controllers(ch)
    names = session.controllers(ch)
    assert wrist not in edited or names[wrist] == "RightWrist"
    assert {"RightShoulder", "RightElbow"} <= {names[i] for i in edited}
    keys = session.keys_between(ch, names.index("RightElbow"), FIRST, LAST)
    k = len(keys["frames"])
    assert 2 <= k < LAST - FIRST + 1, "keys are reduced"
    assert keys["locals"].shape == (k, 10) and keys["translation_slopes"].shape == (k, 2, 3)
    assert session.undo(ch)
    assert session.edited_controllers(ch) == []
    assert session.redo(ch)
    assert session.edited_controllers(ch) == edited


def test_an_unreachable_stroke_is_reported_not_hidden(session):
    # 40 px up is out of the arm's reach around frame 240: the solve stops
    # at the closest reach and says how far the wrist stayed from its target.
    ch = session.load_path(BVH)
    _, _, _, stroke, edit = wrist_edit(session, ch, (0.0, -40.0))
    info = session.preview(edit, stroke)
    print(f"unreachable: max end error {info['max_end_error']:.3f}")
    assert info["max_end_error"] > 0.1


def test_held_hands_follow_the_redrawn_wrist_and_undo_apart(session):
    # B walks the same clip as A; B's left hand holds A's right hand (at the
    # offset they had at FIRST) until frame 260, then stays where it was left.
    a, b = session.load_path(BVH), session.load_path(BVH)
    names = session.controllers(a)
    rw, lw = names.index("RightWrist"), names.index("LeftWrist")
    grip = session.pose_at(b, FIRST)[lw, :3, 3] - session.pose_at(a, FIRST)[rw, :3, 3]
    before, later = session.pose_at(b, FIRST), session.pose_at(b, 240)
    arm = sum(np.linalg.norm(before[names.index(x), :3, 3] - before[names.index(y), :3, 3])
              for x, y in (("LeftShoulder", "LeftElbow"), ("LeftElbow", "LeftWrist")))
    _, _, _, stroke, edit = wrist_edit(session, a)
    held = [{"character": b, "controller": "LeftWrist",
             "to": {"character": a, "controller": "RightWrist"}, "frames": [FIRST, 260]}]
    for bad, error in (
        ([{**held[0], "controller": "Tail"}], croquis.ArgumentError),
        ([{**held[0], "to": {"point": [0, 0, 0], "character": a}}], croquis.ArgumentError),
        ([{**held[0], "grip": 1}], croquis.ArgumentError),
        ([{**held[0], "frames": [FIRST, LAST + 5]}], croquis.EditError),
    ):
        with pytest.raises(error):
            session.commit_with_contacts(edit, stroke, bad)
    assert not session.undo(b), "a refused call commits nothing"

    done = session.commit_with_contacts(edit, stroke, held)
    assert done["moved"] == [a, b]
    apart = max(np.linalg.norm(session.pose_at(b, f)[lw, :3, 3] - session.pose_at(a, f)[rw, :3, 3] - grip)
                for f in range(FIRST, 261))
    left = session.pose_at(b, 260)[lw, :3, 3]
    drift = max(np.linalg.norm(session.pose_at(b, f)[lw, :3, 3] - left) for f in range(261, LAST + 1))
    moved = max(np.linalg.norm(session.pose_at(b, f)[lw, :3, 3] - before[lw, :3, 3]) for f in (FIRST, 260))
    print(f"held hands: apart <= {apart / arm:.2e} x arm, left hand drifts {drift / arm:.2e} x arm after release")
    assert apart <= 1e-4 * arm and done["contact_error"][0] <= 1e-4 * arm
    assert drift <= 1e-4 * arm, "released, the hand stays where the contact left it"
    assert moved > 0.05 * arm, "the held hand really moved"
    assert session.undo(b) and np.array_equal(session.pose_at(b, 240), later), "B as loaded"
    assert session.edited_controllers(a), "A keeps its edit"


def test_the_vulkan_backend_poses_as_the_cpu(monkeypatch):
    # Every kernel batch to the device, under the validation layer.
    monkeypatch.setenv("CROQUIS_GPU_MIN_WORKS", "0")
    monkeypatch.setenv("CROQUIS_VALIDATION", "1")
    try:
        gpu = croquis.Session("vulkan")
    except croquis.EngineError as e:
        if os.environ.get("CROQUIS_REQUIRE_GPU") == "1":
            raise
        pytest.skip(f"no Vulkan device: {e}")
    cpu = croquis.Session("cpu")
    poses = []
    for s in (cpu, gpu):
        ch = s.load_path(BVH)
        _, _, _, stroke, edit = wrist_edit(s, ch)
        s.preview(edit, stroke)
        poses.append(np.stack([s.pose_at(ch, f) for f in range(FIRST, LAST + 1)]))
    assert gpu.take_validation_messages() == []
    worst = float(np.abs(poses[0] - poses[1]).max())
    print(f"vulkan vs cpu: max pose difference {worst:.1e} over {LAST - FIRST + 1} frames")
    assert worst == 0.0, "the backends are bit-identical"


def test_pose_at_writes_into_the_callers_buffer(session):
    ch = session.load_path(GLB)
    out = np.zeros((19, 4, 4), dtype=np.float32)
    got = session.pose_at(ch, 12.0, out)
    assert got is out and np.array_equal(out, session.pose_at(ch, 12.0))
    assert np.allclose(out[:, 3], [0, 0, 0, 1]), "math layout: the last row is 0 0 0 1"
    with pytest.raises(croquis.ArgumentError, match=r"shape \(19, 4, 4\)"):
        session.pose_at(ch, 12.0, np.zeros((18, 4, 4), dtype=np.float32))


def test_a_sampled_skeleton_poses_as_its_samples(session):
    # Host order: the child first; a 90° turn of the root about Z at frame 1.
    names, parents = ["hand", "arm"], [1, -1]
    rest = np.array([[1, 0, 0, 0, 0, 0, 1, 1, 1, 1], [0, 2, 0, 0, 0, 0, 1, 1, 1, 1]], dtype=np.float64)
    locals_ = np.repeat(rest[None], 2, axis=0)
    s = np.sqrt(0.5)
    locals_[1, 1, 3:7] = [0, 0, s, s]
    root = np.eye(4)
    root[0, 3] = 5.0
    ch = session.add_sampled(names, parents, rest, locals_, 1.0, 24.0, root, "turn")
    assert session.controllers(ch) == ["arm", "hand"]
    at0, at1 = session.pose_at(ch, 1.0), session.pose_at(ch, 2.0)
    assert np.allclose(at0[1, :3, 3], [6, 2, 0], atol=1e-6)
    assert np.allclose(at1[1, :3, 3], [5, 3, 0], atol=1e-6), "hand swung about the arm"
    with pytest.raises(croquis.ArgumentError, match="one each per controller"):
        session.add_sampled(names, [1], rest, locals_, 1.0, 24.0)
    with pytest.raises(croquis.ArgumentError, match=r"shape \(n, 2, 10\)"):
        session.add_sampled(names, parents, rest, locals_[:, :1], 1.0, 24.0)
    bad = locals_.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(croquis.SceneError, match="non-finite value in sample 0 of `hand`"):
        session.add_sampled(names, parents, rest, bad, 1.0, 24.0)
    with pytest.raises(croquis.SceneError):
        session.add_sampled(names, [0, 1], rest, locals_, 1.0, 24.0)  # a cycle


def test_bad_input_raises_typed_errors(session):
    with pytest.raises(croquis.SceneError):
        session.load_bytes(b"HIERARCHY\nROOT", "bvh")
    with pytest.raises(croquis.ArgumentError, match="gltf or bvh"):
        session.load_bytes(b"", "fbx")
    with pytest.raises(croquis.ArgumentError, match="no character 0"):
        session.pose_at(0, 1.0)
    ch = session.load_path(BVH)
    with pytest.raises(croquis.ArgumentError, match="not finite"):
        session.pose_at(ch, float("nan"))
    with pytest.raises(croquis.ArgumentError, match="RightWirst"):
        session.trajectory_edit(ch, {"controllers": ["RightWirst"], "first": 1, "last": 9})
    with pytest.raises(croquis.ArgumentError, match="unknown field"):
        session.trajectory_edit(ch, {"controllers": ["RightWrist"], "first": 1, "last": 9, "lsat": 3})
    _, _, _, stroke, edit = wrist_edit(session, ch)
    with pytest.raises(croquis.ArgumentError, match=r"\(n, 2\), \(n, 3\) or \(n, 4\)"):
        session.preview(edit, stroke[:, :1])
    with pytest.raises(croquis.EditError):
        session.preview(edit, stroke[:1])
    with pytest.raises(croquis.EditError, match="nothing to commit"):
        session.commit()
    with pytest.raises(croquis.ArgumentError, match="unknown backend"):
        croquis.Session("gpu9000")
    with pytest.raises(croquis.ArgumentError, match="camera"):
        croquis.Camera.perspective(np.eye(4), 0.0, 1280, 720)
    assert issubclass(croquis.EditError, croquis.CroquisError)


def test_pose_by_stroke_and_select(session):
    ch = session.load_path(BVH)
    camera = session.framing_camera(ch, 100, 100)
    names = session.controllers(ch)
    world = session.pose_at(ch, 100.0)
    ends = camera.project(world[[names.index("Head_end"), names.index("RightToe_end")], :3, 3])
    stroke = np.linspace(ends[0], ends[1], 20) + np.array([30.0, 0.0], dtype=np.float32)
    pick = session.select(100.0, camera, stroke)
    assert pick["character"] == ch and pick["ghost"] == 0
    picked = {names[i] for i in pick["controllers"]}
    assert {"Head", "Hips", "RightKnee"} <= picked and "LeftKnee" not in picked, picked
    keyed = session.pose_by_stroke(ch, 100.0, camera, stroke)
    assert keyed > 0
    assert not np.array_equal(session.pose_at(ch, 100.0), world), "posed"
    assert session.edited_controllers(ch), "one edit on the stack"
    with pytest.raises(croquis.EditError):
        session.pose_by_stroke(ch, 100.0, camera, stroke[:1])


def test_previews_run_with_the_gil_released(session):
    ch = session.load_path(BVH)
    _, _, _, stroke, edit = wrist_edit(session, ch)
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(1)

    t = threading.Thread(target=count)
    t.start()
    for _ in range(20):
        session.preview(edit, stroke)
    stop.set()
    t.join()
    assert ticks, "another Python thread ran during the previews"


def test_the_stubs_name_what_the_module_has():
    import ast

    stub = ast.parse((pathlib.Path(__file__).parents[1] / "croquis.pyi").read_text())
    for node in stub.body:
        if isinstance(node, ast.ClassDef):
            cls = getattr(croquis, node.name)
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    assert hasattr(cls, item.name), f"{node.name}.{item.name} is in the stubs, not the module"
            stubbed = {i.name for i in node.body if isinstance(i, ast.FunctionDef)}
            public = {n for n in vars(cls) if not n.startswith("_")}
            assert public <= stubbed, f"{node.name}: {sorted(public - stubbed)} lack stubs"


def test_a_pose_drags_the_hand_held_to_it(session):
    # B stands where A does, B's left hand on A's left hand; a line of
    # action poses A's spine and right leg: B's hand follows A's.
    a, b = session.load_path(BVH), session.load_path(BVH)
    camera = session.framing_camera(a, 100, 100)
    names = session.controllers(a)
    lw = names.index("LeftWrist")
    world = session.pose_at(a, 100.0)
    ends = camera.project(world[[names.index("Head_end"), names.index("RightToe_end")], :3, 3])
    stroke = np.linspace(ends[0], ends[1], 20) + np.array([30.0, 0.0], dtype=np.float32)
    held = [{"character": b, "controller": "LeftWrist",
             "to": {"character": a, "controller": "LeftWrist"}, "frames": [90, 110]}]
    with pytest.raises(croquis.ArgumentError):
        session.pose_with_contacts(a, 100.0, camera, stroke, [{**held[0], "controller": "Tail"}])
    assert not session.undo(a), "a refused call commits nothing"
    done = session.pose_with_contacts(a, 100.0, camera, stroke, held)
    assert done["moved"] == [a, b] and done["out_of_reach"] == []
    moved = np.linalg.norm(session.pose_at(a, 100.0)[lw, :3, 3] - world[lw, :3, 3])
    apart = np.linalg.norm(session.pose_at(a, 100.0)[lw, :3, 3] - session.pose_at(b, 100.0)[lw, :3, 3])
    arm = sum(np.linalg.norm(world[names.index(x), :3, 3] - world[names.index(y), :3, 3])
              for x, y in (("LeftShoulder", "LeftElbow"), ("LeftElbow", "LeftWrist")))
    print(f"pose with contacts: A's hand moved {moved / arm:.3f} x arm, hands {apart / arm:.1e} x arm apart")
    assert moved >= 0.05 * arm, "A's hand moved with the pose"
    assert apart <= 1e-4 * arm and done["contact_error"][0] <= 1e-4 * arm
    off = session.pose_with_contacts(a, 100.0, camera, stroke, [{**held[0], "frames": [0, 10]}])
    assert off["moved"] == [a] and off["contact_error"] == [None], off
    assert session.undo(b) and not session.undo(b), "B's one edit undone alone"


def split_glb(folder):
    """CesiumMan.glb as a ``.gltf`` document with its buffer in ``skin.bin``."""
    import json
    import struct

    glb = GLB.read_bytes()
    (json_len,) = struct.unpack_from("<I", glb, 12)
    (bin_len,) = struct.unpack_from("<I", glb, 20 + json_len)
    (folder / "skin.bin").write_bytes(glb[28 + json_len:28 + json_len + bin_len])
    doc = json.loads(glb[20:20 + json_len])
    doc["buffers"][0]["uri"] = "skin.bin"
    return doc


def test_a_gltf_naming_a_file_outside_its_folder_is_refused(session, tmp_path):
    """docs/errors.md: buffer URIs resolve only inside the glTF's folder;
    an absolute path, a `../` escape, a `file:` URI and a symbolic link are
    refused, naming the URI."""
    import json

    inside, outside = tmp_path / "in", tmp_path / "outside"
    inside.mkdir()
    outside.mkdir()
    doc = split_glb(inside)
    (inside / "skin.gltf").write_text(json.dumps(doc))
    assert session.load_path(inside / "skin.gltf") == 0
    (outside / "skin.bin").write_bytes((inside / "skin.bin").read_bytes())
    (inside / "link.bin").symlink_to(outside / "skin.bin")
    cases = {
        "abs": (str(outside / "skin.bin"), "is an absolute path"),
        "up": ("../outside/skin.bin", "climbs out"),
        "file": ((outside / "skin.bin").as_uri(), "has a scheme"),
        "link": ("link.bin", "symbolic link"),
    }
    for name, (uri, words) in cases.items():
        doc["buffers"][0]["uri"] = uri
        path = inside / f"{name}.gltf"
        path.write_text(json.dumps(doc))
        with pytest.raises(croquis.SceneError, match=words) as refused:
            session.load_path(path)
        assert uri in str(refused.value)
    assert len(session) == 1, "nothing loaded from the refused files"
