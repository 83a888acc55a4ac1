//! benches/adaptive_loop.rs links four plugin crates (rls, kfp, mapc and the heater) to step
//! them through their Rust implementations, and each crate defines the plugin ABI's entry point
//! `multicon_plugin_descriptor` for its shared library. The bench never calls it, so its linker
//! may keep any one of the definitions. The library and its tests are linked as before.

fn main() {
    println!("cargo::rustc-link-arg-benches=-Wl,--allow-multiple-definition");
}
