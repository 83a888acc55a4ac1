//! The PI + Smith loop closed over a serial line: `multicon emulate csth` on a pseudo-terminal
//! pair, `multicon run` reading and writing its registers each tick, in real time (16 times the
//! thesis' pace, so 8 s periods take 0.5 s).

use multicon_tests::Csv;
use multicon_tests::hosts::Host;
use multicon_tests::serial::{Emulator, PERIOD, SPEED, Setup, config};
use std::time::Duration;

const TICKS: usize = 60;
/// One count of a 0-4000 register over 0-100.
const COUNT: f64 = 100.0 / 4000.0;

/// Run `setup`'s config against `emulator` to its end; the historian.
fn run(dir: &std::path::Path, setup: &Setup) -> Csv {
    let mut host = Host::start(dir, "host", &config(setup));
    let status = host.wait(Duration::from_secs(90));
    assert!(status.success(), "{}\n{}", host.stdout(), host.stderr());
    assert!(host.stderr().contains("serial device 'csth': opened"), "{}", host.stderr());
    let csv = Csv::read(&dir.join("run.csv"));
    // One row per tick that ran (a tick a busy machine started a period late is skipped, and
    // counted as an overrun).
    let ran = multicon_tests::assert_real_time_ticks(&csv, PERIOD, "main.overruns");
    assert!(ran.last().is_some_and(|&k| k < u64::from(setup.ticks)), "{ran:?}");
    for column in ["y.quality", "valve_applied.quality", "flow.quality", "csth.alarm", "csth.fault"] {
        assert!(csv.column(column).iter().all(|&v| v == 0.0), "{column} stays 0 on a healthy line");
    }
    assert!(csv.column("main.mode").iter().all(|&m| m == 1.0), "the loop stays in auto");
    csv
}

#[test]
fn the_loop_tracks_a_setpoint_through_the_emulated_heater() {
    let dir = tempfile::tempdir().unwrap();
    let emulator = Emulator::start(dir.path(), SPEED);
    let csv = run(dir.path(), &Setup::new(&emulator.link, TICKS as u32));
    // Quality columns follow the device's inputs, and only theirs.
    let expected = [
        "t",
        "sp",
        "y",
        "y.quality",
        "y_pred",
        "valve",
        "valve_applied",
        "valve_applied.quality",
        "flow",
        "flow.quality",
        "main.mode",
        "main.overruns",
        "csth.alarm",
        "csth.fault",
    ];
    assert_eq!(csv.header, expected);

    let (y, valve, applied, flow) =
        (csv.column("y"), csv.column("valve"), csv.column("valve_applied"), csv.column("flow"));
    // At rest at the nominal point, read through the register's 0.025 degC counts.
    assert!((y[0] - 35.0).abs() <= COUNT, "y(0) = {}", y[0]);
    assert!(flow.iter().all(|f| (f - 50.0).abs() <= 2.0 * COUNT), "the inlet flow stays nominal: {flow:?}");
    // The valve the device reads back is the one written after the previous tick.
    for k in 1..csv.rows.len() {
        assert!(
            (applied[k] - valve[k - 1]).abs() <= COUNT,
            "tick {k}: read back {} after writing {}",
            applied[k],
            valve[k - 1]
        );
    }
    // The setpoint steps to 37 degC at tick 10; 50 periods later the heater is nearly there
    // (the thesis' PI tuning has a slow integral tail), and the valve near the steady state
    // 50 + 2 / 0.76 %.
    let last = csv.rows.len() - 1;
    assert!((y[last] - 37.0).abs() < 0.15, "y = {} at the end:\n{y:?}", y[last]);
    assert!((valve[last] - (50.0 + 2.0 / 0.76)).abs() < 0.3, "valve = {}", valve[last]);
    assert!(y[..10].iter().all(|&v| (v - 35.0).abs() <= 2.0 * COUNT), "nothing moves before the step");
    drop(emulator);
}

#[test]
fn output_limits_narrower_than_the_range_bound_what_the_device_gets() {
    let dir = tempfile::tempdir().unwrap();
    let emulator = Emulator::start(dir.path(), SPEED);
    // Steps far up then far down saturate the controller at both ends of its 0-100 % range.
    let (lo, hi) = (10.0, 60.0);
    let setup = Setup { limits: [lo, hi], steps: vec![(5, 60.0), (20, 0.0)], ..Setup::new(&emulator.link, 35) };
    let csv = run(dir.path(), &setup);
    let (valve, applied) = (csv.column("valve"), csv.column("valve_applied"));
    assert!(valve.iter().any(|&v| v > hi + 20.0), "the controller goes above the limits: {valve:?}");
    assert!(valve.iter().any(|&v| v < lo - 5.0), "and below them: {valve:?}");
    // What the device held over each period is the previous tick's valve, limited.
    for k in 1..csv.rows.len() {
        let expected = valve[k - 1].clamp(lo, hi);
        assert!(
            (applied[k] - expected).abs() <= COUNT,
            "tick {k}: the device read back {} after the controller's {}",
            applied[k],
            valve[k - 1]
        );
    }
    drop(emulator);
}

#[test]
fn host_and_emulator_agree_on_another_unit_address() {
    let dir = tempfile::tempdir().unwrap();
    let emulator = Emulator::start_with(dir.path(), SPEED, &["--slave", "17"]);
    let csv = run(dir.path(), &Setup { slave: 17, ..Setup::new(&emulator.link, 12) });
    assert!(csv.column("y")[..10].iter().all(|&y| (y - 35.0).abs() <= 2.0 * COUNT), "the heater, read from unit 17");
    drop(emulator);
}
