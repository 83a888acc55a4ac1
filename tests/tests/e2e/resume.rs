//! Snapshots and resume: a simulated run resumed from a snapshot computes, from the snapshot's
//! tick on, every value the uninterrupted run computes, bit for bit, for every shipped scenario
//! config; its historians continue their files so that they equal the uninterrupted run's byte
//! for byte. Snapshots of another config, of another plugin version, or whose state an instance
//! refuses are refused with the reason, and damaged files are found.

use multicon::engine::{Engine, RunOptions, Snapshot, SnapshotPolicy};
use multicon::observe::{Observer, TickEvent};
use multicon::pool::Pool;
use multicon_tests::{build, build_c_plugin, build_in, multicon_bin, workspace_root};
use std::path::Path;
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Every tick of every loop: its loop, its tick number, and a hash of the bits of every value
/// in the pool after it (all variables, not only the historian's).
type Ticks = Arc<Mutex<Vec<(usize, u64, u64)>>>;

struct Fingerprints(Ticks);

impl Observer for Fingerprints {
    fn on_tick(&mut self, event: &TickEvent<'_>, pool: &Pool) {
        let mut hash = 0xcbf2_9ce4_8422_2325u64;
        for (id, _) in pool.iter() {
            for v in pool.data(id) {
                hash = (hash ^ v.to_bits()).wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
        self.0.lock().unwrap().push((event.loop_index, event.tick, hash));
    }
}

/// The shipped configs that run on simulated time alone (no devices, no network).
fn scenario_configs() -> Vec<(String, String)> {
    let mut configs: Vec<(String, String)> = std::fs::read_dir(workspace_root().join("configs"))
        .unwrap()
        .filter_map(|e| {
            let path = e.unwrap().path();
            let text = std::fs::read_to_string(&path).ok().filter(|_| path.extension().is_some_and(|x| x == "toml"))?;
            let simulated = text.contains("clock = \"sim\"");
            let alone = !text.contains("\n[zenoh]") && !text.contains("\n[[serial]]");
            (simulated && alone).then(|| (path.file_stem().unwrap().to_string_lossy().into_owned(), text))
        })
        .collect();
    configs.sort();
    configs
}

fn run(engine: &mut Engine, until: Duration) -> multicon::report::RunReport {
    engine.run(&RunOptions::simulated(until))
}

/// The historian files of `dir`, by name.
fn historian_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect();
    files.sort();
    files
}

#[test]
fn a_resumed_run_continues_every_shipped_config_bit_for_bit() {
    let configs = scenario_configs();
    assert!(
        configs.len() >= 15,
        "the shipped scenario configs: {:?}",
        configs.iter().map(|c| &c.0).collect::<Vec<_>>()
    );
    for (name, text) in &configs {
        let whole_dir = tempfile::tempdir().unwrap();
        let cut_dir = tempfile::tempdir().unwrap();
        let system = build_in(text, whole_dir.path());
        let until = system.duration.unwrap_or_else(|| panic!("{name}: no run.duration"));
        // Uninterrupted.
        let whole: Ticks = Arc::default();
        let mut engine = Engine::new(system, None).unwrap();
        engine.add_observer(Box::new(Fingerprints(whole.clone())));
        let whole_report = run(&mut engine, until);
        drop(engine);
        // Interrupted at a time that is no tick boundary of any loop: periodic snapshots, and
        // one where the run stopped; the last is the one resumed.
        let snapshot = cut_dir.path().join("run.snapshot");
        let stop_at = until.mul_f64(0.61) + Duration::from_nanos(1);
        let mut engine = Engine::new(build_in(text, cut_dir.path()), None).unwrap();
        engine.set_snapshots(SnapshotPolicy { path: snapshot.clone(), every: Some(until.mul_f64(0.25)) });
        let first = run(&mut engine, stop_at);
        drop(engine);
        let (path, at) = first.snapshot.clone().unwrap_or_else(|| panic!("{name}: no snapshot written"));
        assert_eq!(path, snapshot);
        assert!(at >= stop_at.as_secs_f64(), "{name}: the last snapshot is where the run stopped ({at} s)");
        // Resumed.
        let resumed: Ticks = Arc::default();
        let mut engine = Engine::from_snapshot(build_in(text, cut_dir.path()), None, &snapshot)
            .unwrap_or_else(|e| panic!("{name}: {e:#}"));
        engine.add_observer(Box::new(Fingerprints(resumed.clone())));
        let report = run(&mut engine, until);
        let (whole, resumed) = (whole.lock().unwrap(), resumed.lock().unwrap());
        let first_resumed = resumed.first().unwrap_or_else(|| panic!("{name}: the resumed run ran no tick"));
        let from = whole.iter().position(|t| (t.0, t.1) == (first_resumed.0, first_resumed.1)).unwrap();
        assert!(from > 0, "{name}: resumed from the start");
        assert_eq!(whole.len() - from, resumed.len(), "{name}: ticks after the snapshot");
        for (w, r) in whole[from..].iter().zip(resumed.iter()) {
            assert_eq!(w, r, "{name}: loop {} tick {}: the pool differs from the uninterrupted run's", w.0, w.1);
        }
        for (a, b) in whole_report.loops.iter().zip(&report.loops) {
            assert_eq!((a.ticks, a.overruns, &a.faults), (b.ticks, b.overruns, &b.faults), "{name}: {}", a.name);
        }
        let summaries = |r: &multicon::report::RunReport| r.summary.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(summaries(&whole_report), summaries(&report), "{name}: summaries");
        let files = historian_files(whole_dir.path());
        assert_eq!(files, historian_files(cut_dir.path()), "{name}: the historian files differ");
        println!(
            "{name}: resumed at {at} s, {} ticks compared, {} historian file(s) equal",
            resumed.len(),
            files.len()
        );
    }
}

/// A plugin whose version, state size and behaviour the tests choose: `y = state += u`.
fn counter_plugin(version: &str, state_bytes: usize, dir: &Path) {
    let code = r#"
#include "multicon.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
typedef struct { double sum; } Counter;
#define SCALAR {MC_KIND_SCALAR, 1, 1}
static const McPortDesc PORTS[] = {
    {"u", MC_ROLE_INPUT, 0, SCALAR, 0, "", "added each step", NULL, 0},
    {"y", MC_ROLE_OUTPUT, 0, SCALAR, 0, "", "the sum so far", NULL, 0},
};
static int32_t create(const McValue *p, size_t n, const McHost *h, void **out, McErrorBuf e) {
    (void)p; (void)n; (void)h; (void)e;
    *out = calloc(1, sizeof(Counter));
    return MC_OK;
}
static int32_t step(void *s, const McStepContext *c, McErrorBuf e) {
    (void)e;
    Counter *k = s;
    k->sum += c->inputs[0].data[0];
    c->outputs[0].data[0] = k->sum;
    return MC_OK;
}
static void destroy(void *s) { free(s); }
static int32_t save(void *s, uint8_t *buf, size_t cap, size_t *needed, McErrorBuf e) {
    (void)e;
    *needed = STATE_BYTES;
    if (cap < STATE_BYTES) return MC_ERR_BUFFER_TOO_SMALL;
    memset(buf, 0, STATE_BYTES);
    memcpy(buf, s, sizeof(Counter));
    return MC_OK;
}
static int32_t load(void *s, const uint8_t *buf, size_t len, McErrorBuf e) {
    if (len != STATE_BYTES) {
        snprintf(e.ptr, e.cap, "state of %zu bytes, this version keeps %d", len, STATE_BYTES);
        return MC_ERR;
    }
    memcpy(s, buf, sizeof(Counter));
    return MC_OK;
}
static const McPluginDescriptor D = {
    .abi_major = MC_ABI_MAJOR, .abi_minor = MC_ABI_MINOR,
    .size = sizeof(McPluginDescriptor), .port_desc_size = sizeof(McPortDesc),
    .name = "counter", .version = VERSION, .description = "sums its input",
    .ports = PORTS, .n_ports = 2, .create = create, .step = step, .destroy = destroy,
    .save_state = save, .load_state = load,
};
const McPluginDescriptor *multicon_plugin_descriptor(void) { return &D; }
"#;
    build_c_plugin(
        code,
        "counter",
        dir,
        &[&format!("-DVERSION=\"{version}\""), &format!("-DSTATE_BYTES={state_bytes}")],
    );
}

const COUNTER_CONFIG: &str = r#"
[run]
clock = "sim"
duration = "10s"
[variables]
u = 1.0
[[instance]]
name = "count"
plugin = "counter"
[instance.alias]
u = "u"
y = "y"
[[loop]]
name = "main"
period = "1s"
tasks = ["count"]
"#;

fn counter_snapshot(dir: &Path) -> std::path::PathBuf {
    let snapshot = dir.join("count.snapshot");
    let mut engine = Engine::new(build(COUNTER_CONFIG, dir).unwrap(), None).unwrap();
    engine.set_snapshots(SnapshotPolicy { path: snapshot.clone(), every: Some(Duration::from_secs(100)) });
    run(&mut engine, Duration::from_millis(4500));
    snapshot
}

fn refusal(config: &str, dir: &Path, snapshot: &Path) -> String {
    match Engine::from_snapshot(build(config, dir).unwrap(), None, snapshot) {
        Ok(_) => panic!("the snapshot was accepted"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn a_snapshot_resumes_only_with_its_config_and_plugins() {
    let dir = tempfile::tempdir().unwrap();
    counter_plugin("1.0", 16, dir.path());
    let snapshot = counter_snapshot(dir.path());
    let read = Snapshot::read(&snapshot).unwrap();
    assert_eq!(read.time(), 5.0, "taken at the tick boundary where the run stopped");
    // Resumed as it was: the counter goes on from 5.
    let mut engine = Engine::from_snapshot(build(COUNTER_CONFIG, dir.path()).unwrap(), None, &snapshot).unwrap();
    let report = run(&mut engine, Duration::from_secs(7));
    assert_eq!(report.loops[0].ticks, 7);
    assert_eq!(engine.pool.data(engine.pool.id("y").unwrap()), [7.0]);
    // Another config.
    let other = COUNTER_CONFIG.replace("u = 1.0", "u = 2.0");
    let e = refusal(&other, dir.path(), &snapshot);
    assert!(e.contains("different config"), "{e}");
    // Another plugin version; then the same version keeping another state. Each in a directory
    // of its own: the dynamic loader keeps the first library it loaded from a path.
    let other_version = tempfile::tempdir().unwrap();
    counter_plugin("1.1", 16, other_version.path());
    let e = refusal(COUNTER_CONFIG, other_version.path(), &snapshot);
    assert!(e.contains("counter 1.0") && e.contains("1.1 now"), "{e}");
    let other_state = tempfile::tempdir().unwrap();
    counter_plugin("1.0", 24, other_state.path());
    let e = refusal(COUNTER_CONFIG, other_state.path(), &snapshot);
    assert!(e.contains("refused its saved state (16 bytes)") && e.contains("keeps 24"), "{e}");
    // Damage anywhere is found.
    let mut bytes = std::fs::read(&snapshot).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x10;
    std::fs::write(&snapshot, &bytes).unwrap();
    let e = refusal(COUNTER_CONFIG, dir.path(), &snapshot);
    assert!(e.contains("checksum"), "{e}");
    std::fs::write(&snapshot, &bytes[..middle]).unwrap();
    let e = refusal(COUNTER_CONFIG, dir.path(), &snapshot);
    assert!(e.contains("count.snapshot"), "the error names the file: {e}");
}

#[test]
fn the_command_line_resumes_a_run_and_its_historian_file() {
    let dir = tempfile::tempdir().unwrap();
    let config = workspace_root().join("configs/fig2_8.toml");
    let multicon = |args: &[&str]| {
        let out = Command::new(multicon_bin()).args(args).current_dir(dir.path()).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "multicon {args:?}:\n{text}");
        text
    };
    let config = config.to_str().unwrap();
    multicon(&["run", config, "--sim", "--until", "1200s", "--csv", "whole.csv"]);
    let first = multicon(&["run", config, "--sim", "--until", "500s", "--csv", "cut.csv", "--snapshot-every", "200s"]);
    assert!(first.contains("--resume fig2_8.snapshot"), "the summary says how to continue:\n{first}");
    multicon(&["run", config, "--sim", "--until", "1200s", "--csv", "cut.csv", "--resume", "fig2_8.snapshot"]);
    let (whole, cut) =
        (std::fs::read(dir.path().join("whole.csv")).unwrap(), std::fs::read(dir.path().join("cut.csv")).unwrap());
    assert!(whole.len() > 10_000);
    assert!(whole == cut, "the resumed run's historian file is not the uninterrupted run's");
    // A snapshot of another config is refused before anything runs, with exit code 2.
    let other = workspace_root().join("configs/fig4_3.toml");
    let out = Command::new(multicon_bin())
        .args(["run", other.to_str().unwrap(), "--sim", "--resume", "fig2_8.snapshot", "--csv", "other.csv"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("different config") && stderr.contains("fig2_8"), "{stderr}");
}
