//! `include/croquis.h` is what cbindgen generates from the crate today: a
//! stale header fails here (`CROQUIS_BLESS=1` rewrites it).

#![allow(clippy::expect_used, clippy::unwrap_used)]

#[test]
fn the_header_is_current() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let config = cbindgen::Config::from_file(format!("{dir}/cbindgen.toml")).unwrap();
    let bindings = cbindgen::Builder::new()
        .with_crate(dir)
        .with_config(config)
        .generate()
        .expect("cbindgen reads the crate");
    let mut generated = Vec::new();
    bindings.write(&mut generated);
    let path = format!("{dir}/include/croquis.h");
    if std::env::var("CROQUIS_BLESS").as_deref() == Ok("1") {
        std::fs::write(&path, &generated).unwrap();
    }
    let committed = std::fs::read(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "{path} is stale: regenerate it with CROQUIS_BLESS=1 cargo test -p croquis-ffi --test header"
    );
}
