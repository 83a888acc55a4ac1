//! Rerun streaming, read back with Rerun's own tooling: the `rerun` CLI (`rrd verify`) and the
//! Python SDK's `RrdReader` (tests/python/rrd.py). Logged values are compared with the
//! historian's CSV of the same run, frequency responses and pole-zero sets with python-control.
//!
//! Needs `pip install rerun-sdk==0.36.3 control`; without it these tests fail and say so.

use multicon::wiring::ClockKind;
use multicon_tests::{Csv, build_c_plugin, multicon_bin, rerun_cli, rrd_tool, run_recorded};
use serde_json::Value;
use std::path::Path;
use std::time::Duration;

const PERIOD: f64 = 0.5;
const TICKS: usize = 40;

/// A PI loop, a vector "estimate" (the probe plugin: 3 × a declared vector), a historian of the
/// same signals, and a recording.
fn closed_loop(dir: &Path) -> String {
    format!(
        r#"
[system]
name = "rerun-test"

[[instance]]
name = "sp"
plugin = "signal"
params = {{ step_times = [2.0], step_values = [1.0] }}
alias = {{ y = "sp" }}

[[instance]]
name = "plant"
plugin = "tf"
params = {{ num = [0.0, 0.3], den = [1.0, -0.7], delay = 1 }}
alias = {{ u = {{ var = "u", delay = 1 }}, y = "y", model = "plant_model" }}

[[instance]]
name = "err"
plugin = "sum"
alias = {{ a = "sp", b = "y", y = "e" }}

[[instance]]
name = "pi"
plugin = "tf"
params = {{ num = [0.6, -0.5], den = [1.0, -1.0] }}
alias = {{ u = "e", y = "u" }}

[[instance]]
name = "est"
plugin = "probe"
params = {{ n = 2, gain = 3.0 }}
alias = {{ x = "theta0", y = "theta" }}

[[loop]]
name = "main"
period = "{PERIOD}s"
tasks = ["sp", "plant", "err", "pi", "est"]

[variables]
theta0 = [0.25, -1.5]

[[historian]]
file = "{csv}"
loop = "main"
variables = ["sp", "y", "e", "u"]

[rerun]
save = "{rrd}"
"#,
        csv = dir.join("run.csv").display(),
        rrd = dir.join("run.rrd").display()
    )
}

pub(crate) fn dump(rrd: &Path) -> Value {
    serde_json::from_str(&rrd_tool(&["dump", rrd.to_str().unwrap()])).expect("rrd.py dump gives JSON")
}

fn entity<'a>(d: &'a Value, path: &str) -> &'a Value {
    d["entities"].get(path).unwrap_or_else(|| panic!("no entity {path}"))
}

pub(crate) fn rows<'a>(d: &'a Value, path: &str) -> &'a Vec<Value> {
    entity(d, path)["rows"].as_array().expect("rows")
}

pub(crate) fn numbers(v: &Value) -> Vec<f64> {
    v.as_array().unwrap_or_else(|| panic!("not a list: {v}")).iter().map(|x| x.as_f64().expect("number")).collect()
}

/// The first value of a static component, as text.
fn static_text<'a>(d: &'a Value, path: &str, component: &str) -> &'a str {
    entity(d, path)["static"][component][0].as_str().unwrap_or_else(|| panic!("{path}: no static {component}"))
}

/// Every row's values of one component: one list per logged tick.
fn column(d: &Value, path: &str, component: &str) -> Vec<Vec<f64>> {
    rows(d, path).iter().map(|r| numbers(&r[component])).collect()
}

/// The drop count at the end of the run (it only grows).
fn dropped(d: &Value) -> usize {
    column(d, "/run/recorder/dropped", "Scalars:scalars").iter().map(|v| v[0] as usize).max().expect("a drop count")
}

