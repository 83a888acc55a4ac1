//! Plugins through the ABI: Rust and C plugins load and describe themselves; mismatched,
//! foreign and symbol-less libraries are refused with messages that say what differs.

use multicon::ffi::plugin::{LoadError, PluginLibrary, PluginRegistry, library_file_name};
use multicon_sdk::{Kind, Role, Shape};
use multicon_tests::{MINIMAL_C_PLUGIN, build_c_plugin, build_gain_plugin};
use std::path::Path;

fn registry_with(dir: &Path) -> PluginRegistry {
    let mut path = vec![dir.to_path_buf()];
    path.extend(multicon::ffi::plugin::default_search_path());
    PluginRegistry::new(path)
}

#[test]
fn every_workspace_plugin_loads_and_describes_its_ports() {
    let dir = tempfile::tempdir().unwrap();
    let mut registry = registry_with(dir.path());
    for (name, inputs, outputs) in [("tf", 1, 2), ("signal", 0, 1), ("sum", 3, 1), ("probe", 1, 3)] {
        let lib = registry.get(name, dir.path()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(lib.name, name);
        assert_eq!(lib.abi_minor, multicon_sdk::abi::MC_ABI_MINOR);
        assert_eq!(lib.ports.iter().filter(|p| p.role == Role::Input).count(), inputs, "{name}");
        assert_eq!(lib.ports.iter().filter(|p| p.role == Role::Output).count(), outputs, "{name}");
        assert!(!lib.description.is_empty());
    }
}

#[test]
fn the_tf_descriptor_read_through_the_abi_matches_its_rust_declaration() {
    use multicon_sdk::Act;
    let dir = tempfile::tempdir().unwrap();
    let lib = registry_with(dir.path()).get("tf", dir.path()).unwrap();
    let declared = multicon_act_tf::Tf::INFO;
    assert_eq!(lib.version, declared.version);
    assert_eq!(lib.ports.len(), declared.ports.len());
    for (got, want) in lib.ports.iter().zip(declared.ports) {
        assert_eq!(got.name, want.name);
        assert_eq!(got.role, want.role);
        assert_eq!(got.shape, want.shape);
        assert_eq!(got.unit, want.unit);
        assert_eq!(got.description, want.description);
        assert_eq!(got.default, want.default);
        assert_eq!(got.fixed, want.fixed);
    }
    // The open transfer-function output and vector parameters survive as open shapes.
    let model = &lib.ports[lib.port_index("model").unwrap()];
    assert_eq!(model.shape, Shape::transfer_function(0, 0));
    assert_eq!(lib.ports[lib.port_index("num").unwrap()].shape.kind, Kind::Vector);
}

#[test]
fn the_c_example_plugin_compiles_loads_and_reports_its_ports() {
    let dir = tempfile::tempdir().unwrap();
    let path = build_gain_plugin(dir.path());
    let lib = PluginLibrary::load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(lib.name, "gain");
    let names: Vec<&str> = lib.ports.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["u", "y", "saturated", "gain", "bias", "lo", "hi"]);
    assert_eq!(lib.ports[2].shape, Shape::flag());
    assert_eq!(lib.ports[5].default, [f64::NEG_INFINITY]);
}

fn load_minimal(flags: &[&str]) -> Result<PluginLibrary, LoadError> {
    let dir = tempfile::tempdir().unwrap();
    let mut all = vec!["-DPLUGIN_NAME=\"minimal\""];
    all.extend_from_slice(flags);
    let path = build_c_plugin(MINIMAL_C_PLUGIN, "minimal", dir.path(), &all);
    PluginLibrary::load(&path)
}

#[test]
fn a_plugin_built_for_this_abi_loads() {
    let lib = load_minimal(&[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(lib.name, "minimal");
    assert!(lib.ports.is_empty());
}

#[test]
fn a_plugin_of_another_major_version_is_refused_with_both_versions() {
    let err = load_minimal(&["-DABI_MAJOR=2"]).expect_err("refused");
    assert!(matches!(err, LoadError::AbiMismatch { .. }), "{err}");
    let text = err.to_string();
    assert!(text.contains("plugin was built for ABI 2.0, this host speaks ABI 1.0"), "{text}");
    assert!(text.contains("major versions differ"), "{text}");
    assert!(text.contains("libmulticon_act_minimal"), "the message names the file: {text}");
}

#[test]
fn a_plugin_needing_a_newer_minor_is_refused() {
    let err = load_minimal(&["-DABI_MINOR=7"]).expect_err("refused").to_string();
    assert!(err.contains("plugin needs ABI 1.7, this host speaks ABI 1.0"), "{err}");
}

#[test]
fn a_descriptor_smaller_than_its_version_needs_is_refused() {
    let err = load_minimal(&["-DDESC_SIZE=16"]).expect_err("refused").to_string();
    let full = std::mem::size_of::<multicon_sdk::abi::McPluginDescriptor>();
    assert!(err.contains(&format!("descriptor is 16 bytes but ABI 1.0 needs at least {full}")), "{err}");
}

#[test]
fn a_file_that_is_not_a_library_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(library_file_name("junk"));
    std::fs::write(&path, b"this is not an ELF shared object\n").unwrap();
    let err = PluginLibrary::load(&path).expect_err("refused");
    assert!(matches!(err, LoadError::NotALibrary { .. }), "{err}");
    assert!(err.to_string().contains("not a loadable shared library"), "{err}");
    // Through a config, the same error appears at the plugin's line.
    let config = "[[instance]]\nname = \"j\"\nplugin = \"junk\"\n";
    let e = multicon_tests::build(config, dir.path()).err().unwrap();
    assert_eq!(e.0[0].line, 3, "{e}");
    assert!(e.0[0].message.contains("not a loadable shared library"), "{e}");
}

#[test]
fn a_library_without_the_entry_point_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = build_c_plugin("int some_function(void) { return 42; }\n", "nosymbol", dir.path(), &[]);
    let err = PluginLibrary::load(&path).expect_err("refused");
    assert!(matches!(err, LoadError::MissingSymbol { .. }), "{err}");
    assert!(err.to_string().contains("does not export `multicon_plugin_descriptor`"), "{err}");
}

#[test]
fn a_library_whose_name_differs_from_its_file_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    build_c_plugin(MINIMAL_C_PLUGIN, "alpha", dir.path(), &["-DPLUGIN_NAME=\"beta\""]);
    let err = registry_with(dir.path()).get("alpha", dir.path()).expect_err("refused");
    assert!(err.contains("calls itself 'beta', not 'alpha'"), "{err}");
}
