//! Shared support for the cross-crate tests: the GPU engine under
//! validation, seeded inputs, and mismatch reports.

#![allow(clippy::expect_used, clippy::unwrap_used)]

use croquis_engine::{BackendChoice, Engine, EngineOptions, Validation};

/// Opens the Vulkan engine with the validation layer on.
///
/// Returns `None` (after printing why) only when no device is present and
/// `CROQUIS_REQUIRE_GPU` is not `1`; with it set, a missing device panics,
/// so a GPU test can never skip silently on CI.
pub fn gpu_engine() -> Option<Engine> {
    gpu_engine_with(EngineOptions {
        backend: BackendChoice::Vulkan,
        ..Default::default()
    })
}

/// [`gpu_engine`] with other options (validation and the device filter are
/// always set here). With [`BackendChoice::Auto`] the engine routes by size.
pub fn gpu_engine_with(options: EngineOptions) -> Option<Engine> {
    let options = EngineOptions {
        validation: Validation::Required,
        device_filter: std::env::var("CROQUIS_DEVICE").ok(),
        gpu_min_works: options.gpu_min_works.or(Some(0)),
        ..options
    };
    let opened = Engine::new(&options).and_then(|e| match e.fallback_reason() {
        Some(why) => Err(croquis_engine::EngineError::Unavailable(why.to_string())),
        None => Ok(e),
    });
    match opened {
        Ok(e) => {
            let info = e.device_info().expect("a Vulkan engine has a device");
            eprintln!(
                "GPU test on `{}` ({}), validation layer on",
                info.name, info.device_type
            );
            Some(e)
        }
        Err(err) if std::env::var("CROQUIS_REQUIRE_GPU").as_deref() != Ok("1") => {
            eprintln!("SKIPPING GPU TEST: no Vulkan device ({err}); set CROQUIS_REQUIRE_GPU=1 to make this a failure");
            None
        }
        Err(err) => panic!("CROQUIS_REQUIRE_GPU=1 but no Vulkan device: {err}"),
    }
}

/// Fails the test if the validation layer reported anything.
pub fn assert_no_validation_messages(engine: &Engine) {
    let messages = engine.take_validation_messages();
    assert!(
        messages.is_empty(),
        "{} validation message(s):\n{}",
        messages.len(),
        messages.join("\n")
    );
}

/// PCG32 (O'Neill), seeded: reproducible inputs without a dependency.
pub struct Pcg32 {
    state: u64,
}

impl Pcg32 {
    /// A generator for `seed`.
    pub fn new(seed: u64) -> Self {
        let mut r = Self { state: 0 };
        r.next_u32();
        r.state = r.state.wrapping_add(seed);
        r.next_u32();
        r
    }

    /// Next 32 random bits.
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        xorshifted.rotate_right((old >> 59) as u32)
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * (self.next_u32() >> 8) as f32 / (1u32 << 24) as f32
    }
}

/// Compares two float sequences; on failure lists the first 10 mismatches
/// with index, absolute and relative difference. Returns the max abs diff.
pub fn assert_close(label: &str, a: &[f32], b: &[f32], abs_tol: f32, rel_tol: f32) -> f32 {
    assert_eq!(a.len(), b.len(), "{label}: lengths differ");
    let mut worst = 0.0f32;
    let mut bad = Vec::new();
    for (i, (&x, &y)) in a.iter().zip(b).enumerate() {
        let d = (x - y).abs();
        let same_nan = x.is_nan() && y.is_nan();
        if !same_nan {
            worst = worst.max(d);
        }
        let within = d <= abs_tol + rel_tol * x.abs().max(y.abs());
        if !same_nan && !within {
            bad.push(format!(
                "  [{i}] {x} vs {y}: abs {d:e}, rel {:e}",
                d / x.abs().max(y.abs()).max(f32::MIN_POSITIVE)
            ));
        }
    }
    assert!(
        bad.is_empty(),
        "{label}: {} mismatches (first 10):\n{}",
        bad.len(),
        bad[..bad.len().min(10)].join("\n")
    );
    worst
}

/// The shared real-data folder (`CROQUIS_TEST_DATA`, default
/// `../shared/data`). `None` (after a loud line on stderr) when it is
/// missing, unless `CROQUIS_REQUIRE_DATA=1`, which makes that a failure.
pub fn data_dir() -> Option<std::path::PathBuf> {
    let dir = std::env::var_os("CROQUIS_TEST_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data").into());
    if dir.is_dir() {
        return Some(dir);
    }
    assert!(
        std::env::var("CROQUIS_REQUIRE_DATA").as_deref() != Ok("1"),
        "CROQUIS_REQUIRE_DATA=1 but {} is missing",
        dir.display()
    );
    eprintln!(
        "!!!!! SKIPPED: test data folder {} not found (set CROQUIS_TEST_DATA) !!!!!",
        dir.display()
    );
    None
}