pub(crate) fn verify(rrd: &Path) {
    let out = rerun_cli(&["rrd", "verify", rrd.to_str().unwrap()]);
    assert!(out.status.success(), "rerun rrd verify: {}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn signals_vectors_timing_and_metadata_are_logged_at_their_paths() {
    let dir = tempfile::tempdir().unwrap();
    let report = run_recorded(
        &closed_loop(dir.path()),
        dir.path(),
        ClockKind::Simulated,
        Duration::from_secs_f64(PERIOD * TICKS as f64),
    );
    assert_eq!(report.loops[0].ticks, TICKS as u64);
    let rrd = dir.path().join("run.rrd");
    verify(&rrd);
    let d = dump(&rrd);
    assert_eq!(d["recordings"], 1);

    // Each instance port at /<loop>/<instance>/<port>, equal to the historian's values.
    let csv = Csv::read(&dir.path().join("run.csv"));
    for (path, var) in [("/main/sp/y", "sp"), ("/main/plant/y", "y"), ("/main/err/y", "e"), ("/main/pi/y", "u")] {
        let logged: Vec<f64> = column(&d, path, "Scalars:scalars").into_iter().map(|v| v[0]).collect();
        assert_eq!(logged, csv.column(var), "{path}");
        assert_eq!(static_text(&d, path, "variable"), var);
    }
    assert!(csv.column("y").iter().any(|&y| y != 0.0), "the loop moved");

    // Timelines: the tick's nominal time and its number; no wall clock on simulated time.
    let plant = rows(&d, "/main/plant/y");
    for (k, row) in plant.iter().enumerate() {
        assert_eq!(row["tick"], k as u64);
        assert_eq!(row["time"].as_f64().unwrap(), k as f64 * PERIOD);
        assert!(row.get("wall_time").is_none());
    }

    // A vector: one series per element, named by element.
    assert_eq!(column(&d, "/main/est/y", "Scalars:scalars"), vec![vec![0.75, -4.5]; TICKS]);
    assert_eq!(entity(&d, "/main/est/y")["static"]["SeriesLines:names"], serde_json::json!(["theta[0]", "theta[1]"]));
    assert_eq!(column(&d, "/pool/theta0", "Scalars:scalars")[0], [0.25, -1.5], "a [variables] entry under /pool");

    // Parameters only an operator changes: logged at the first tick and once more at the end.
    let times: Vec<f64> = rows(&d, "/main/plant/num").iter().map(|r| r["time"].as_f64().unwrap()).collect();
    assert_eq!(times, [0.0, PERIOD * (TICKS - 1) as f64]);
    assert_eq!(column(&d, "/main/plant/num", "Scalars:scalars")[0], [0.0, 0.3]);

    // Units and descriptions, as the plugins declare them.
    assert_eq!(static_text(&d, "/main/plant/y", "description"), "output, noise included");
    assert_eq!(static_text(&d, "/main/plant/y", "writer"), "output plant.y");
    assert_eq!(static_text(&d, "/main/sp/step_times", "unit"), "s");
    assert_eq!(static_text(&d, "/main/timing/exec", "unit"), "µs");

    // Timing per tick and per task; the mode and overruns of the loop.
    for path in ["/main/timing/exec", "/main/timing/jitter", "/main/timing/step/plant", "/main/timing/step/est"] {
        let values = column(&d, path, "Scalars:scalars");
        assert_eq!(values.len(), TICKS, "{path}");
        assert!(values.iter().all(|v| v[0] >= 0.0), "{path}");
    }
    assert!(column(&d, "/main/timing/exec", "Scalars:scalars").iter().any(|v| v[0] > 0.0));
    assert!(
        column(&d, "/main/timing/jitter", "Scalars:scalars").iter().all(|v| v[0] == 0.0),
        "no lateness on simulated time"
    );
    assert_eq!(column(&d, "/main/mode", "Scalars:scalars"), vec![vec![1.0]; TICKS]);
    assert_eq!(column(&d, "/main/timing/overruns", "Scalars:scalars").len(), TICKS);
    assert_eq!(dropped(&d), 0, "a simulated run waits: nothing dropped");

    // The resolved config and the versions.
    let config = static_text(&d, "/run/config", "TextDocument:text");
    assert!(config.contains("name = \"rerun-test\"") && config.contains("simulated"), "{config}");
    assert_eq!(static_text(&d, "/run/config", "config_text"), closed_loop(dir.path()));
    let versions = static_text(&d, "/run/versions", "TextDocument:text");
    for want in [
        format!("| multicon | {} |", env!("CARGO_PKG_VERSION")),
        "| rerun SDK | 0.36.3 |".into(),
        "| plugin tf |".into(),
        "| plugin probe |".into(),
    ] {
        assert!(versions.contains(&want), "{want} in {versions}");
    }
    assert_eq!(static_text(&d, "/__properties/versions", "rerun_sdk"), "0.36.3");
}

#[test]
fn a_models_frequency_response_and_poles_equal_python_controls() {
    let dir = tempfile::tempdir().unwrap();
    run_recorded(
        &closed_loop(dir.path()),
        dir.path(),
        ClockKind::Simulated,
        Duration::from_secs_f64(PERIOD * TICKS as f64),
    );
    let rrd = dir.path().join("run.rrd");
    let d = dump(&rrd);

    // The plant's model as its plugin writes it: 0.3 z^-2/(1 - 0.7 z^-1), constant, so logged once.
    let model = rows(&d, "/main/plant/model");
    assert_eq!(model.len(), 1);
    assert_eq!(numbers(&model[0]["num"]), [0.0, 0.0, 0.3]);
    assert_eq!(numbers(&model[0]["den"]), [1.0, -0.7]);
    let bode = &rows(&d, "/main/plant/model/bode")[0];
    let omega = numbers(&bode["frequency_rad_s"]);
    assert_eq!(omega.len(), 200);
    assert_eq!(*omega.last().unwrap(), std::f64::consts::PI / PERIOD, "up to Nyquist, in rad/s");
    assert!((omega[0] / omega[199] - 1e-3).abs() < 1e-12, "three decades");
    assert!(omega.windows(2).all(|w| w[1] > w[0]));
    // 0.3/(z (z - 0.7)): poles at 0.7 and 0, no finite zero.
    let pz = &rows(&d, "/main/plant/model/pole_zero")[0];
    let mut poles = numbers(&pz["poles_re"]);
    poles.sort_by(f64::total_cmp);
    assert_eq!(poles, [0.0, 0.7]);
    assert_eq!(numbers(&pz["poles_im"]), [0.0, 0.0]);
    assert!(numbers(&pz["zeros_re"]).is_empty());
    // The viewer's drawing of it: a curve, a grid, a cross per pole and the unit circle.
    let curve = &rows(&d, "/main/plant/model/bode/magnitude")[0]["LineStrips2D:strips"];
    assert_eq!(curve.as_array().unwrap().len(), 1, "one unbroken curve");
    assert_eq!(curve[0].as_array().unwrap().len(), 200);
    assert_eq!(rows(&d, "/main/plant/model/pole_zero/poles")[0]["LineStrips2D:strips"].as_array().unwrap().len(), 4);

    let worst: Value =
        serde_json::from_str(&rrd_tool(&["python-control", rrd.to_str().unwrap(), "/main/plant/model"])).unwrap();
    assert_eq!(worst["compared"], 1);
    assert_eq!(worst["points"], 200);
    for what in ["magnitude", "phase", "poles", "zeros"] {
        assert!(
            worst[what].as_f64().unwrap() < 1e-9,
            "{what} differs from python-control by {} (relative)",
            worst[what]
        );
    }
}

/// Thesis eq. 2.3.1's residual filter G_f = (1 - kf)/(1 - kf z^-1), with the knob kf an input,
/// written by a C plugin: a transfer function that changes during the run.
const RESIDUAL_FILTER: &str = r#"
#include <stdlib.h>
#include "multicon.h"
static const McPortDesc PORTS[] = {
    {"kf", MC_ROLE_INPUT, 0, {MC_KIND_SCALAR, 1, 1}, 0, "", "filter knob", NULL, 0},
    {"g", MC_ROLE_OUTPUT, 0, {MC_KIND_TRANSFER_FUNCTION, 1, 2}, 0, "", "(1-kf)/(1 - kf z^-1)", NULL, 0},
};
static int32_t create(const McValue *p, size_t n, const McHost *h, void **out, McErrorBuf e) {
    (void)p; (void)n; (void)h; (void)e;
    *out = malloc(1);
    return MC_OK;
}
static int32_t step(void *i, const McStepContext *c, McErrorBuf e) {
    (void)i; (void)e;
    double kf = c->inputs[0].data[0];
    double *g = c->outputs[0].data;
    g[0] = 1.0 - kf; g[1] = 1.0; g[2] = -kf; g[3] = c->period;
    return MC_OK;
}
static void destroy(void *i) { free(i); }
static const McPluginDescriptor D = {
    .abi_major = MC_ABI_MAJOR, .abi_minor = MC_ABI_MINOR, .size = sizeof(McPluginDescriptor),
    .port_desc_size = sizeof(McPortDesc), .name = "residual", .version = "0.1.0",
    .description = "residual filter with its knob as an input", .ports = PORTS, .n_ports = 2,
    .create = create, .step = step, .destroy = destroy,
};
const McPluginDescriptor *multicon_plugin_descriptor(void) { return &D; }
"#;

fn knob_config(dir: &Path, knob: &str, rerun_extra: &str) -> String {
    format!(
        r#"
[[instance]]
name = "knob"
plugin = "signal"
params = {knob}
alias = {{ y = "kf" }}

[[instance]]
name = "rf"
plugin = "residual"
alias = {{ kf = "kf", g = "gf" }}

[[loop]]
name = "main"
period = "{PERIOD}s"
tasks = ["knob", "rf"]

[rerun]
save = "{}"
{rerun_extra}
"#,
        dir.join("knob.rrd").display()
    )
}

#[test]
fn a_changing_transfer_function_is_logged_at_each_change_and_matches_python_control() {
    let dir = tempfile::tempdir().unwrap();
    build_c_plugin(RESIDUAL_FILTER, "residual", dir.path(), &[]);
    let knob = "{ initial = 0.5, step_times = [5.0, 7.0], step_values = [0.9, 0.2] }";
    run_recorded(&knob_config(dir.path(), knob, ""), dir.path(), ClockKind::Simulated, Duration::from_secs(10));
    let rrd = dir.path().join("knob.rrd");
    verify(&rrd);
    let d = dump(&rrd);

    let logged = rows(&d, "/main/rf/g");
    let times: Vec<f64> = logged.iter().map(|r| r["time"].as_f64().unwrap()).collect();
    assert_eq!(times, [0.0, 5.0, 7.0], "once per change, not per tick");
    for (row, kf) in logged.iter().zip([0.5, 0.9, 0.2]) {
        assert_eq!(numbers(&row["den"]), [1.0, -kf]);
    }
    let poles: Vec<f64> = column(&d, "/main/rf/g/pole_zero", "poles_re").into_iter().map(|p| p[0]).collect();
    assert_eq!(poles, [0.5, 0.9, 0.2]);
    assert_eq!(column(&d, "/main/rf/g/pole_zero", "zeros_re"), vec![vec![0.0]; 3], "z (1-kf)/(z - kf)");
    // Unit gain at DC, whatever the knob: the low end of each magnitude curve is near 0 dB.
    for db in column(&d, "/main/rf/g/bode", "magnitude_db") {
        assert!(db[0].abs() < 0.05 && db[199] < db[0]);
    }

    let worst: Value =
        serde_json::from_str(&rrd_tool(&["python-control", rrd.to_str().unwrap(), "/main/rf/g"])).unwrap();
    assert_eq!(worst["compared"], 3);
    for what in ["magnitude", "phase", "poles", "zeros"] {
        assert!(worst[what].as_f64().unwrap() < 1e-9, "{what} differs from python-control by {}", worst[what]);
    }
}

#[test]
fn transfer_function_updates_are_throttled_to_the_configured_rate() {
    let dir = tempfile::tempdir().unwrap();
    build_c_plugin(RESIDUAL_FILTER, "residual", dir.path(), &[]);
    // The knob ramps: the filter changes every tick; at most one update per 4 s of run time,
    // and the run's last value is always logged.
    let knob = "{ initial = 0.1, ramp_rate = 0.05 }";
    run_recorded(
        &knob_config(dir.path(), knob, "tf_rate = 0.25"),
        dir.path(),
        ClockKind::Simulated,
        Duration::from_secs(10),
    );
    let d = dump(&dir.path().join("knob.rrd"));
    let logged = rows(&d, "/main/rf/g");
    let times: Vec<f64> = logged.iter().map(|r| r["time"].as_f64().unwrap()).collect();
    assert_eq!(times, [0.0, 4.0, 8.0, 9.5]);
    let last_kf = -numbers(&logged[3]["den"])[1];
    assert!((last_kf - (0.1 + 0.05 * 9.5)).abs() < 1e-12, "the final value: {last_kf}");
}

#[test]
fn a_full_queue_drops_samples_and_counts_every_one() {
    let dir = tempfile::tempdir().unwrap();
    let config = closed_loop(dir.path()).replace("save = ", "queue = 1\nwhen_full = \"drop\"\nsave = ");
    let ticks = 20_000;
    run_recorded(&config, dir.path(), ClockKind::Simulated, Duration::from_secs_f64(PERIOD * ticks as f64));
    let d = dump(&dir.path().join("run.rrd"));
    let recorded = rows(&d, "/main/plant/y").len();
    let dropped = dropped(&d);
    assert!(dropped > 0, "a one-sample queue on an as-fast-as-possible run must overflow");
    assert_eq!(recorded + dropped, ticks, "every tick is either recorded or counted as dropped");
}

#[test]
fn a_real_time_run_has_a_wall_clock_timeline() {
    let dir = tempfile::tempdir().unwrap();
    let config = closed_loop(dir.path()).replace("period = \"0.5s\"", "period = \"10ms\"");
    run_recorded(&config, dir.path(), ClockKind::RealTime, Duration::from_millis(200));
    let d = dump(&dir.path().join("run.rrd"));
    let plant = rows(&d, "/main/plant/y");
    assert!(plant.len() >= 15, "{} ticks", plant.len());
    let wall: Vec<i64> = plant.iter().map(|r| r["wall_time"].as_i64().expect("wall_time on real time")).collect();
    assert!(wall.windows(2).all(|w| w[1] > w[0]), "wall time advances");
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as i64;
    assert!((now - wall[0]).abs() < 60_000_000_000, "nanoseconds since the epoch");
    assert!(static_text(&d, "/run/config", "TextDocument:text").contains("real time"));
}

#[test]
fn the_blueprint_lays_out_signals_parameters_bode_and_pole_zero_panels() {
    let dir = tempfile::tempdir().unwrap();
    run_recorded(&closed_loop(dir.path()), dir.path(), ClockKind::Simulated, Duration::from_secs(5));
    let d = dump(&dir.path().join("run.rrd"));
    let bp = d["blueprint"].as_object().expect("a blueprint store in the recording");
    // view name -> (class, origin, contents, has a whole-run time axis)
    let mut views = std::collections::BTreeMap::new();
    for (path, e) in bp.iter().filter(|(p, _)| p.starts_with("/view/") && p.matches('/').count() == 2) {
        let row = &e["rows"][0];
        let contents = &bp[&format!("{path}/ViewContents")]["rows"][0]["ViewContents:query"];
        views.insert(
            row["ViewBlueprint:display_name"][0].as_str().unwrap().to_string(),
            (
                row["ViewBlueprint:class_identifier"][0].as_str().unwrap().to_string(),
                row["ViewBlueprint:space_origin"][0].as_str().unwrap().to_string(),
                contents.clone(),
                bp.contains_key(&format!("{path}/TimeAxis")),
            ),
        );
    }
    let view = |name: &str| views.get(name).unwrap_or_else(|| panic!("no view '{name}' in {:?}", views.keys()));
    let (class, _, contents, whole_run) = view("main: signals");
    assert_eq!(class, "TimeSeries");
    assert!(whole_run, "the time axis spans the run");
    for p in ["/main/sp/y", "/main/plant/y", "/main/err/y", "/main/pi/y"] {
        assert!(contents.as_array().unwrap().contains(&Value::from(format!("+ {p}"))), "{p} in {contents}");
    }
    assert_eq!(view("main: parameters").2, serde_json::json!(["+ /main/est/y", "+ /pool/theta0"]));
    assert!(view("main: timing [µs]").2.as_array().unwrap().contains(&Value::from("+ /main/timing/step/plant")));
    assert_eq!(view("plant_model: |G| [dB]").0, "2D");
    assert_eq!(view("plant_model: |G| [dB]").1, "/main/plant/model/bode/magnitude");
    assert_eq!(view("plant_model: phase [deg]").1, "/main/plant/model/bode/phase");
    assert_eq!(view("plant_model: poles × zeros ○").1, "/main/plant/model/pole_zero");
    assert_eq!(view("config").0, "TextDocument");
}

#[test]
fn the_command_line_records_only_when_asked() {
    let dir = tempfile::tempdir().unwrap();
    let run = |extra: &[&str]| {
        let out = std::process::Command::new(multicon_bin())
            .args(["run", "-q", "--until", "80s"])
            .args(extra)
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).unwrap()
    };
    run(&[]);
    let rrd_files = || {
        std::fs::read_dir(dir.path())
            .unwrap()
            .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "rrd"))
            .count()
    };
    assert_eq!(rrd_files(), 0, "no [rerun] section and no flag: nothing recorded");
    let stdout = run(&["--rrd", "default.rrd"]);
    assert!(stdout.contains("rerun: default.rrd"), "{stdout}");
    verify(&dir.path().join("default.rrd"));
    let d = dump(&dir.path().join("default.rrd"));
    assert_eq!(rows(&d, "/main/plant/y").len(), 10, "ticks at 0, 8, ..., 72 s: before --until");
}

