//! docs/tutorial.md, followed literally: in a copy of the workspace, its marked commands run in
//! order (scaffold, cargo test and build of the new plugin, check, analyze, run) and its marked
//! files are written where it says; then the run is checked against the closed loop computed
//! here from the heater's exact sampled model and the tutorial's law.

use multicon_tests::steps::{Step, copy_workspace, marked_steps, run_script};
use multicon_tests::{Csv, rrd_tool, workspace_root};
use std::time::Instant;

/// The heater's thermocouple 1 (thesis Table 5.1) and the loop of the tutorial's config.
const K: f64 = 0.76;
const TAU: f64 = 70.0;
const THETA: f64 = 8.0;
const T: f64 = 8.0;
const TICKS: usize = 190;
const NOMINAL_VALVE: f64 = 50.0;
const NOMINAL_TEMPERATURE: f64 = 35.0;

/// The setpoint and λ of the tutorial's config at time t.
fn setpoint(t: f64) -> f64 {
    match t {
        t if t < 80.0 => 35.0,
        t if t < 560.0 => 37.0,
        t if t < 1040.0 => 36.0,
        _ => 37.0,
    }
}

fn lambda(t: f64) -> f64 {
    if t < 960.0 { 8.0 } else { 24.0 }
}

/// SIMC: kc = τ/(k(λ + θ')), ti = min(τ, 4(λ + θ')), θ' = θ + T/2.
fn gains(lambda: f64) -> (f64, f64) {
    let delay = THETA + T / 2.0;
    (TAU / (K * (lambda + delay)), TAU.min(4.0 * (lambda + delay)))
}

/// The closed loop, tick by tick: temperature and valve. The tank answers the valve held over
/// each period exactly as a sampled first-order lag, x(j) = a x(j-1) + b (valve(j-1) - 50), and
/// thermocouple 1 reads the tank one period (θ = T) late; the controller is the velocity-form PI
/// from rest, its output du limited to ±50, the valve 50 + du limited to 0-100.
fn expected_loop() -> (Vec<f64>, Vec<f64>) {
    let a = (-T / TAU).exp();
    let b = K * (1.0 - a);
    let (mut tank, mut temperature, mut valve) = (vec![0.0; TICKS], Vec::new(), Vec::<f64>::new());
    let (mut du, mut last_error) = (0.0, None::<f64>);
    for k in 0..TICKS {
        let t = k as f64 * T;
        if k >= 1 {
            tank[k] = a * tank[k - 1] + b * (valve[k - 1] - NOMINAL_VALVE);
        }
        let y = NOMINAL_TEMPERATURE + if k >= 1 { tank[k - 1] } else { 0.0 };
        let e = setpoint(t) - y;
        let (kc, ti) = gains(lambda(t));
        let de = e - last_error.unwrap_or(e);
        last_error = Some(e);
        du = (du + kc * (de + T / ti * e)).clamp(-50.0, 50.0);
        temperature.push(y);
        valve.push((NOMINAL_VALVE + du).clamp(0.0, 100.0));
    }
    (temperature, valve)
}

/// A complex number as (re, im).
type Complex = (f64, f64);

fn mul(a: Complex, b: Complex) -> Complex {
    (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0)
}

fn div(a: Complex, b: Complex) -> Complex {
    let d = b.0 * b.0 + b.1 * b.1;
    ((a.0 * b.0 + a.1 * b.1) / d, (a.1 * b.0 - a.0 * b.1) / d)
}

