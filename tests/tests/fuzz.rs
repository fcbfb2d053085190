//! Fuzzing on the stable toolchain: every parser and batch decoder fed
//! mutations of real seeds for a bounded time, under `catch_unwind`.
//! A panic, an input taking over 10 s, or one whose peak memory passes
//! 2 GiB (measured by this binary's global allocator) fails the test; the
//! input is saved to `target/fuzz-crashers/` to become a regression input
//! in `tests/fuzz/regressions/<target>/`, which every run replays first.
//!
//! `CROQUIS_FUZZ_SECONDS` (default 2) is the time per target;
//! `CROQUIS_FUZZ_SEED` picks the mutation sequence (default: the clock,
//! printed, so a failure can be replayed).

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::batch::manifest::Manifest;
use croquis_engine::export::{self, AnimationSlot, ExportOptions, Format};
use croquis_engine::import::{self, ImportOptions};
use croquis_engine::kernel::{output_len, CpuRunner, Kernel, Runner};
use croquis_engine::kernels;
use croquis_engine::model::rig::Rig;
use croquis_engine::model::stroke::{Stroke, StrokeSample};
use croquis_tests::Pcg32;
use std::alloc::{GlobalAlloc, Layout, System};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Most bytes one input may hold live at once.
const MAX_INPUT_PEAK: usize = 2 << 30;

/// The system allocator, counting live bytes and their peak (this binary
/// runs one test, so the counts are the fuzzed input's).
struct Peak;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(bytes: usize) {
    let now = LIVE.fetch_add(bytes, Ordering::Relaxed) + bytes;
    PEAK.fetch_max(now, Ordering::Relaxed);
}

// SAFETY: every call forwards to the system allocator unchanged; the
// counters are atomics.
unsafe impl GlobalAlloc for Peak {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller's contract is passed on.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as above.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: as above.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
            grew(new_size);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOCATOR: Peak = Peak;

/// Runs `f`; returns its result and the most bytes it held live at once.
fn peak_of<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = LIVE.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let out = f();
    (out, PEAK.load(Ordering::Relaxed).saturating_sub(base))
}

/// Values that break careless code, spliced over numbers.
const NASTY: [&str; 12] = [
    "0",
    "-0",
    "1e39",
    "-1e39",
    "1e-45",
    "4294967295",
    "4294967296",
    "-2147483649",
    "18446744073709551615",
    "NaN",
    "1e308",
    "999999999999",
];

struct Mutator {
    rng: Pcg32,
}

impl Mutator {
    fn below(&mut self, n: usize) -> usize {
        (self.rng.next_u32() as usize) % n.max(1)
    }

    /// One to four random edits of `seed` (and sometimes a splice of
    /// `other`).
    fn mutate(&mut self, seed: &[u8], other: &[u8]) -> Vec<u8> {
        let mut data = seed.to_vec();
        for _ in 0..=self.below(4) {
            let len = data.len();
            match self.below(8) {
                0 if len > 0 => {
                    let i = self.below(len);
                    data[i] ^= 1 << self.below(8);
                }
                1 if len > 0 => {
                    let i = self.below(len);
                    data[i] = self.rng.next_u32() as u8;
                }
                2 => {
                    let i = self.below(len + 1);
                    let n = 1 + self.below(8);
                    let bytes: Vec<u8> = (0..n).map(|_| self.rng.next_u32() as u8).collect();
                    data.splice(i..i, bytes);
                }
                3 if len > 1 => {
                    let i = self.below(len);
                    let n = 1 + self.below((len - i).min(64));
                    data.drain(i..i + n);
                }
                4 if len > 1 => {
                    let i = self.below(len);
                    let n = 1 + self.below((len - i).min(64));
                    let copy = data[i..i + n].to_vec();
                    let at = self.below(len);
                    data.splice(at..at, copy);
                }
                5 if !other.is_empty() && len > 0 => {
                    let i = self.below(len);
                    let j = self.below(other.len());
                    data.truncate(i);
                    data.extend_from_slice(&other[j..]);
                }
                6 => {
                    // A number replaced by a nasty value.
                    let digits: Vec<usize> = data
                        .iter()
                        .enumerate()
                        .filter(|(_, b)| b.is_ascii_digit())
                        .map(|(i, _)| i)
                        .collect();
                    if let Some(&start) = digits.get(self.below(digits.len())) {
                        let end = (start..data.len())
                            .find(|&k| !matches!(data[k], b'0'..=b'9' | b'.' | b'e' | b'-'))
                            .unwrap_or(data.len());
                        let nasty = NASTY[self.below(NASTY.len())].as_bytes().to_vec();
                        data.splice(start..end, nasty);
                    }
                }
                _ if len > 0 => data.truncate(self.below(len)),
                _ => {}
            }
        }
        data
    }
}

