//! `include/multicon.h` must be exactly what cbindgen makes of `src/abi.rs` today.

use std::path::PathBuf;

#[test]
fn header_is_current() {
    let crate_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_config(config)
        .with_src(crate_dir.join("src/abi.rs"))
        .generate()
        .expect("cbindgen could not read src/abi.rs")
        .write(&mut generated);
    let generated = String::from_utf8(generated).expect("header is UTF-8");
    let path = crate_dir.join("include/multicon.h");
    if std::env::var_os("MULTICON_BLESS").is_some() {
        std::fs::write(&path, &generated).expect("write header");
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "include/multicon.h is out of date with src/abi.rs; regenerate it with\n  \
         MULTICON_BLESS=1 cargo test -p multicon-sdk --test header\n--- generated ---\n{generated}"
    );
}
