//! A session's steady state allocates nothing: once an edit is set up,
//! previews of a moving stroke and `pose_at` calls reuse their storage.
//! Counted by a global allocator that counts this thread's allocations
//! only (the harness's other threads allocate as they like). Runs the
//! engine's CPU route (`Engine` with `BackendChoice::Cpu`), the one a host
//! without a device gets.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::import;
use croquis_engine::session::{Session, TrajectoryEdit};
use croquis_engine::tools::trajectory::FollowOptions;
use croquis_engine::{BackendChoice, Engine, EngineOptions};
use croquis_tests::{data_dir, drawn_request};
use glam::Mat4;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // `try_with`: the thread-locals may be gone while a thread exits.
    let counting = COUNTING.try_with(Cell::get).unwrap_or(false);
    if counting {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
    }
}

// SAFETY: every call forwards to the system allocator unchanged; the
// counters are const-initialised thread-locals, which never allocate.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Allocations `f` makes on this thread.
fn allocations(f: impl FnOnce()) -> u64 {
    COUNT.with(|c| c.set(0));
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    COUNT.with(Cell::get)
}

#[test]
fn previews_and_pose_at_allocate_nothing_in_steady_state() {
    let Some(data) = data_dir() else { return };
    let file = data.join("bvh/cmu_131_01_start_walk_stop.bvh");
    let scene = import::load(&file, &Default::default()).unwrap();
    let (rig, base) = (&scene.rig, &scene.clips[0]);
    let engine = Engine::new(&EngineOptions {
        backend: BackendChoice::Cpu,
        ..Default::default()
    })
    .unwrap();
    let mut session = Session::new(engine);
    let ch = session.load_path(&file, 0).unwrap();
    // Ten pen positions, built before counting.
    let edits: Vec<TrajectoryEdit> = (0..10)
        .map(|k| TrajectoryEdit {
            request: drawn_request(rig, base, "LeftWrist", 200, 319, k as f32 * 0.3),
            follow: Some(FollowOptions::default()),
        })
        .collect();
    let mut world = vec![Mat4::IDENTITY; rig.len()];
    // Warm-up: the setup and every buffer's first growth.
    for e in &edits {
        session.preview_trajectory(ch, e).unwrap();
    }
    session.pose_at(ch, 250.0, &mut world).unwrap();
    session.pose_at(ch, 10.0, &mut world).unwrap();
    let previews = allocations(|| {
        for _ in 0..5 {
            for e in &edits {
                session.preview_trajectory(ch, e).unwrap();
            }
        }
    });
    assert_eq!(previews, 0, "50 previews allocated {previews} times");
    let poses = allocations(|| {
        for f in 0..1000 {
            // Inside the preview's interval and outside it.
            session.pose_at(ch, (f % 400) as f32, &mut world).unwrap();
        }
    });
    assert_eq!(poses, 0, "1000 pose_at calls allocated {poses} times");
    assert_eq!(session.setups(), 1);
    // The count can fail: a new setup allocates.
    let moved = TrajectoryEdit {
        request: drawn_request(rig, base, "LeftWrist", 201, 319, 0.0),
        follow: Some(FollowOptions::default()),
    };
    let setup = allocations(|| {
        session.preview_trajectory(ch, &moved).unwrap();
    });
    assert!(setup > 0, "a new setup was counted as allocation-free");
}
