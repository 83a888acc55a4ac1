//! A task that fails (an error, a panic, a NaN output) through the ABI: its loop goes to manual
//! with its outputs held, the error names the instance, other loops go on, and the historian
//! keeps one row per tick.

use multicon_tests::{Csv, run_sim};
use std::time::Duration;

const FAULT_TICK: usize = 5;
const TICKS: usize = 20;

fn config(fault: u32, dir: &std::path::Path) -> String {
    format!(
        r#"
[variables]
x = [1.0, 2.0]

[[instance]]
name = "faulty"
plugin = "probe"
params = {{ fault = {fault}, fault_at = {FAULT_TICK}, gain = 3.0 }}
alias = {{ x = "x", y = "fy", steps = "fsteps" }}

[[instance]]
name = "watcher"
plugin = "probe"
alias = {{ x = "x", auto = "w_auto" }}

[[instance]]
name = "other"
plugin = "probe"
alias = {{ x = "x", steps = "osteps" }}

[[loop]]
name = "a"
period = 1
tasks = ["faulty", "watcher"]

[[loop]]
name = "b"
period = 1
tasks = ["other"]

[[historian]]
file = "{a}"
loop = "a"
variables = ["fy", "fsteps", "w_auto", "a.mode"]

[[historian]]
file = "{b}"
loop = "b"
variables = ["osteps", "b.mode"]
"#,
        a = dir.join("a.csv").display(),
        b = dir.join("b.csv").display()
    )
}

fn check_fault(fault: u32, expected_message: &str) {
    let dir = tempfile::tempdir().unwrap();
    let report = run_sim(&config(fault, dir.path()), dir.path(), Duration::from_secs(TICKS as u64));

    let a = &report.loops[0];
    assert_eq!(a.mode, multicon_sdk::Mode::Manual, "loop a must end in manual");
    assert_eq!(a.faults.len(), 1, "{:?}", a.faults);
    assert!(a.faults[0].starts_with("faulty: "), "the fault names the instance: {:?}", a.faults);
    assert!(a.faults[0].contains(expected_message), "{:?}", a.faults);
    assert_eq!(a.ticks, TICKS as u64, "loop a keeps ticking");
    let b = &report.loops[1];
    assert!(b.faults.is_empty() && b.mode == multicon_sdk::Mode::Auto, "loop b is not affected");

    let rows_a = Csv::read(&dir.path().join("a.csv"));
    assert_eq!(rows_a.rows.len(), TICKS, "one historian row per tick, fault or not");
    let (fy0, fy1, steps, auto, mode) = (
        rows_a.column("fy[0]"),
        rows_a.column("fy[1]"),
        rows_a.column("fsteps"),
        rows_a.column("w_auto"),
        rows_a.column("a.mode"),
    );
    for k in 0..TICKS {
        let before = k < FAULT_TICK;
        // Outputs are held at their last good values: the step count stops at FAULT_TICK and
        // y keeps gain * x, never NaN.
        assert_eq!(steps[k], if before { k as f64 + 1.0 } else { FAULT_TICK as f64 }, "fsteps at tick {k}");
        assert_eq!((fy0[k], fy1[k]), (3.0, 6.0), "fy at tick {k}");
        // The rest of the loop runs in manual from the faulty tick on.
        assert_eq!(auto[k], if before { 1.0 } else { 0.0 }, "w_auto at tick {k}");
        assert_eq!(mode[k], if before { 1.0 } else { 0.0 }, "a.mode at tick {k}");
    }
    let rows_b = Csv::read(&dir.path().join("b.csv"));
    assert_eq!(rows_b.column("osteps"), (1..=TICKS).map(|k| k as f64).collect::<Vec<_>>());
    assert!(rows_b.column("b.mode").iter().all(|&m| m == 1.0));
}

#[test]
fn an_error_from_step_puts_the_loop_in_manual_with_outputs_held() {
    check_fault(1, "probe error at tick 5");
}

#[test]
fn a_panic_in_a_plugin_is_caught_at_the_boundary() {
    check_fault(2, "panicked: probe panic at tick 5 at tests/probe/src/lib.rs:");
}

#[test]
fn a_nan_output_is_a_fault_and_never_reaches_the_pool() {
    check_fault(3, "output 'y' is NaN");
}
