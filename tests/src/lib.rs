//! Helpers for the end-to-end tests: write configs, build C plugins with the system compiler,
//! run systems, read historian files back.

pub mod forwarder;
pub mod hosts;
pub mod serial;
pub mod steps;

use multicon::diag::{Diagnostics, Source};
use multicon::engine::{Engine, RunOptions};
use multicon::report::RunReport;
use multicon::wiring::{self, BuildOptions, ClockKind, System};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// The workspace's root directory.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ is in the workspace").to_path_buf()
}

/// The directory with the SDK's C header.
pub fn sdk_include() -> PathBuf {
    workspace_root().join("sdk/include")
}

/// Compile C source `code` into `dir/libmulticon_act_<name>.so` with the system C compiler.
pub fn build_c_plugin(code: &str, name: &str, dir: &Path, extra_flags: &[&str]) -> PathBuf {
    let src = dir.join(format!("{name}.c"));
    std::fs::write(&src, code).expect("write C source");
    let out = dir.join(multicon::ffi::plugin::library_file_name(name));
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let output = Command::new(&cc)
        .args(["-shared", "-fPIC", "-std=c11", "-Wall", "-Wextra", "-Werror", "-I"])
        .arg(sdk_include())
        .args(extra_flags)
        .arg(&src)
        .arg("-o")
        .arg(&out)
        .arg("-lm")
        .output()
        .unwrap_or_else(|e| panic!("cannot run the C compiler '{cc}': {e}"));
    assert!(output.status.success(), "{cc} failed on {}:\n{}", src.display(), String::from_utf8_lossy(&output.stderr));
    out
}

/// Build the example C plugin from plugins/c-gain/gain.c into `dir`.
pub fn build_gain_plugin(dir: &Path) -> PathBuf {
    let code = std::fs::read_to_string(workspace_root().join("plugins/c-gain/gain.c")).expect("gain.c");
    build_c_plugin(&code, "gain", dir, &[])
}

/// Build a system from config text, as if it were the file `dir/test.toml`.
pub fn build(config: &str, dir: &Path) -> Result<System, Diagnostics> {
    let source = Source::new(dir.join("test.toml").display().to_string(), config);
    // Isolated instances run in the `multicon` binary cargo built (the test binary is no worker).
    let options = BuildOptions { plugin_path: vec![dir.to_path_buf()], worker_exe: Some(built_multicon()) };
    wiring::build(source, dir, &options)
}

/// Build a system from config text in `dir`, its historians writing their files into `dir`
/// too (a shipped config names them relative to the working directory).
pub fn build_in(config: &str, dir: &Path) -> System {
    let mut system = build(config, dir).unwrap_or_else(|e| panic!("config does not build:\n{e}"));
    for h in &mut system.historians {
        h.file = dir.join(h.file.file_name().expect("a historian file"));
    }
    system
}

/// Build and run a system on simulated time until `until`.
pub fn run_sim(config: &str, dir: &Path, until: Duration) -> RunReport {
    let system = build(config, dir).unwrap_or_else(|e| panic!("config does not build:\n{e}"));
    let mut engine = Engine::new(system, None).expect("engine");
    let options = RunOptions {
        clock: ClockKind::Simulated,
        until: Some(until),
        stop: Arc::new(AtomicBool::new(false)),
        progress: false,
    };
    engine.run(&options)
}

/// A historian file: its header and its rows parsed as numbers (the host's reader, panicking).
pub struct Csv {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Csv {
    pub fn read(path: &Path) -> Csv {
        Csv::from(multicon::historian::Table::read(path).unwrap_or_else(|e| panic!("{e}")))
    }

    pub fn parse(text: &str) -> Csv {
        Csv::from(multicon::historian::Table::parse(text).unwrap_or_else(|e| panic!("{e}")))
    }

    pub fn column(&self, name: &str) -> Vec<f64> {
        let i = self
            .header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header));
        self.rows.iter().map(|r| r[i]).collect()
    }
}

impl From<multicon::historian::Table> for Csv {
    fn from(t: multicon::historian::Table) -> Csv {
        Csv { header: t.header, rows: t.rows }
    }
}