/// What one target reads.
type Target = fn(&[u8]);

fn rig_json(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(rig) = Rig::from_json(text) {
            let again = Rig::from_json(&rig.to_json()).expect("a rig's own JSON reads back");
            assert_eq!(again.names(), rig.names(), "same rig");
        }
    }
}

fn bvh(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(scene) = import::bvh::parse(text, "fuzz") {
            written_back(&scene, Format::Bvh);
        }
    }
}

fn gltf(data: &[u8]) {
    if let Ok(scene) = import::gltf::from_slice(data, &ImportOptions::default()) {
        written_back(&scene, Format::Glb);
    }
}

/// An imported scene exports without a panic (errors are fine), and what
/// it writes reads back.
fn written_back(scene: &import::ImportedScene, format: Format) {
    let Some(clip) = scene.clips.first() else {
        return;
    };
    let options = ExportOptions {
        format,
        source_clip: 0,
        slot: AnimationSlot::Replace,
    };
    if let Ok(encoded) = export::encode(scene, clip, &[], &options, "fuzz.bin") {
        let back = match format {
            Format::Bvh => {
                import::bvh::parse(std::str::from_utf8(&encoded.main).unwrap(), "b").map(|_| ())
            }
            _ => import::gltf::from_slice(&encoded.main, &ImportOptions::default()).map(|_| ()),
        };
        assert!(
            back.is_ok(),
            "our own {format:?} reads back: {:?}",
            back.err()
        );
    }
}

fn stroke_json(data: &[u8]) {
    if let Ok(samples) = serde_json::from_slice::<Vec<StrokeSample>>(data) {
        let _ = Stroke::new(samples);
    }
}

fn manifest(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let toml = text.contains("[[jobs]]");
        if let Ok(m) = Manifest::parse(text, toml, Path::new("/fuzz")) {
            let _ = m.shard(1, 2);
        }
    }
}

/// A kernel batch as `croquis kernel` reads it, sized and run on the CPU
/// reference when small: the seam must refuse what is inconsistent.
fn kernel_batch<K: Kernel>(data: &[u8]) {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields, bound = "")]
    struct Batch<K: Kernel> {
        params: K::Params,
        table: Vec<K::Table>,
        items: Vec<K::Item>,
    }
    let Ok(batch) = serde_json::from_slice::<Batch<K>>(data) else {
        return;
    };
    let Ok(len) = output_len::<K>(&batch.params, &batch.items) else {
        return;
    };
    if len > 1 << 16 {
        return;
    }
    let mut out = vec![bytemuck::Zeroable::zeroed(); len];
    let _ = CpuRunner::Seq.run::<K>(&batch.params, &batch.table, &batch.items, &mut out);
}

fn batch_seed<K: Kernel>() -> Vec<u8> {
    let table: Vec<K::Table> = vec![bytemuck::Zeroable::zeroed(); 2];
    let items: Vec<K::Item> = vec![bytemuck::Zeroable::zeroed(); 4];
    let params: K::Params = bytemuck::Zeroable::zeroed();
    let value = serde_json::json!({ "params": params, "table": table, "items": items });
    value.to_string().into_bytes()
}

fn seeds(name: &str) -> Vec<Vec<u8>> {
    let repo = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let file = |p: PathBuf| std::fs::read(p).unwrap_or_default();
    let data = croquis_tests::data_dir();
    match name {
        "rig_json" => std::fs::read_dir(repo.join("engine/tests/fixtures"))
            .unwrap()
            .map(|e| file(e.unwrap().path()))
            .chain([croquis_engine::demo::character().0.to_json().into_bytes()])
            .collect(),
        "bvh" => {
            let mut out = vec![SMALL_BVH.as_bytes().to_vec()];
            if let Some(d) = &data {
                // The CMU hierarchy with its first three frames.
                let text = String::from_utf8(file(d.join("bvh/cmu_131_01_start_walk_stop.bvh"))).unwrap();
                let motion = text.find("MOTION").unwrap();
                let frames: Vec<&str> = text[motion..].lines().skip(3).take(3).collect();
                out.push(format!("{}MOTION\nFrames: 3\nFrame Time: 0.008333\n{}\n", &text[..motion], frames.join("\n")).into_bytes());
            }
            out
        }
        "gltf" => data
            .iter()
            .flat_map(|d| [file(d.join("gltf/SimpleSkin.gltf")), file(d.join("gltf/RiggedSimple.glb"))])
            .collect(),
        "stroke_json" => vec![
            br#"[{"x": 10, "y": 20, "t": 0}, {"x": 30, "y": 5, "t": 0.1, "frame": 3}, {"x": 50, "y": 40, "t": 0.2}]"#.to_vec(),
        ],
        "manifest" => {
            let doc = std::fs::read_to_string(repo.join("docs/batch.md")).unwrap();
            let start = doc.find("```toml\n").unwrap() + 8;
            let end = start + doc[start..].find("```").unwrap();
            vec![
                doc.as_bytes()[start..end].to_vec(),
                br#"{"defaults": {"format": "glb"}, "jobs": [{"id": "a", "input": "a.glb", "edits": [{"kind": "trajectory", "controllers": ["x"], "first": 1, "last": 9, "offset": [1, 2]}]}]}"#.to_vec(),
            ]
        }
        "project" => vec![batch_seed::<kernels::project::Project>()],
        "unproject" => vec![batch_seed::<kernels::unproject::Unproject>()],
        "fabrik" => vec![batch_seed::<kernels::fabrik::Fabrik>()],
        "score" => vec![batch_seed::<kernels::score::Score>()],
        "surface" => vec![batch_seed::<kernels::surface::Surface>()],
        _ => Vec::new(),
    }
}