/// The `rerun` executable itself (pip's `rerun` on PATH is a wrapper that runs it as a child,
/// which stopping the wrapper would leave behind).
fn rerun_binary() -> std::path::PathBuf {
    let out = std::process::Command::new("python3")
        .args(["-c", "import os, rerun_cli; print(os.path.join(os.path.dirname(rerun_cli.__file__), 'rerun'))"])
        .output()
        .expect("python3");
    assert!(out.status.success(), "rerun-sdk is missing: {}", multicon_tests::RERUN_PYTHON);
    std::path::PathBuf::from(String::from_utf8(out.stdout).unwrap().trim())
}

fn wait_for_port(port: u16) {
    for _ in 0..300 {
        if std::net::TcpStream::connect(("127.0.0.1", port)).is_ok() {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("nothing listens on 127.0.0.1:{port}");
}

/// Stop a process with SIGTERM, so a `rerun --save` server finishes its file.
fn terminate(pid: u32) {
    let status = std::process::Command::new("kill").arg(pid.to_string()).status().unwrap();
    assert!(status.success());
    for _ in 0..100 {
        if !Path::new(&format!("/proc/{pid}")).exists() {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn connect_streams_to_a_running_viewer() {
    let dir = tempfile::tempdir().unwrap();
    // Rerun's own server on a free loopback port, saving what it receives.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let received = dir.path().join("received.rrd");
    let mut server = std::process::Command::new(rerun_binary())
        .args(["--bind", "127.0.0.1", "--port", &port.to_string(), "--save"])
        .arg(&received)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    wait_for_port(port);
    let out = std::process::Command::new(multicon_bin())
        .args(["run", "-q", "--until", "80s", "--connect-viewer", &format!("rerun+http://127.0.0.1:{port}/proxy")])
        .current_dir(dir.path())
        .output()
        .unwrap();
    terminate(server.id());
    let _ = server.wait();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let d = dump(&received);
    assert_eq!(rows(&d, "/main/plant/y").len(), 10);
    assert!(!d["blueprint"].as_object().unwrap().is_empty(), "the blueprint goes to the viewer too");
}

#[test]
fn spawn_starts_the_rerun_on_path_and_streams_to_it() {
    let dir = tempfile::tempdir().unwrap();
    // A stand-in `rerun` first on PATH: Rerun's own server, saving to a file instead of showing.
    let bin = dir.path().join("bin");
    std::fs::create_dir(&bin).unwrap();
    let (pid_file, received) = (dir.path().join("viewer.pid"), dir.path().join("spawned.rrd"));
    let fake = bin.join("rerun");
    std::fs::write(
        &fake,
        format!(
            "#!/bin/sh\necho $$ > '{}'\nexec '{}' --bind 127.0.0.1 --save '{}' \"$@\"\n",
            pid_file.display(),
            rerun_binary().display(),
            received.display()
        ),
    )
    .unwrap();
    std::process::Command::new("chmod").arg("+x").arg(&fake).status().unwrap();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    // Output to a file, not a pipe: the spawned viewer inherits it and outlives the run.
    let log = dir.path().join("multicon.log");
    let file = std::fs::File::create(&log).unwrap();
    let status = std::process::Command::new(multicon_bin())
        .args(["run", "-q", "--until", "80s", "--spawn-viewer"])
        .env("PATH", path)
        .current_dir(dir.path())
        .stdout(file.try_clone().unwrap())
        .stderr(file)
        .status()
        .unwrap();
    let log_text = || std::fs::read_to_string(&log).unwrap_or_default();
    let pid = std::fs::read_to_string(&pid_file)
        .unwrap_or_else(|_| panic!("the rerun on PATH was not started: {}", log_text()));
    terminate(pid.trim().parse().unwrap());
    assert!(status.success(), "{}", log_text());
    assert_eq!(rows(&dump(&received), "/main/plant/y").len(), 10);
}

/// The shipped Fig. 2.8 run, recorded: the Smith predictor's residual filter G_f reaches the
/// viewer as a transfer function, once at the start (kf = 0: G_f = 1) and once when the schedule
/// turns it to kf = 0.95 at 3600 s, with the Bode plot and pole of (1 - kf)/(1 - kf z^-1)
/// (python-control's, and the pole at kf).
#[test]
fn the_smith_predictors_residual_filter_reaches_the_viewer_when_the_schedule_changes_it() {
    let dir = tempfile::tempdir().unwrap();
    let shipped = std::fs::read_to_string(multicon_tests::workspace_root().join("configs/fig2_8.toml")).unwrap();
    let rrd = dir.path().join("fig2_8.rrd");
    let config = format!("{shipped}\n[rerun]\nsave = \"{}\"\n", rrd.display());
    run_recorded(&config, dir.path(), ClockKind::Simulated, Duration::from_secs(4000));
    verify(&rrd);
    let d = dump(&rrd);

    let logged = rows(&d, "/main/smith/gf");
    let times: Vec<f64> = logged.iter().map(|r| r["time"].as_f64().unwrap()).collect();
    assert_eq!(times, [0.0, 3600.0], "at the start and at the scheduled change only");
    for (row, kf) in logged.iter().zip([0.0, 0.95]) {
        let (num, den) = (numbers(&row["num"]), numbers(&row["den"]));
        assert!(
            (num[0] - (1.0 - kf)).abs() < 1e-12 && (den[1] + kf).abs() < 1e-12,
            "G_f at kf = {kf}: {num:?} / {den:?}"
        );
    }
    let poles = column(&d, "/main/smith/gf/pole_zero", "poles_re");
    assert!((poles[1][0] - 0.95).abs() < 1e-12, "the filter's pole at kf: {poles:?}");
    let worst: Value =
        serde_json::from_str(&rrd_tool(&["python-control", rrd.to_str().unwrap(), "/main/smith/gf"])).unwrap();
    assert_eq!(worst["compared"], 2);
    for what in ["magnitude", "phase"] {
        assert!(worst[what].as_f64().unwrap() < 1e-9, "{what} differs from python-control by {}", worst[what]);
    }
}
