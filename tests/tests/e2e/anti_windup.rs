//! Limits and anti-windup of `pid` on a saturating plant: the stirred-tank heater, whose steam
//! valve stops at 0 and 100 %, driven to its limit by a large setpoint step. Four copies of the
//! loop run side by side in one simulated run, on identical plants (same noise seed):
//!
//! - `own`: pid in deviation from 50 %, its limits ±50 % the valve's own;
//! - `linear`: the windup-prone reference, a positional PI u = K_c e + K_i T_s Σe written as the
//!   linear `tf` (K_c + K_i T_s - K_c z^-1)/(1 - z^-1), clamped only by the valve;
//! - `reset`: pid with limits ±1000 %, wider than the valve, and external reset from the valve
//!   actually applied (track = true, u_track = valve_applied - 50);
//! - `wide`: the same pid without external reset.

use multicon_tests::{Csv, run_sim};
use std::time::Duration;

/// Thermocouple 1 (one sample of dead time). K_c as in section 2.7; K_i = 0.05 1/s, a stronger
/// integral than its 0.019 so that the windup-prone PI's sum grows enough while the valve is
/// saturated to show (T_i = 60 s; a 1 degC step still overshoots by only 2 %).
const KC: f64 = 3.0;
const KI: f64 = 0.05;
const TS: f64 = 8.0;
/// The setpoint step 35 -> 65 degC at tick STEP (valve 89.5 % at steady state): the PI's first
/// move alone (K_c · 30 = 90 %) takes the valve from 50 % to its end.
const STEP: usize = 10;
const SP_HIGH: f64 = 65.0;
const TICKS: usize = 250;

/// One loop: plant `plant_<tag>` reading `valve_<tag>`, the controller `controller`, a bias
/// adding the 50 % operating point and clamping to the valve's range.
fn loop_instances(tag: &str, controller: &str) -> String {
    format!(
        r#"
[[instance]]
name = "plant_{tag}"
plugin = "csth"
params = {{ noise_std = 0.02, seed = 7 }}
alias = {{ valve = {{ var = "valve_{tag}", delay = 1 }}, temperature = "y_{tag}", valve_applied = "applied_{tag}" }}
{controller}
[[instance]]
name = "bias_{tag}"
plugin = "sum"
params = {{ kb = 0.0, bias = 50.0, lo = 0.0, hi = 100.0 }}
alias = {{ a = "u_{tag}", y = "valve_{tag}" }}
"#
    )
}

fn pid(tag: &str, limit: f64, track: bool) -> String {
    let u_track = if track { format!(", u_track = \"track_{tag}\"") } else { String::new() };
    format!(
        r#"
[[instance]]
name = "pi_{tag}"
plugin = "pid"
params = {{ kc = {KC}, ki = {KI}, u_min = -{limit}, u_max = {limit}, track = {track} }}
alias = {{ sp = "sp", y = "y_{tag}", u = "u_{tag}"{u_track} }}
"#
    )
}

fn config(csv: &str) -> String {
    let track = r#"
[[instance]]
name = "track_reset"
plugin = "sum"
params = { kb = 0.0, bias = -50.0 }
alias = { a = "applied_reset", y = "track_reset" }
"#;
    let linear = format!(
        r#"
[[instance]]
name = "e_linear"
plugin = "sum"
alias = {{ a = "sp", b = "y_linear", y = "e_linear" }}

[[instance]]
name = "pi_linear"
plugin = "tf"
params = {{ num = [{}, -{KC}], den = [1.0, -1.0] }}
alias = {{ u = "e_linear", y = "u_linear" }}
"#,
        KC + KI * TS
    );
    let loops = [
        loop_instances("own", &pid("own", 50.0, false)),
        loop_instances("linear", &linear),
        loop_instances("reset", &format!("{track}{}", pid("reset", 1000.0, true))),
        loop_instances("wide", &pid("wide", 1000.0, false)),
    ];
    let tasks = |tag: &str, middle: &[&str]| {
        let mut t = vec![format!("\"plant_{tag}\"")];
        t.extend(middle.iter().map(|m| format!("\"{m}\"")));
        t.push(format!("\"bias_{tag}\""));
        t.join(", ")
    };
    let columns: Vec<String> = ["own", "linear", "reset", "wide"]
        .iter()
        .flat_map(|t| [format!("\"y_{t}\""), format!("\"u_{t}\""), format!("\"applied_{t}\"")])
        .collect();
    format!(
        r#"
[[instance]]
name = "setpoint"
plugin = "signal"
params = {{ initial = 35.0, step_times = [{}], step_values = [{SP_HIGH}] }}
alias = {{ y = "sp" }}
{}
[[loop]]
name = "main"
period = "{TS}s"
tasks = ["setpoint", {}, {}, {}, {}]

[[historian]]
file = "{csv}"
loop = "main"
variables = ["sp", {}]
"#,
        STEP as f64 * TS,
        loops.concat(),
        tasks("own", &["pi_own"]),
        tasks("linear", &["e_linear", "pi_linear"]),
        tasks("reset", &["track_reset", "pi_reset"]),
        tasks("wide", &["pi_wide"]),
        columns.join(", ")
    )
}