/// The claims tables of the shipped configs (configs/claims/).
pub fn catalogue() -> multicon::reproduce::Catalogue {
    multicon::reproduce::Catalogue::load(&workspace_root().join("configs")).unwrap_or_else(|e| panic!("{e}"))
}

/// Run a figure's configs as `multicon reproduce` does (in this process, on simulated time) and
/// judge its claims table; every row's value is printed (`--nocapture`). Panics unless the
/// figure can run here.
pub fn reproduce_figure(name: &str) -> multicon::reproduce::Reproduced {
    use multicon::reproduce::{self, Status};
    let catalogue = catalogue();
    let entry = catalogue.find(name).unwrap_or_else(|| panic!("no figure {name}: {}", catalogue.known()));
    let search = reproduce::plugin_path(&[]);
    let status = reproduce::status(entry, &catalogue.configs, &search);
    assert_eq!(status, Status::Ready, "{name}: {}", status.describe());
    let dir = tempfile::tempdir().expect("temp dir");
    let reproduced =
        reproduce::reproduce(entry, &catalogue.configs, &search, dir.path()).unwrap_or_else(|e| panic!("{name}: {e}"));
    for j in reproduced.setup.iter().chain(&reproduced.claims) {
        eprintln!("{name}: {}: {} [{}]", j.row.label, reproduce::report::value_and_expectation(j), j.verdict.text());
    }
    reproduced
}

/// A figure's claims all hold as its table says (reproduced, or differs for the reason noted),
/// and so do its setup rows and run checks.
pub fn assert_figure_reproduces(name: &str) {
    let failures = reproduce_figure(name).failures();
    assert!(failures.is_empty(), "{name}:\n{}", failures.join("\n"));
}

/// Check a real-time loop's historian as a loaded machine may leave it: one row per tick that
/// ran, in order on the loop's grid (times `k × period`), and every tick of the grid up to the
/// last row that has no row skipped (it would have started a period or more late) and counted
/// in the `overruns` column (`<loop>.overruns`). Returns the ticks' numbers.
pub fn assert_real_time_ticks(csv: &Csv, period: f64, overruns: &str) -> Vec<u64> {
    let (t, counted) = (csv.column("t"), csv.column(overruns));
    let ticks: Vec<u64> = t
        .iter()
        .map(|t| {
            let k = t / period;
            assert!((k - k.round()).abs() < 1e-6, "t = {t} is off the {period} s grid");
            k.round() as u64
        })
        .collect();
    assert!(ticks.windows(2).all(|w| w[1] > w[0]), "ticks in order, none twice: {ticks:?}");
    let skipped = ticks.last().map_or(0, |last| last + 1 - ticks.len() as u64);
    let last_count = counted.last().copied().unwrap_or(0.0);
    assert!(last_count >= skipped as f64, "{skipped} ticks without a row but {last_count} overruns: {ticks:?}");
    ticks
}

/// Where `cargo test` builds the `multicon` binary, next to the test programs (it may not be
/// there: see [`multicon_bin`]).
pub fn built_multicon() -> PathBuf {
    let exe = std::env::current_exe().expect("test exe");
    let dir = exe.parent().and_then(Path::parent).expect("target/<profile>");
    dir.join(format!("multicon{}", std::env::consts::EXE_SUFFIX))
}

/// The `multicon` binary that `cargo test` built next to the test programs.
pub fn multicon_bin() -> PathBuf {
    let bin = built_multicon();
    assert!(
        bin.is_file(),
        "{} is missing: run the tests with `cargo test --workspace`, which builds it",
        bin.display()
    );
    bin
}

