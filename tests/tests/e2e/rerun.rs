//! Rerun streaming, read back with Rerun's own tooling: the `rerun` CLI (`rrd verify`) and the
//! Python SDK's `RrdReader` (tests/python/rrd.py). Logged values are compared with the
//! historian's CSV of the same run, frequency responses and pole-zero sets with python-control.
//!
//! Needs `pip install rerun-sdk==0.36.3 control`; without it these tests fail and say so.

use multicon::recorder::segments::segment_path;
use multicon::wiring::ClockKind;
use multicon_tests::{Csv, build_c_plugin, multicon_bin, rerun_cli, rrd_tool, run_recorded};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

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

/// Every segment of one recording read together (rrd.py segments): per segment what it holds,
/// and every entity's rows over all of them, as `dump` gives them.
fn segments(files: &[PathBuf]) -> Value {
    let mut args = vec!["segments"];
    args.extend(files.iter().map(|f| f.to_str().unwrap()));
    serde_json::from_str(&rrd_tool(&args)).expect("rrd.py segments gives JSON")
}

/// The segment files of the recording begun at `first`, in order.
fn segment_files(first: &Path) -> Vec<PathBuf> {
    (0..).map(|i| segment_path(first, i)).take_while(|p| p.exists()).collect()
}

/// Every segment is one recording; the first `whole` of them begin with its preamble: the
/// blueprint and the entities' descriptions.
fn assert_one_recording_with_its_preamble(d: &Value, whole: usize) {
    let ids: std::collections::BTreeSet<String> = d["segments"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|s| s["recording_ids"].as_array().unwrap().iter().map(|id| id.as_str().unwrap().to_string()))
        .collect();
    assert_eq!(ids.len(), 1, "one recording id over the segments: {ids:?}");
    for s in d["segments"].as_array().unwrap().iter().take(whole) {
        assert_eq!(s["blueprints"], 1, "{}: its own blueprint", s["path"]);
        assert_eq!(s["static"]["/main/plant/y"]["variable"][0], "y", "{}: the entities' descriptions", s["path"]);
        assert!(s["static"]["/run/config"]["TextDocument:text"][0].is_string(), "{}: the config", s["path"]);
    }
}

