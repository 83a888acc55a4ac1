//! Plugins through the ABI: Rust and C plugins load and describe themselves; mismatched,
//! foreign and symbol-less libraries are refused with messages that say what differs.

use multicon::ffi::plugin::{LoadError, PluginLibrary, PluginRegistry, library_file_name};
use multicon_sdk::abi::MC_ABI_MINOR;
use multicon_sdk::{Kind, Role, Shape};
use multicon_tests::{Csv, MINIMAL_C_PLUGIN, build_c_plugin, build_gain_plugin, run_sim};
use std::path::Path;
use std::time::Duration;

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
    let expected = format!("plugin was built for ABI 2.{MC_ABI_MINOR}, this host speaks ABI 1.{MC_ABI_MINOR}");
    assert!(text.contains(&expected), "{text}");
    assert!(text.contains("major versions differ"), "{text}");
    assert!(text.contains("libmulticon_act_minimal"), "the message names the file: {text}");
}

#[test]
fn a_plugin_needing_a_newer_minor_is_refused() {
    let err = load_minimal(&["-DABI_MINOR=7"]).expect_err("refused").to_string();
    assert!(err.contains(&format!("plugin needs ABI 1.7, this host speaks ABI 1.{MC_ABI_MINOR}")), "{err}");
}

#[test]
fn a_descriptor_smaller_than_its_version_needs_is_refused() {
    let err = load_minimal(&["-DDESC_SIZE=16"]).expect_err("refused").to_string();
    let full = std::mem::size_of::<multicon_sdk::abi::McPluginDescriptor>();
    assert!(err.contains(&format!("descriptor is 16 bytes but ABI 1.{MC_ABI_MINOR} needs at least {full}")), "{err}");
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

#[test]
fn a_plugin_of_an_older_minor_still_loads() {
    // Minor 1 only appended a field to McHost, which the host sizes: a minor-0 plugin is fine.
    let lib = load_minimal(&["-DABI_MINOR=0"]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(lib.abi_minor, 0);
}

/// A C plugin that outputs the `McHost.period` its create saw (-1 if the host's struct is too
/// short to hold it): the C header's layout and the host's value, through the ABI.
const PERIOD_AT_CREATE: &str = r#"
#include <stddef.h>
#include <stdlib.h>
#include "multicon.h"
static const McPortDesc PORTS[] = {
    {"period", MC_ROLE_OUTPUT, 0, {MC_KIND_SCALAR, 1, 1}, 0, "s", "McHost.period at create", NULL, 0},
};
static int32_t create(const McValue *p, size_t n, const McHost *h, void **out, McErrorBuf e) {
    (void)p; (void)n; (void)e;
    double *seen = malloc(sizeof *seen);
    *seen = h->size >= offsetof(McHost, period) + sizeof(double) ? h->period : -1.0;
    *out = seen;
    return MC_OK;
}
static int32_t step(void *i, const McStepContext *c, McErrorBuf e) {
    (void)e;
    c->outputs[0].data[0] = *(const double *)i;
    return MC_OK;
}
static void destroy(void *i) { free(i); }
static const McPluginDescriptor D = {
    .abi_major = MC_ABI_MAJOR, .abi_minor = MC_ABI_MINOR, .size = sizeof(McPluginDescriptor),
    .port_desc_size = sizeof(McPortDesc), .name = "period", .version = "0.1.0",
    .description = "reports the period it was created for", .ports = PORTS, .n_ports = 1,
    .create = create, .step = step, .destroy = destroy,
};
const McPluginDescriptor *multicon_plugin_descriptor(void) { return &D; }
"#;

#[test]
fn create_is_told_the_period_of_its_instances_loop() {
    let dir = tempfile::tempdir().unwrap();
    build_c_plugin(PERIOD_AT_CREATE, "period", dir.path(), &[]);
    let (fast, slow) = (dir.path().join("fast.csv"), dir.path().join("slow.csv"));
    let config = format!(
        r#"
[[instance]]
name = "in_fast"
plugin = "period"
alias = {{ period = "fast_period" }}

[[instance]]
name = "in_slow"
plugin = "period"
alias = {{ period = "slow_period" }}

[[loop]]
name = "fast"
period = "250ms"
tasks = ["in_fast"]

[[loop]]
name = "slow"
period = 2
tasks = ["in_slow"]

[[historian]]
file = "{}"
loop = "fast"
variables = ["fast_period"]

[[historian]]
file = "{}"
loop = "slow"
variables = ["slow_period"]
"#,
        fast.display(),
        slow.display()
    );
    run_sim(&config, dir.path(), Duration::from_secs(4));
    // Exact: 0.25 and 2 are binary fractions, passed as the same f64 the loop runs with.
    let seen = |file: &Path, column: &str| Csv::read(file).column(column);
    assert!(seen(&fast, "fast_period").iter().all(|&p| p == 0.25), "{:?}", seen(&fast, "fast_period"));
    assert!(seen(&slow, "slow_period").iter().all(|&p| p == 2.0), "{:?}", seen(&slow, "slow_period"));
    assert!(!seen(&slow, "slow_period").is_empty());
}
