//! Faults on the serial line, injected by the emulator on command (real bytes on real
//! pseudo-terminals): a time-out, CRC errors, garbage, exception responses, and the device
//! unplugged and plugged back in. Each run checks the historian: one row per tick through the
//! fault, the inputs bad and the loop in manual with the valve held while it lasts, the alarm
//! and its code, and the return to auto once the device is healthy (or, with
//! `resume = "operator"`, only when the operator says so).

use multicon_tests::Csv;
use multicon_tests::hosts::{Host, endpoint, free_port, operator, text, wait_until};
use multicon_tests::serial::{Emulator, Setup, config, rows_so_far, wait_for_rows};
use std::ops::Range;
use std::time::Duration;

const SPEED: f64 = 20.0;
const PERIOD: f64 = 8.0 / SPEED;
const TICKS: u32 = 50;
/// The fault is injected once this many ticks ran (the setpoint stepped at tick 10, so the
/// valve is still moving: holding it is visible).
const FAULT_AT: usize = 20;
const COUNT: f64 = 100.0 / 4000.0;
const BAD: f64 = 2.0;

struct Run {
    csv: Csv,
    host_log: String,
}

/// Run the loop against the emulator, send `command` (acknowledged by `ack`) at tick
/// `FAULT_AT`, and return the historian once the host has finished.
fn run_with_fault(resume: &str, safe: Option<f64>, command: &str, ack: &str) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let mut emulator = Emulator::start(dir.path(), SPEED);
    let setup = Setup { link: &emulator.link, speed: SPEED, resume, safe, zenoh: None, ticks: TICKS };
    let mut host = Host::start(dir.path(), "host", &config(&setup));
    let file = dir.path().join("run.csv");
    wait_for_rows(&file, FAULT_AT, Duration::from_secs(30));
    emulator.command(command, ack);
    let status = host.wait(Duration::from_secs(60));
    assert!(status.success(), "the host survives the fault:\n{}", host.stderr());
    Run { csv: Csv::read(&file), host_log: host.stderr() }
}

/// The rows whose inputs were bad: one episode, after the fault was injected.
fn bad_rows(csv: &Csv, log: &str) -> Range<usize> {
    let quality = csv.column("y.quality");
    let first = quality.iter().position(|&q| q == BAD).expect("some rows with bad inputs");
    let len = quality[first..].iter().position(|&q| q != BAD).expect("the inputs come back");
    assert!(first >= FAULT_AT - 1, "inputs bad only after the fault, from row {first}:\n{log}");
    assert!(quality[first + len..].iter().all(|&q| q == 0.0), "one episode: {quality:?}");
    for column in ["flow.quality", "valve_applied.quality"] {
        assert_eq!(csv.column(column), quality, "{column}: every input of the device goes bad together");
    }
    first..first + len
}

/// What every fault must show in the historian.
fn check_episode(run: &Run, code: f64) -> Range<usize> {
    let csv = &run.csv;
    assert_eq!(csv.rows.len(), TICKS as usize, "one row per tick, the faulty ones included");
    let t = csv.column("t");
    assert!(t.iter().enumerate().all(|(i, t)| (t - i as f64 * PERIOD).abs() < 1e-9), "no tick lost: {t:?}");
    let bad = bad_rows(csv, &run.host_log);
    let (mode, alarm, fault) = (csv.column("main.mode"), csv.column("csth.alarm"), csv.column("csth.fault"));
    let (valve, y) = (csv.column("valve"), csv.column("y"));
    assert!(mode[..bad.start].iter().all(|&m| m == 1.0), "auto before the fault");
    for k in bad.clone() {
        assert_eq!((mode[k], alarm[k]), (0.0, 1.0), "row {k}: manual, alarm set");
        assert_eq!(valve[k], valve[bad.start - 1], "row {k}: the valve is held at its last good value");
        assert_eq!(y[k], y[bad.start - 1], "row {k}: a bad input keeps its last value");
    }
    assert_eq!(fault[bad.start], code, "the fault's code");
    assert!(alarm[..bad.start].iter().all(|&a| a == 0.0), "no alarm before the fault");
    bad
}

/// With resume = "auto": 3 good cycles after the inputs come back, alarm off and auto again.
fn check_resumed(csv: &Csv, bad: &Range<usize>) {
    let (mode, alarm, fault) = (csv.column("main.mode"), csv.column("csth.alarm"), csv.column("csth.fault"));
    let back = bad.end + 2;
    for k in bad.end..back {
        assert_eq!((mode[k], alarm[k]), (0.0, 1.0), "row {k}: good again but not yet healthy");
    }
    for k in back..csv.rows.len() {
        assert_eq!((mode[k], alarm[k], fault[k]), (1.0, 0.0, 0.0), "row {k}: healthy and in auto");
    }
    // The held valve was on the device through the fault: it reads it back when it answers.
    let (valve, applied) = (csv.column("valve"), csv.column("valve_applied"));
    assert!((applied[bad.end] - valve[bad.start - 1]).abs() <= COUNT, "read back {}", applied[bad.end]);
}