/// Every view of a recording's blueprint: name -> (class, origin, contents, whether its time
/// axis spans the whole run).
fn views(d: &Value) -> std::collections::BTreeMap<String, (String, String, Value, bool)> {
    let bp = d["blueprint"].as_object().expect("a blueprint store in the recording");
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
    views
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
    // Every tick recorded (real time drops samples when the recorder falls behind, by default).
    let config = closed_loop(dir.path()).replace("period = \"0.5s\"", "period = \"10ms\"") + "when_full = \"wait\"\n";
    let report = run_recorded(&config, dir.path(), ClockKind::RealTime, Duration::from_millis(200));
    let main = &report.loops[0];
    let d = dump(&dir.path().join("run.rrd"));
    // However many ticks a busy machine let run: one row for each, on the loop's 10 ms grid.
    let plant = rows(&d, "/main/plant/y");
    assert!(main.ticks >= 1);
    assert_eq!(plant.len() as u64, main.ticks, "one row per tick that ran");
    let tick: Vec<i64> = plant.iter().map(|r| r["tick"].as_i64().expect("a tick")).collect();
    for (r, k) in plant.iter().zip(&tick) {
        assert!((r["time"].as_f64().unwrap() - *k as f64 * 0.01).abs() < 1e-12, "tick {k} at its nominal time");
    }
    assert!(tick.windows(2).all(|w| w[1] > w[0]) && *tick.last().unwrap() < 20, "ticks of [0, 200 ms): {tick:?}");
    // The deadlines that had no tick were missed, and counted: as logged with each tick, and
    // in the report (which also counts deadlines missed after the last tick).
    let skipped = (tick.last().unwrap() + 1) as u64 - main.ticks;
    let logged = column(&d, "/main/timing/overruns", "Scalars:scalars").last().unwrap()[0];
    assert!(logged >= skipped as f64, "{skipped} ticks skipped, {logged} overruns logged");
    assert!(main.overruns as f64 >= logged, "{logged} overruns logged, {} reported", main.overruns);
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
    let views = views(&d);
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
    assert_eq!(rows(&d, "/main/plant/temperature").len(), 10, "ticks at 0, 8, ..., 72 s: before --until");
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

/// Wait (a minute at most) until a `rerun --save` server has saved `rows` rows of `path`, which
/// a busy machine may take a while to do after the run that sent them has ended.
fn wait_until_saved(rrd: &Path, path: &str, rows: usize) {
    for _ in 0..60 {
        let saved = std::fs::metadata(rrd).is_ok()
            && std::process::Command::new("python3")
                .arg(multicon_tests::workspace_root().join("tests/python/rrd.py"))
                .args(["dump", rrd.to_str().unwrap()])
                .output()
                .ok()
                .filter(|out| out.status.success())
                .and_then(|out| serde_json::from_slice::<Value>(&out.stdout).ok())
                .is_some_and(|d| d["entities"][path]["rows"].as_array().is_some_and(|r| r.len() >= rows));
        if saved {
            return;
        }
        std::thread::sleep(Duration::from_secs(1));
    }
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
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // The run has sent everything when it ends; the server saves it as fast as the machine lets it.
    wait_until_saved(&received, "/main/plant/temperature", 10);
    terminate(server.id());
    let _ = server.wait();
    let d = dump(&received);
    assert_eq!(rows(&d, "/main/plant/temperature").len(), 10);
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
    if status.success() {
        wait_until_saved(&received, "/main/plant/temperature", 10);
    }
    terminate(pid.trim().parse().unwrap());
    assert!(status.success(), "{}", log_text());
    assert_eq!(rows(&dump(&received), "/main/plant/temperature").len(), 10);
}

/// Run the shipped Fig. 2.8 config for `until`, recorded in `dir`; the recording.
fn record_fig2_8(dir: &Path, until: Duration) -> PathBuf {
    let shipped = std::fs::read_to_string(multicon_tests::workspace_root().join("configs/fig2_8.toml")).unwrap();
    let rrd = dir.join("fig2_8.rrd");
    let config = format!("{shipped}\n[rerun]\nsave = \"{}\"\n", rrd.display());
    run_recorded(&config, dir, ClockKind::Simulated, until);
    rrd
}

/// The shipped Fig. 2.8 run, recorded: the Smith predictor's residual filter G_f reaches the
/// viewer as a transfer function, once at the start (kf = 0: G_f = 1) and once when the schedule
/// turns it to kf = 0.95 at 3600 s, with the Bode plot and pole of (1 - kf)/(1 - kf z^-1)
/// (python-control's, and the pole at kf).
#[test]
fn the_smith_predictors_residual_filter_reaches_the_viewer_when_the_schedule_changes_it() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = record_fig2_8(dir.path(), Duration::from_secs(4000));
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

/// A recording is cut into segments after `segment_chunks` chunks, so the footer index held in
/// memory stays bounded: each segment ends in its footer (`rerun rrd verify` checks it),
/// begins with the recording's preamble, and together they hold every tick once, equal to the
/// historian's.
#[test]
fn a_long_recording_is_cut_into_segments_that_each_verify_and_together_hold_every_tick() {
    const LONG: usize = 3000;
    let dir = tempfile::tempdir().unwrap();
    let config = format!("{}segment_chunks = 8\n", closed_loop(dir.path()));
    run_recorded(&config, dir.path(), ClockKind::Simulated, Duration::from_secs_f64(PERIOD * LONG as f64));
    let files = segment_files(&dir.path().join("run.rrd"));
    assert!(files.len() >= 3, "a run of {LONG} ticks in segments of 8 chunks: {files:?}");
    for file in &files {
        verify(file);
    }
    let d = segments(&files);
    assert_one_recording_with_its_preamble(&d, files.len());
    let csv = Csv::read(&dir.path().join("run.csv"));
    let logged: Vec<f64> = column(&d, "/main/plant/y", "Scalars:scalars").into_iter().map(|v| v[0]).collect();
    assert_eq!(logged, csv.column("y"), "every tick once, over the segments");
    assert_eq!(logged.len(), LONG);
    let ticks: Vec<u64> = rows(&d, "/main/plant/y").iter().map(|r| r["tick"].as_u64().unwrap()).collect();
    assert_eq!(ticks, (0..LONG as u64).collect::<Vec<_>>());
}

/// A run killed with SIGKILL cannot write a footer. Its finished segments are whole (they
/// verify); the last has every message written before the kill but no footer: `rerun rrd
/// verify` says so, and verifies it with `--check-footers=false`; read together, the segments
/// give each tick from the first on once, as the historian wrote it.
///
/// Not how fast: the run is killed after its third segment has begun, wherever it then is.
#[test]
fn a_killed_run_keeps_its_finished_segments_whole_and_its_last_one_readable() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("long.toml");
    std::fs::write(&config, format!("{}segment_chunks = 8\n", closed_loop(dir.path()))).unwrap();
    let rrd = dir.path().join("run.rrd");
    // Simulated time, far longer than this test waits for it.
    let mut child = std::process::Command::new(multicon_bin())
        .args(["run", config.to_str().unwrap(), "--sim", "--until", "200000s", "-q"])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !segment_path(&rrd, 2).exists() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended by itself");
        assert!(started.elapsed() < Duration::from_secs(600), "no third segment after 10 minutes");
        std::thread::sleep(Duration::from_millis(20));
    }
    // Into the third segment, past its preamble.
    std::thread::sleep(Duration::from_millis(100));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();

    let files = segment_files(&rrd);
    let (last, finished) = files.split_last().unwrap();
    for file in finished {
        verify(file);
    }
    let out = rerun_cli(&["rrd", "verify", last.to_str().unwrap()]);
    assert!(!out.status.success(), "the last segment has no footer");
    assert!(String::from_utf8_lossy(&out.stderr).contains("Missing RRD footer"), "{out:?}");
    let out = rerun_cli(&["rrd", "verify", "--check-footers=false", last.to_str().unwrap()]);
    assert!(out.status.success(), "its messages verify: {}", String::from_utf8_lossy(&out.stderr));

    let d = segments(&files);
    assert_one_recording_with_its_preamble(&d, finished.len());
    let ticks: Vec<u64> = rows(&d, "/main/plant/y").iter().map(|r| r["tick"].as_u64().unwrap()).collect();
    assert!(!ticks.is_empty(), "rows written before the kill");
    assert_eq!(ticks, (0..ticks.len() as u64).collect::<Vec<_>>(), "each tick from the first on, once");
    let logged: Vec<f64> = column(&d, "/main/plant/y", "Scalars:scalars").into_iter().map(|v| v[0]).collect();
    let csv = Csv::read(&dir.path().join("run.csv")).column("y");
    assert!(csv.len() >= logged.len(), "the historian flushes every row; the recorder every 100 ms");
    assert_eq!(logged, csv[..logged.len()], "as the historian wrote them");
}