const SMALL_BVH: &str = "HIERARCHY\nROOT hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n  JOINT knee\n  {\n    OFFSET 0 -1 0\n    CHANNELS 2 Yrotation Xrotation\n    End Site\n    {\n      OFFSET 0 -1 0\n    }\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n0 1 0 0 0 0 0 0\n1 1 0 0 0 0 0 90\n";

/// Every target, run for the time budget; the counts are printed.
#[test]
fn every_parser_survives_mutated_input() {
    let targets: [(&str, Target); 10] = [
        ("rig_json", rig_json),
        ("bvh", bvh),
        ("gltf", gltf),
        ("stroke_json", stroke_json),
        ("manifest", manifest),
        ("project", kernel_batch::<kernels::project::Project>),
        ("unproject", kernel_batch::<kernels::unproject::Unproject>),
        ("fabrik", kernel_batch::<kernels::fabrik::Fabrik>),
        ("score", kernel_batch::<kernels::score::Score>),
        ("surface", kernel_batch::<kernels::surface::Surface>),
    ];
    let seconds: f64 = std::env::var("CROQUIS_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2.0);
    let seed: u64 = std::env::var("CROQUIS_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_secs()
        });
    eprintln!("fuzz: seed {seed}, {seconds} s per target");
    let (_, meter) = peak_of(|| std::hint::black_box(vec![1u8; 1 << 20]).len());
    assert!(
        meter >= 1 << 20,
        "the memory meter missed a 1 MiB allocation"
    );
    let repo = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let crashers = repo.join("target/fuzz-crashers");
    let mut failures = Vec::new();
    for (name, target) in targets {
        // Regression inputs first.
        let regressions = repo.join("tests/fuzz/regressions").join(name);
        for entry in std::fs::read_dir(&regressions).into_iter().flatten() {
            let path = entry.unwrap().path();
            let input = std::fs::read(&path).unwrap();
            if catch_unwind(AssertUnwindSafe(|| target(&input))).is_err() {
                failures.push(format!(
                    "{name}: regression {} panics again",
                    path.display()
                ));
            }
        }
        let pool = seeds(name);
        assert!(!pool.is_empty() || name == "gltf", "{name} has seeds");
        if pool.is_empty() {
            continue;
        }
        let mut m = Mutator {
            rng: Pcg32::new(seed ^ name.len() as u64),
        };
        let (start, mut execs, mut slowest, mut heaviest) =
            (Instant::now(), 0u64, Duration::ZERO, 0usize);
        while start.elapsed().as_secs_f64() < seconds {
            let a = &pool[m.below(pool.len())];
            let b = &pool[m.below(pool.len())];
            let input = m.mutate(a, b);
            let t = Instant::now();
            let (result, peak) = peak_of(|| catch_unwind(AssertUnwindSafe(|| target(&input))));
            slowest = slowest.max(t.elapsed());
            heaviest = heaviest.max(peak);
            execs += 1;
            if result.is_err() || t.elapsed() > Duration::from_secs(10) || peak > MAX_INPUT_PEAK {
                std::fs::create_dir_all(&crashers).unwrap();
                let path = crashers.join(format!("{name}-{seed}-{execs}.bin"));
                std::fs::write(&path, &input).unwrap();
                let what = if result.is_err() {
                    "panic"
                } else if peak > MAX_INPUT_PEAK {
                    "over 2 GiB"
                } else {
                    "over 10 s"
                };
                failures.push(format!("{name}: {what} on {}", path.display()));
            }
        }
        eprintln!(
            "fuzz {name}: {execs} executions, slowest {:.1} ms, peak memory {:.1} MiB",
            slowest.as_secs_f64() * 1e3,
            heaviest as f64 / (1 << 20) as f64
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