#[test]
fn a_device_that_stops_answering_times_out() {
    let run = run_with_fault("auto", None, "timeout 4", "armed timeout 4");
    let bad = check_episode(&run, 1.0);
    check_resumed(&run.csv, &bad);
    assert!(run.host_log.contains("no reply within the time-out"), "{}", run.host_log);
}

#[test]
fn replies_with_a_bad_crc_are_refused() {
    let run = run_with_fault("auto", None, "crc 4", "armed crc 4");
    let bad = check_episode(&run, 2.0);
    check_resumed(&run.csv, &bad);
    assert!(run.host_log.contains("reply with a bad CRC"), "{}", run.host_log);
}

#[test]
fn garbage_on_the_line_is_no_reply() {
    let run = run_with_fault("auto", None, "garbage 4", "armed garbage 4");
    let bad = check_episode(&run, 3.0);
    check_resumed(&run.csv, &bad);
    assert!(run.host_log.contains("malformed reply"), "{}", run.host_log);
}

#[test]
fn exception_responses_fault_the_device() {
    let run = run_with_fault("auto", None, "exception 4", "armed exception 4");
    let bad = check_episode(&run, 4.0);
    check_resumed(&run.csv, &bad);
    assert!(run.host_log.contains("exception response, code 4"), "{}", run.host_log);
}

#[test]
fn an_unplugged_device_is_reopened_with_back_off_when_it_comes_back() {
    let run = run_with_fault("auto", None, "unplug 2", "unplugged");
    let bad = check_episode(&run, 5.0);
    check_resumed(&run.csv, &bad);
    // Gone for 2 s = 5 periods; found again within the 400 ms longest back-off.
    assert!((4..=8).contains(&bad.len()), "{} bad rows", bad.len());
    assert!(run.host_log.contains("port lost"), "{}", run.host_log);
    assert!(run.host_log.matches("serial device 'csth': opened").count() == 2, "{}", run.host_log);
}

#[test]
fn a_safe_value_is_written_while_the_device_is_faulted() {
    let run = run_with_fault("auto", Some(20.0), "crc 6", "armed crc 6");
    let bad = check_episode(&run, 2.0);
    let (applied, alarm) = (run.csv.column("valve_applied"), run.csv.column("csth.alarm"));
    // The first good reads after the fault see the safe value the driver wrote meanwhile.
    assert!((applied[bad.end] - 20.0).abs() <= COUNT, "read back {} during the alarm", applied[bad.end]);
    assert_eq!(alarm[bad.end], 1.0);
    let last = run.csv.rows.len() - 1;
    assert!((applied[last] - 20.0).abs() > 5.0, "healthy again, the controller's valve is written");
}

#[test]
fn with_resume_operator_the_loop_waits_in_manual_until_told() {
    let dir = tempfile::tempdir().unwrap();
    let mut emulator = Emulator::start(dir.path(), SPEED);
    let at = endpoint(free_port());
    let ticks = 70;
    let setup = Setup { link: &emulator.link, speed: SPEED, resume: "operator", safe: None, zenoh: Some(&at), ticks };
    let mut host = Host::start(dir.path(), "host", &config(&setup));
    let file = dir.path().join("run.csv");
    wait_for_rows(&file, FAULT_AT, Duration::from_secs(30));
    emulator.command("crc 4", "armed crc 4");
    // Healthy again (alarm off), the loop still in manual: now the operator switches it.
    let healthy_rows = |csv: &Csv| {
        let (alarm, quality) = (csv.column("csth.alarm"), csv.column("y.quality"));
        quality
            .iter()
            .position(|&q| q == BAD)
            .is_some_and(|first| alarm[first..].iter().filter(|&&a| a == 0.0).count() >= 8)
    };
    wait_until(Duration::from_secs(30), "8 healthy rows after the fault", || {
        rows_so_far(&file).is_some_and(|csv| healthy_rows(&csv))
    });
    let out = operator(&["mode", "main", "auto", "--connect", &at]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let status = host.wait(Duration::from_secs(60));
    assert!(status.success(), "{}", host.stderr());

    let csv = Csv::read(&file);
    assert_eq!(csv.rows.len(), ticks as usize);
    let bad = bad_rows(&csv, &host.stderr());
    let (mode, alarm) = (csv.column("main.mode"), csv.column("csth.alarm"));
    let healthy = bad.end + 2;
    let resumed = mode[healthy..].iter().position(|&m| m == 1.0).expect("the operator's auto") + healthy;
    assert!(resumed >= healthy + 8, "manual while healthy until told, auto from row {resumed}");
    assert!(alarm[healthy..].iter().all(|&a| a == 0.0));
    assert!(mode[resumed..].iter().all(|&m| m == 1.0), "auto once told");
    assert!(host.stderr().contains("stay in manual until the operator switches them"), "{}", host.stderr());
    drop(emulator);
}
