//! The Rust Pod batch types and the shaders' reflected std430 structs agree.

#![allow(clippy::expect_used)]

use croquis_engine::layout_check::{check_kernel_layout, compare};
use croquis_reference::kernels::project::Project;
use croquis_reference::layout::FieldLayout;
use croquis_shaders::shader;

#[test]
fn every_kernel_layout_matches_its_shader() {
    let s = shader("project").expect("project.comp is compiled");
    check_kernel_layout::<Project>(s).expect("project layouts agree");
    check_kernel_layout::<croquis_reference::kernels::surface::Surface>(
        shader("surface").expect("surface.comp is compiled"),
    )
    .expect("surface layouts agree");
    check_kernel_layout::<croquis_reference::kernels::fabrik::Fabrik>(
        shader("fabrik").expect("fabrik.comp is compiled"),
    )
    .expect("fabrik layouts agree");
    check_kernel_layout::<croquis_reference::kernels::score::Score>(
        shader("score").expect("score.comp is compiled"),
    )
    .expect("score layouts agree");
    check_kernel_layout::<croquis_reference::kernels::unproject::Unproject>(
        shader("unproject").expect("unproject.comp is compiled"),
    )
    .expect("unproject layouts agree");
}

/// A `ScreenPoint` with a field the shader does not have.
#[repr(C)]
#[derive(Clone, Copy)]
struct ScreenPointPlus {
    pixel: [f32; 2],
    depth: f32,
    flags: u32,
    extra: f32,
}
croquis_reference::field_layout!(ScreenPointPlus {
    pixel,
    depth,
    flags,
    extra
});

/// A `ScreenPoint` with two fields swapped.
#[repr(C)]
#[derive(Clone, Copy)]
struct ScreenPointSwapped {
    pixel: [f32; 2],
    flags: u32,
    depth: f32,
}
croquis_reference::field_layout!(ScreenPointSwapped {
    pixel,
    flags,
    depth
});

#[test]
fn the_layout_check_catches_an_added_or_moved_field() {
    let s = shader("project").expect("compiled");
    let out = s
        .bindings
        .iter()
        .find(|b| b.binding == 2)
        .expect("binding 2")
        .row;
    let added = compare::<ScreenPointPlus>("ScreenPointPlus", &out);
    assert!(
        added.is_err_and(|e| e.contains("20 bytes")),
        "an added field must fail the size check"
    );
    let swapped = compare::<ScreenPointSwapped>("ScreenPointSwapped", &out);
    assert!(
        swapped.is_err(),
        "swapped fields must fail the member check"
    );
    let _ = (ScreenPointPlus::FIELDS, ScreenPointSwapped::FIELDS);
}

/// Every `const` of `shaders/common/*.glsl` as `(name, value)`.
fn glsl_constants() -> Vec<(String, f64)> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../shaders/common");
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).expect("shaders/common") {
        let text = std::fs::read_to_string(entry.expect("entry").path()).expect("readable");
        for line in text.lines() {
            let Some(rest) = line
                .strip_prefix("const uint ")
                .or_else(|| line.strip_prefix("const float "))
            else {
                continue;
            };
            let (name, value) = rest.split_once('=').expect("`const T NAME = VALUE;`");
            let value = value.trim().trim_end_matches(';').trim_end_matches('u');
            let parsed = match value
                .strip_prefix("0x")
                .or_else(|| value.strip_prefix("0X"))
            {
                Some(hex) => u64::from_str_radix(hex, 16).expect("hex") as f64,
                None => value.parse::<f64>().expect("number"),
            };
            out.push((name.trim().to_string(), parsed));
        }
    }
    out
}

/// The constants the shaders share with the CPU reference agree, value for
/// value, and none is defined on one side only (a GLSL-internal sentinel is
/// listed as such).
#[test]
fn every_shared_constant_has_the_same_value_in_glsl_and_rust() {
    use croquis_reference::layout as l;
    let rust: &[(&str, f64)] = &[
        ("FABRIK_ROOT", l::FABRIK_ROOT.into()),
        ("LINK_EFFECTOR", l::LINK_EFFECTOR.into()),
        ("LINK_POLE", l::LINK_POLE.into()),
        ("LINK_HINGE", l::LINK_HINGE.into()),
        ("LINK_CONE", l::LINK_CONE.into()),
        ("FABRIK_MAX_JOINTS", l::FABRIK_MAX_JOINTS.into()),
        ("FABRIK_BAD_BATCH", l::FABRIK_BAD_BATCH.into()),
        ("FABRIK_FAST", l::FABRIK_FAST.into()),
        ("MIN_SEGMENT", l::MIN_SEGMENT.into()),
        ("SCREEN_BEHIND", l::SCREEN_BEHIND.into()),
        ("SCREEN_BAD_CAMERA", l::SCREEN_BAD_CAMERA.into()),
        ("MIN_CLIP_W", l::MIN_CLIP_W.into()),
        ("SCORE_SKIP", l::SCORE_SKIP.into()),
        ("SCORE_NONE", l::SCORE_NONE.into()),
        ("SCORE_EMPTY", l::SCORE_EMPTY.into()),
        ("SCORE_BAD_CANDIDATE", l::SCORE_BAD_CANDIDATE.into()),
        ("SURFACE_BAD_PATCH", l::SURFACE_BAD_PATCH.into()),
        ("SURFACE_BAD_FRAME", l::SURFACE_BAD_FRAME.into()),
        ("MODE_CAMERA_PLANE", l::MODE_CAMERA_PLANE.into()),
        ("MODE_AXIS_PLANE", l::MODE_AXIS_PLANE.into()),
        ("MODE_AXIS_LINE", l::MODE_AXIS_LINE.into()),
        ("UNPROJECT_PARALLEL", l::UNPROJECT_PARALLEL.into()),
        ("UNPROJECT_BEHIND", l::UNPROJECT_BEHIND.into()),
        ("UNPROJECT_BAD_FRAME", l::UNPROJECT_BAD_FRAME.into()),
        ("UNPROJECT_NON_FINITE", l::UNPROJECT_NON_FINITE.into()),
        ("UNPROJECT_BAD_MODE", l::UNPROJECT_BAD_MODE.into()),
        ("PARALLEL_EPS", l::PARALLEL_EPS.into()),
    ];
    // The shader's "no joint" marker in its own index arrays; the CPU
    // driver uses `usize::MAX` in its place and never shares it.
    let glsl_only = ["FABRIK_NONE"];
    let glsl = glsl_constants();
    let mut problems = Vec::new();
    for (name, value) in &glsl {
        match rust.iter().find(|(n, _)| n == name) {
            // GLSL literals are rounded to f32 when compiled.
            Some((_, r)) if (*value as f32) == (*r as f32) => {}
            Some((_, r)) => problems.push(format!("{name}: GLSL {value}, Rust {r}")),
            None if glsl_only.contains(&name.as_str()) => {}
            None => problems.push(format!("{name}: in GLSL, not in the Rust list")),
        }
    }
    for (name, _) in rust {
        if !glsl.iter().any(|(n, _)| n == name) {
            problems.push(format!("{name}: in Rust, not in any GLSL header"));
        }
    }
    eprintln!("{} shared constants compared", rust.len());
    assert!(
        problems.is_empty(),
        "constants differ:\n{}",
        problems.join("\n")
    );
}