/// The open loop at frequency ω (rad/s) at λ = 8 s as (|L|, arg L in radians, unwrapped):
/// L = C G, G(z) = b z^-2/(1 - a z^-1) from the controller's output to the temperature,
/// C(z) = (kc (1 + T/ti) - kc z^-1)/(1 - z^-1). The rational part's phase lies in (-π, 0) (an
/// integrator and a lag, a zero below them), so atan2 gives it unwrapped; z^-2 adds -2ωT.
fn open_loop(omega: f64) -> (f64, f64) {
    let a = (-T / TAU).exp();
    let b = K * (1.0 - a);
    let (kc, ti) = gains(8.0);
    let zi: Complex = ((omega * T).cos(), -(omega * T).sin()); // z^-1 on the unit circle
    let c = div((kc * (1.0 + T / ti) - kc * zi.0, -kc * zi.1), (1.0 - zi.0, -zi.1));
    let g = div((b, 0.0), (1.0 - a * zi.0, -a * zi.1));
    let rational = mul(c, g);
    (rational.0.hypot(rational.1), rational.1.atan2(rational.0) - 2.0 * omega * T)
}

/// The ω in (lo, hi) where `f` (decreasing there) crosses zero, by bisection.
fn crossing(lo: f64, hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    let (mut lo, mut hi) = (lo, hi);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

/// When `y` (sampled every T from tick `from`) first reaches `level`, by linear interpolation
/// between the two ticks around it.
fn time_to(y: &[f64], from: usize, level: f64) -> f64 {
    let k = (from..y.len()).find(|&k| y[k] >= level).expect("the level is reached");
    (k - 1) as f64 * T + T * (level - y[k - 1]) / (y[k] - y[k - 1])
}

/// The figures the tutorial quotes, recomputed: its text must say them as computed here.
fn check_quoted_figures(page: &str, temperature: &[f64], analyze: &str) {
    let nyquist = std::f64::consts::PI / T;
    // Gain crossover (|L| = 1) and phase crossover (arg L = -π): one each below the Nyquist
    // frequency, as analyze says.
    let wc = crossing(1e-4, nyquist, |w| open_loop(w).0.ln());
    let phase_margin = 180.0 + open_loop(wc).1.to_degrees();
    let w180 = crossing(1e-4, nyquist, |w| open_loop(w).1 + std::f64::consts::PI);
    let gain_margin = 1.0 / open_loop(w180).0;
    let printed = |what: &str| -> f64 {
        let line = analyze.lines().find(|l| l.starts_with(what)).unwrap_or_else(|| panic!("no {what} in:\n{analyze}"));
        line[what.len()..].split_whitespace().next().unwrap().parse().unwrap()
    };
    // analyze prints 6 and 4 decimals.
    assert!((printed("gain margin") - gain_margin).abs() < 1e-5, "{gain_margin} vs {analyze}");
    assert!((printed("phase margin") - phase_margin).abs() < 1e-3, "{phase_margin} vs {analyze}");
    let quote = format!("a gain margin of {gain_margin:.1} and a phase margin of {phase_margin:.0}°");
    assert!(page.contains(&quote), "the tutorial should say: {quote}");

    // The first step (35 -> 37 at tick 10, λ = 8 s): 63 % about θ + λ after it (within a
    // period: the tuning accounts for the hold's delay on average only), and its overshoot.
    let first = time_to(temperature, 10, 35.0 + 0.63 * 2.0) - 80.0;
    assert!((first - (THETA + 8.0)).abs() <= T, "63 % after {first} s");
    let overshoot = (temperature[10..70].iter().cloned().fold(f64::MIN, f64::max) - 37.0) / 2.0 * 100.0;
    // The last step (36 -> 37 at tick 130, λ = 24 s): slower, without overshoot.
    let last = time_to(temperature, 130, 36.0 + 0.63) - 1040.0;
    assert!((last - (THETA + 24.0)).abs() <= T, "63 % after {last} s");
    assert!(temperature[130..].iter().all(|&y| y < 37.0), "no overshoot after the retune");
    let (kc_tight, kc_slow) = (gains(8.0).0, gains(24.0).0);
    for quote in [
        format!("({first:.0} s with λ = 8 s)"),
        format!("overshoots by {overshoot:.0} %"),
        format!("63 % of it {last:.0} s after the step"),
        format!("kc falls from {kc_tight:.1} to {kc_slow:.1}"),
    ] {
        assert!(page.contains(&quote), "the tutorial should say: {quote}");
    }
}

#[test]
fn the_tutorial_scaffolds_builds_and_runs_a_controller_that_tracks_its_setpoint() {
    let started = Instant::now();
    let page = std::fs::read_to_string(workspace_root().join("docs/tutorial.md")).expect("docs/tutorial.md");
    let steps = marked_steps(&page);
    let files: Vec<&str> =
        steps.iter().filter_map(|s| if let Step::File { path, .. } = s { Some(path.as_str()) } else { None }).collect();
    assert_eq!(files, ["plugins/imc_pi/src/lib.rs", "plugins/imc_pi/src/tests.rs", "plugins/imc_pi/csth.toml"]);
    assert!(matches!(&steps[0], Step::Run(s) if s.starts_with("multicon new plugin imc_pi")), "{:?}", steps[0]);

    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("multicon");
    copy_workspace(&root);
    let target = root.join("target");
    let mut printed = String::new();
    for step in &steps {
        match step {
            Step::Run(script) => printed += &String::from_utf8_lossy(&run_script(script, &root, &target).stdout),
            Step::File { path, text } => {
                std::fs::write(root.join(path), text).unwrap_or_else(|e| panic!("{path}: {e}"))
            }
        }
    }
    let manifest = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    assert!(manifest.contains("\"plugins/imc_pi\","), "the scaffold made the plugin a workspace member");

    let csv = Csv::read(&root.join("imc_pi.csv"));
    assert_eq!(csv.header, ["t", "sp", "temperature", "valve", "imc.gains[0]", "imc.gains[1]"]);
    assert_eq!(csv.rows.len(), TICKS);
    let (temperature, valve, sp) = (csv.column("temperature"), csv.column("valve"), csv.column("sp"));
    // Tracking: at the end of each setpoint step (the tick before the next), the temperature is
    // at the setpoint.
    for end in [69, 129, TICKS - 1] {
        assert!(
            (temperature[end] - sp[end]).abs() < 1e-3,
            "t = {}: {} vs {}",
            end as f64 * T,
            temperature[end],
            sp[end]
        );
    }
    // The whole run is the closed loop computed above. The heater integrates its model exactly
    // (its own test: within 1e-10 of the sampled FOPDT), the law is the same arithmetic in
    // another order: differences are rounding, far below 1e-8 on values of 35 and 50.
    let (want_temperature, want_valve) = expected_loop();
    for k in 0..TICKS {
        assert!(
            (temperature[k] - want_temperature[k]).abs() < 1e-8,
            "tick {k}: temperature {} vs {}",
            temperature[k],
            want_temperature[k]
        );
        assert!((valve[k] - want_valve[k]).abs() < 1e-8, "tick {k}: valve {} vs {}", valve[k], want_valve[k]);
    }
    // The on-line retune at 960 s shows in the gains the controller reports.
    let (kc, ti) = (csv.column("imc.gains[0]"), csv.column("imc.gains[1]"));
    assert_eq!((kc[119], ti[119]), gains(8.0), "before 960 s");
    assert_eq!((kc[120], ti[120]), gains(24.0), "from 960 s");
    check_quoted_figures(&page, &temperature, &printed);

    // The Rerun recording holds the run: the temperature's series is the historian's.
    let dump: serde_json::Value =
        serde_json::from_str(&rrd_tool(&["dump", root.join("imc_pi.rrd").to_str().unwrap()])).expect("JSON");
    let entities = dump["entities"].as_object().expect("entities by path");
    let rows = entities.get("/main/heater/temperature").and_then(|e| e["rows"].as_array());
    let rows =
        rows.unwrap_or_else(|| panic!("no temperature in the recording: {:?}", entities.keys().collect::<Vec<_>>()));
    let logged: Vec<f64> = rows.iter().map(|r| r["Scalars:scalars"][0].as_f64().expect("a scalar")).collect();
    assert_eq!(logged, temperature);
    eprintln!("the tutorial, end to end: {:.1} s", started.elapsed().as_secs_f64());
}