/// Fig. 2.8's loop opens on a panel per unit, the units the wiring implies: the setpoint, the
/// temperature and the Smith predictor's prediction (degC: the plant's output, and what the
/// PID and the predictor declare the same unit as it); the thermocouple number; the inlet
/// flow; the valve, the PID's output and the bias sum (%: what the plant's valve input reads);
/// the residual (a difference of temperatures).
#[test]
fn fig2_8_opens_on_a_panel_per_unit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dump(&record_fig2_8(dir.path(), Duration::from_secs(80)));
    let views = views(&d);
    let signals: Vec<(&str, Vec<&str>)> = views
        .iter()
        .filter(|(name, _)| name.starts_with("main: signals"))
        .map(|(name, (class, _, contents, _))| {
            assert_eq!(class, "TimeSeries");
            (name.as_str(), contents.as_array().unwrap().iter().map(|q| q.as_str().unwrap()).collect())
        })
        .collect();
    let want = [
        ("main: signals [#]", vec!["+ /main/thermocouple/y"]),
        ("main: signals [%]", vec!["+ /main/plant/valve_applied", "+ /main/pi/u", "+ /main/valve_bias/y"]),
        ("main: signals [cm3/s]", vec!["+ /main/plant/flow"]),
        (
            "main: signals [degC]",
            vec!["+ /main/setpoint/y", "+ /main/plant/temperature", "+ /main/smith/y_pred", "+ /main/pi/sp_work"],
        ),
        ("main: signals [ΔdegC]", vec!["+ /main/smith/residual"]),
    ];
    assert_eq!(signals, want);
    assert_eq!(static_text(&d, "/main/smith/residual", "unit"), "ΔdegC");
    assert_eq!(static_text(&d, "/main/setpoint/y", "unit"), "degC");
    assert_eq!(static_text(&d, "/main/valve_bias/y", "unit"), "%");
}

