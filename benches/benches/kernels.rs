//! Every kernel, same sizes on every backend, one criterion run:
//! `cargo bench -p croquis-benches`. Ratios read straight off the report.

#![allow(clippy::expect_used, clippy::unwrap_used, missing_docs)]

mod project;

criterion::criterion_main!(project::group);