struct Run {
    /// sp - y, per tick.
    e: Vec<f64>,
    u: Vec<f64>,
    applied: Vec<f64>,
}

impl Run {
    fn of(csv: &Csv, tag: &str) -> Run {
        let (sp, y) = (csv.column("sp"), csv.column(&format!("y_{tag}")));
        Run {
            e: sp.iter().zip(&y).map(|(s, y)| s - y).collect(),
            u: csv.column(&format!("u_{tag}")),
            applied: csv.column(&format!("applied_{tag}")),
        }
    }

    /// The first tick after the step at which the error is negative (y above the setpoint).
    fn turn(&self) -> usize {
        (STEP..TICKS).find(|&k| self.e[k] < 0.0).expect("y reaches the setpoint")
    }

    /// The valve the controller's output at tick k commands: applied over the next period.
    fn valve_after(&self, k: usize) -> f64 {
        self.applied[k + 1]
    }

    fn overshoot(&self) -> f64 {
        -self.e[STEP..].iter().copied().fold(f64::INFINITY, f64::min)
    }
}

#[test]
fn pid_leaves_the_valve_limit_when_the_error_turns_and_a_positional_pi_winds_up() {
    let dir = tempfile::tempdir().unwrap();
    let csv_path = dir.path().join("windup.csv");
    let report =
        run_sim(&config(&csv_path.display().to_string()), dir.path(), Duration::from_secs_f64(TICKS as f64 * TS));
    assert!(report.loops.iter().all(|l| l.faults.is_empty()), "{:?}", report.loops);
    let csv = Csv::read(&csv_path);
    let [own, linear, reset, wide] = ["own", "linear", "reset", "wide"].map(|t| Run::of(&csv, t));
    for (name, run) in [("own", &own), ("linear", &linear), ("reset", &reset), ("wide", &wide)] {
        assert_eq!(run.valve_after(STEP), 100.0, "{name}: the step does not saturate the valve");
    }
    let (t_own, t_linear) = (own.turn(), linear.turn());
    eprintln!(
        "anti-windup: turn at tick {t_own} (own), {t_linear} (linear), {} (reset), {} (wide); overshoot {:.2} (own), \
         {:.2} (linear), {:.2} (reset), {:.2} (wide) degC",
        reset.turn(),
        wide.turn(),
        own.overshoot(),
        linear.overshoot(),
        reset.overshoot(),
        wide.overshoot()
    );
    // With its limits at the valve's, pid is off the limit no later than the first sample with
    // e < 0 (here long before: the proportional part falls with the error).
    assert!(own.valve_after(t_own) < 100.0, "pid still at the valve limit after the error turned");
    // The positional PI's sum has grown while the valve was open: it stays at 100 % well past
    // the turn, and overshoots far more.
    assert!((t_linear..t_linear + 5).all(|k| linear.valve_after(k) == 100.0), "the positional PI does not wind up");
    // The overshoot with pid stays within 1 degC (3 % of the step); the positional PI's windup
    // adds several degrees (a simulation of the ZOH model beforehand: about 6 degC).
    assert!(own.overshoot() < 1.0 && linear.overshoot() > 3.0, "{} {}", own.overshoot(), linear.overshoot());

    // External reset: limits 20 times wider than the valve's, and still the same valve as with
    // pid's limits at the valve's (each increment starts from what the valve applied), although
    // its own output goes beyond the valve's range.
    assert!(reset.u.iter().any(|&u| u > 50.0), "the wide-limit output never passed the valve's end");
    for k in 0..TICKS {
        assert!(
            (reset.applied[k] - own.applied[k]).abs() < 1e-9,
            "tick {k}: {} vs {}",
            reset.applied[k],
            own.applied[k]
        );
    }
    assert!(reset.valve_after(reset.turn()) < 100.0);
    // Without it the wide-limit pid winds up like the positional PI.
    let t_wide = wide.turn();
    assert!(wide.u[t_wide] > 50.0 && (t_wide..t_wide + 5).all(|k| wide.valve_after(k) == 100.0));
    assert!(wide.overshoot() > 3.0);
}
