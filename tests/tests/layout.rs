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