/// Each task's step time costs a clock read per task, so it is taken on ticks `task_timing`
/// apart: on a 10 ms loop with 50 ms, every fifth tick; the whole tick's time on every tick.
#[test]
fn step_times_are_logged_on_ticks_task_timing_apart() {
    let dir = tempfile::tempdir().unwrap();
    let config = format!("{}task_timing = \"50ms\"\n", closed_loop(dir.path()))
        .replace(&format!("period = \"{PERIOD}s\""), "period = \"10ms\"");
    run_recorded(&config, dir.path(), ClockKind::Simulated, Duration::from_secs(1));
    let d = dump(&dir.path().join("run.rrd"));
    let ticks = |path: &str| -> Vec<u64> { rows(&d, path).iter().map(|r| r["tick"].as_u64().unwrap()).collect() };
    assert_eq!(ticks("/main/timing/exec"), (0..100).collect::<Vec<_>>());
    for task in ["sp", "plant", "err", "pi", "est"] {
        assert_eq!(ticks(&format!("/main/timing/step/{task}")), (0..100).step_by(5).collect::<Vec<_>>(), "{task}");
    }
}

/// The nice value in a thread's /proc stat line (field 19; the name in parentheses may hold
/// spaces, so fields count from its end).
fn nice_in(stat: &str) -> i64 {
    stat[stat.rfind(')').unwrap() + 2..].split(' ').nth(16).unwrap().parse().unwrap()
}

fn this_threads_nice() -> i64 {
    nice_in(&std::fs::read_to_string("/proc/thread-self/stat").unwrap())
}

/// Each thread of this process: its name and nice value.
fn threads_and_nice() -> Vec<(String, i64)> {
    let mut out = Vec::new();
    for task in std::fs::read_dir("/proc/self/task").unwrap().flatten() {
        let (Ok(comm), Ok(stat)) =
            (std::fs::read_to_string(task.path().join("comm")), std::fs::read_to_string(task.path().join("stat")))
        else {
            continue; // ended meanwhile
        };
        out.push((comm.trim().to_string(), nice_in(&stat)));
    }
    out
}

#[test]
fn the_recorders_threads_are_background_work_and_the_control_thread_keeps_its_priority() {
    use multicon::observe::Observer;
    use multicon::recorder::{RECORDER_NICE, RerunRecorder};
    let dir = tempfile::tempdir().unwrap();
    let engine =
        multicon::engine::Engine::new(multicon_tests::build(&closed_loop(dir.path()), dir.path()).unwrap(), None)
            .unwrap();
    let nice_before = this_threads_nice();
    let settings =
        multicon::settings::rerun::RerunSettings { save: Some(dir.path().join("nice.rrd")), ..Default::default() };
    let mut recorder = RerunRecorder::open(&settings, "nice").unwrap();
    recorder.on_start(engine.info(), &engine.pool);
    // The recorder thread names itself and lowers its priority when it starts: wait for that.
    let started = Instant::now();
    let mut threads = threads_and_nice();
    while !threads.iter().any(|(n, nice)| n == "rerun-recorder" && *nice >= i64::from(RECORDER_NICE))
        && started.elapsed() < Duration::from_secs(10)
    {
        std::thread::sleep(Duration::from_millis(10));
        threads = threads_and_nice();
    }
    let ours: Vec<&(String, i64)> = threads
        .iter()
        .filter(|(name, _)| {
            name == "rerun-recorder" || name.starts_with("ChunkBatcher") || name.starts_with("RecordingStream")
        })
        .collect();
    assert!(
        ours.iter().any(|(n, _)| n == "rerun-recorder") && ours.iter().any(|(n, _)| n.starts_with("ChunkBatcher")),
        "{threads:?}"
    );
    for (name, nice) in &ours {
        assert!(*nice >= i64::from(RECORDER_NICE), "thread {name} runs at nice {nice}: {threads:?}");
    }
    assert_eq!(
        this_threads_nice(),
        nice_before,
        "the thread that opened the recorder (the control thread) keeps its priority"
    );
    drop(recorder);
}