/// A minimal C plugin whose descriptor's version fields and size come from `-D` flags
/// (`ABI_MAJOR`, `ABI_MINOR`, `DESC_SIZE`, `PLUGIN_NAME`), for testing the host's ABI checks.
pub const MINIMAL_C_PLUGIN: &str = r#"
#include <stdlib.h>
#include "multicon.h"
#ifndef ABI_MAJOR
#define ABI_MAJOR MC_ABI_MAJOR
#endif
#ifndef ABI_MINOR
#define ABI_MINOR MC_ABI_MINOR
#endif
#ifndef DESC_SIZE
#define DESC_SIZE sizeof(McPluginDescriptor)
#endif
static int32_t create(const McValue *p, size_t n, const McHost *h, void **out, McErrorBuf e) {
    (void)p; (void)n; (void)h; (void)e;
    *out = malloc(1);
    return MC_OK;
}
static int32_t step(void *i, const McStepContext *c, McErrorBuf e) { (void)i; (void)c; (void)e; return MC_OK; }
static void destroy(void *i) { free(i); }
static const McPluginDescriptor D = {
    .abi_major = ABI_MAJOR, .abi_minor = ABI_MINOR, .size = DESC_SIZE, .port_desc_size = sizeof(McPortDesc),
    .name = PLUGIN_NAME, .version = "0.0.1", .description = "ABI test plugin",
    .ports = NULL, .n_ports = 0, .create = create, .step = step, .destroy = destroy,
};
const McPluginDescriptor *multicon_plugin_descriptor(void) { return &D; }
"#;

/// Build and run a system with the Rerun recorder its `[rerun]` section asks for, as
/// `multicon run` adds it.
pub fn run_recorded(config: &str, dir: &Path, clock: ClockKind, until: Duration) -> RunReport {
    let system = build(config, dir).unwrap_or_else(|e| panic!("config does not build:\n{e}"));
    let settings = system.rerun.clone();
    assert!(settings.is_enabled(), "the config has no [rerun] sink");
    let mut engine = Engine::new(system, None).expect("engine");
    let recorder = multicon::recorder::RerunRecorder::open(&settings, "test").expect("rerun recorder");
    engine.add_observer(Box::new(recorder));
    let options = RunOptions { clock, until: Some(until), stop: Arc::new(AtomicBool::new(false)), progress: false };
    engine.run(&options)
}

/// What CI must install for the Rerun tests.
pub const RERUN_PYTHON: &str = "pip install rerun-sdk==0.36.3 control";

/// Run tests/python/rrd.py (Rerun's own reader) with `args`; its standard output. Panics with
/// the install command when python3 or rerun-sdk 0.36.3 is missing: never skips.
pub fn rrd_tool(args: &[&str]) -> String {
    let script = workspace_root().join("tests/python/rrd.py");
    let output = Command::new("python3")
        .arg(&script)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run python3 ({e}); the Rerun tests need it: {RERUN_PYTHON}"));
    assert!(
        output.status.success(),
        "{} {args:?} failed (the Rerun tests need: {RERUN_PYTHON}):\n{}",
        script.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout).expect("utf-8")
}

/// Rerun's own command-line tool, `rerun` (installed by `pip install rerun-sdk==0.36.3`).
pub fn rerun_cli(args: &[&str]) -> std::process::Output {
    Command::new("rerun")
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run `rerun` ({e}); the Rerun tests need: {RERUN_PYTHON}"))
}

/// Run `multicon <args>` in `dir` with its standard output a pipe whose reader has already
/// closed, as in `multicon ls | head` once `head` has its lines: every write to it fails with
/// `EPIPE`. Returns the exit status and standard error (killed after 60 s).
pub fn run_into_closed_pipe(dir: &Path, args: &[&str]) -> (std::process::ExitStatus, String) {
    let (reader, writer) = std::io::pipe().expect("a pipe");
    drop(reader);
    let child = Command::new(multicon_bin())
        .args(args)
        .current_dir(dir)
        .env_remove("RUST_LOG")
        .stdin(std::process::Stdio::null())
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run multicon");
    let out = hosts::wait_output(child, Duration::from_secs(60), &args.join(" "));
    (out.status, String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Assert that a command whose output pipe closed ended as a Unix tool does: killed by
/// `SIGPIPE` (status 141 in the shell), without a panic or an error message about the pipe.
pub fn assert_ended_by_closed_pipe(what: &str, status: std::process::ExitStatus, stderr: &str) {
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(status.signal(), Some(SIGPIPE), "`{what}` into a closed pipe: {status:?}\n{stderr}");
    for noise in ["panicked", "Broken pipe", "error:"] {
        assert!(!stderr.contains(noise), "`{what}` into a closed pipe said {noise:?}:\n{stderr}");
    }
}

/// `SIGPIPE`'s number (POSIX leaves it open; 13 on Linux and the BSDs).
const SIGPIPE: i32 = 13;
