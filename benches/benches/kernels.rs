//! Every kernel, same sizes on every backend, one criterion run:
//! `cargo bench -p croquis-benches`. Ratios read straight off the report.

#![allow(clippy::expect_used, clippy::unwrap_used, missing_docs)]

mod fabrik;
mod project;
mod score;
mod surface;
mod unproject;

criterion::criterion_main!(
    fabrik::group,
    project::group,
    score::group,
    surface::group,
    unproject::group
);
