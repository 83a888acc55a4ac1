//! Faults on the serial line, injected by the emulator on command (real bytes on real
//! pseudo-terminals): a time-out, CRC errors, garbage (noise, noise before a reply, junk after
//! a reply's header, a cut reply), exception responses, another unit's address, and the device
//! unplugged, plugged back in, or missing at start-up. Each run checks the historian: one row
//! per tick through the fault, the inputs bad and the loop in manual with the valve held while
//! it lasts, the alarm and its code, and the return to auto once the device is healthy (or,
//! with `resume = "operator"`, only when the operator says so).

use multicon_tests::Csv;
use multicon_tests::hosts::{Host, endpoint, free_port, operator, text, wait_until};
use multicon_tests::serial::{Emulator, PERIOD, SPEED, Setup, config, link_in, rows_so_far, wait_for_rows};
use std::ops::Range;
use std::time::Duration;

const TICKS: u32 = 50;
/// The fault is injected once this many ticks ran (the setpoint stepped at tick 10, so the
/// valve is still moving: holding it is visible).
const FAULT_AT: usize = 20;
const COUNT: f64 = 100.0 / 4000.0;
const BAD: f64 = 2.0;
/// Good read cycles before the device is healthy again (`resume_after` in the config).
const RESUME_AFTER: usize = 3;

struct Run {
    csv: Csv,
    host_log: String,
}

/// Run the loop against the emulator, send `command` (acknowledged by `ack`) at tick
/// `FAULT_AT`, and return the historian once the host has finished.
fn run_with_fault(resume: &str, safe: Option<f64>, command: &str, ack: &str) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let mut emulator = Emulator::start(dir.path(), SPEED);
    let setup = Setup { resume, safe, ..Setup::new(&emulator.link, TICKS) };
    let mut host = Host::start(dir.path(), "host", &config(&setup));
    let file = dir.path().join("run.csv");
    wait_for_rows(&file, FAULT_AT, Duration::from_secs(30));
    emulator.command(command, ack);
    let status = host.wait(Duration::from_secs(60));
    assert!(status.success(), "the host survives the fault:\n{}", host.stderr());
    Run { csv: Csv::read(&file), host_log: host.stderr() }
}

/// The rows whose inputs were bad: one episode, from row `from` on.
fn bad_rows_from(csv: &Csv, log: &str, from: usize) -> Range<usize> {
    let quality = csv.column("y.quality");
    let first = quality.iter().position(|&q| q == BAD).expect("some rows with bad inputs");
    let len = quality[first..].iter().position(|&q| q != BAD).expect("the inputs come back");
    assert!(first >= from, "inputs bad only after the fault, from row {first}:\n{log}");
    assert!(quality[first + len..].iter().all(|&q| q == 0.0), "one episode: {quality:?}");
    for column in ["flow.quality", "valve_applied.quality"] {
        assert_eq!(csv.column(column), quality, "{column}: every input of the device goes bad together");
    }
    first..first + len
}

fn bad_rows(csv: &Csv, log: &str) -> Range<usize> {
    bad_rows_from(csv, log, FAULT_AT - 1)
}

/// One row per tick of `ticks` that ran, the faulty ones included: a fault costs no tick (a
/// tick a busy machine started a period late is skipped and counted as an overrun, fault or
/// none).
fn check_rows(csv: &Csv, ticks: u32) {
    let ran = multicon_tests::assert_real_time_ticks(csv, PERIOD, "main.overruns");
    assert!(ran.last().is_some_and(|&k| k < u64::from(ticks)), "ticks of the run's {ticks}: {ran:?}");
}

/// Through the bad rows: manual, the alarm and its code, the inputs at their last values.
fn check_faulted(csv: &Csv, bad: &Range<usize>, code: f64) {
    let (mode, alarm, fault, y) =
        (csv.column("main.mode"), csv.column("csth.alarm"), csv.column("csth.fault"), csv.column("y"));
    assert!(mode[..bad.start].iter().all(|&m| m == 1.0), "auto before the fault");
    assert!(alarm[..bad.start].iter().all(|&a| a == 0.0), "no alarm before the fault");
    for k in bad.clone() {
        assert_eq!((mode[k], alarm[k]), (0.0, 1.0), "row {k}: manual, alarm set");
        assert_eq!(y[k], y[bad.start - 1], "row {k}: a bad input keeps its last value");
    }
    assert_eq!(fault[bad.start], code, "the fault's code");
}

/// What every fault must show in the historian.
fn check_episode(run: &Run, code: f64) -> Range<usize> {
    check_rows(&run.csv, TICKS);
    let bad = bad_rows(&run.csv, &run.host_log);
    check_faulted(&run.csv, &bad, code);
    let valve = run.csv.column("valve");
    for k in bad.clone() {
        assert_eq!(valve[k], valve[bad.start - 1], "row {k}: the controller's valve is held");
    }
    bad
}

/// With resume = "auto": 3 good cycles after the inputs come back, alarm off and auto again.
fn check_resumed(csv: &Csv, bad: &Range<usize>) {
    let (mode, alarm, fault) = (csv.column("main.mode"), csv.column("csth.alarm"), csv.column("csth.fault"));
    let back = bad.end + RESUME_AFTER - 1;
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
    // Gone for 2 s; found again within the 400 ms longest back-off, and a tick later read.
    let t = run.csv.column("t");
    let gone = t[bad.end] - t[bad.start];
    assert!((2.0 - PERIOD..=2.0 + 0.4 + 2.0 * PERIOD).contains(&gone), "{} bad rows", bad.len());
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
    let setup = Setup { resume: "operator", zenoh: Some(&at), ..Setup::new(&emulator.link, ticks) };
    let mut host = Host::start(dir.path(), "host", &config(&setup));
    let file = dir.path().join("run.csv");
    wait_for_rows(&file, FAULT_AT, Duration::from_secs(30));
    emulator.command("crc 4", "armed crc 4");
    // Healthy again (alarm off), the loop still in manual: now the operator switches it.
    wait_until(Duration::from_secs(30), "8 healthy rows after the fault", || {
        rows_so_far(&file).is_some_and(|csv| healthy_rows_after_the_fault(&csv) >= 8)
    });
    operator_says(&["mode", "main", "auto", "--connect", &at]);
    let status = host.wait(Duration::from_secs(60));
    assert!(status.success(), "{}", host.stderr());

    let csv = Csv::read(&file);
    check_rows(&csv, ticks);
    let bad = bad_rows(&csv, &host.stderr());
    let resumed = check_operator_resumed(&csv, &bad);
    assert!(resumed >= bad.end + RESUME_AFTER - 1 + 8, "manual while healthy until told, auto from row {resumed}");
    assert!(host.stderr().contains("stay in manual until the operator switches them"), "{}", host.stderr());
    drop(emulator);
}

/// Rows with the alarm off since the inputs first went bad.
fn healthy_rows_after_the_fault(csv: &Csv) -> usize {
    let (alarm, quality) = (csv.column("csth.alarm"), csv.column("y.quality"));
    quality.iter().position(|&q| q == BAD).map_or(0, |first| alarm[first..].iter().filter(|&&a| a == 0.0).count())
}

/// Manual from the fault until the operator's auto, which came once the device was healthy;
/// the alarm off from then on. The row of the operator's auto.
fn check_operator_resumed(csv: &Csv, bad: &Range<usize>) -> usize {
    let (mode, alarm) = (csv.column("main.mode"), csv.column("csth.alarm"));
    let healthy = bad.end + RESUME_AFTER - 1;
    let resumed = mode[bad.start..].iter().position(|&m| m == 1.0).expect("the operator's auto") + bad.start;
    assert!(resumed >= healthy, "auto only once healthy, from row {resumed}");
    assert!(alarm[healthy..].iter().all(|&a| a == 0.0), "healthy from row {healthy}");
    assert!(mode[resumed..].iter().all(|&m| m == 1.0), "auto once told");
    resumed
}

/// An operator command that must succeed; its output.
fn operator_says(args: &[&str]) -> String {
    let out = operator(args);
    assert!(out.status.success(), "{}: {}", args.join(" "), text(&out.stderr));
    text(&out.stdout)
}

/// The time the bias of `valve_bias` is moved to during a fault: far enough from the
/// controller's valve (about 50 %) that a device given the live value would show it.
const OPERATOR_BIAS: f64 = 90.0;

/// A fault of a device that still hears the host (resume = "operator"): while it lasts, the
/// operator moves the pool's valve (the bias of the `sum` that makes it) and asks for auto,
/// which is refused; the device keeps getting the last good valve, or `safe`, until it is
/// healthy again; then the live valve, and auto when the operator asks.
/// `logged`: what the host's log says of the fault.
fn held_while_the_operator_moves_the_valve(fault: &str, code: f64, safe: Option<f64>, logged: &str) {
    let dir = tempfile::tempdir().unwrap();
    let mut emulator = Emulator::start(dir.path(), SPEED);
    let at = endpoint(free_port());
    let ticks = 60;
    let setup = Setup { resume: "operator", safe, zenoh: Some(&at), ..Setup::new(&emulator.link, ticks) };
    let mut host = Host::start(dir.path(), "host", &config(&setup));
    let file = dir.path().join("run.csv");
    wait_for_rows(&file, FAULT_AT, Duration::from_secs(30));
    emulator.command(&format!("{fault} 1000000"), &format!("armed {fault}"));
    let bad_since = |csv: &Csv| csv.column("y.quality").iter().position(|&q| q == BAD);
    wait_until(Duration::from_secs(20), "a row with bad inputs", || {
        rows_so_far(&file).is_some_and(|csv| bad_since(&csv).is_some())
    });
    let refused = operator(&["mode", "main", "auto", "--connect", &at]);
    assert!(!refused.status.success(), "auto while the inputs are bad must be refused");
    let why = format!("{}{}", text(&refused.stdout), text(&refused.stderr));
    assert!(
        why.contains("loop 'main' stays in manual: input '") && why.contains("is bad (written by I/O device csth)"),
        "{why}"
    );
    operator_says(&["set", "valve_bias.bias", &OPERATOR_BIAS.to_string(), "--connect", &at]);
    wait_until(Duration::from_secs(20), "two rows with the operator's valve", || {
        rows_so_far(&file).is_some_and(|csv| {
            let (valve, first) = (csv.column("valve"), bad_since(&csv).expect("bad rows"));
            valve[first..].iter().filter(|&&v| v > valve[first - 1] + 20.0).count() >= 2
        })
    });
    emulator.command("clear", "cleared");
    wait_until(Duration::from_secs(20), "2 healthy rows", || {
        rows_so_far(&file).is_some_and(|csv| healthy_rows_after_the_fault(&csv) >= 2)
    });
    operator_says(&["mode", "main", "auto", "--connect", &at]);
    let status = host.wait(Duration::from_secs(60));
    assert!(status.success(), "{}", host.stderr());
    let run = Run { csv: Csv::read(&file), host_log: host.stderr() };
    check_rows(&run.csv, ticks);
    let bad = bad_rows(&run.csv, &run.host_log);
    check_faulted(&run.csv, &bad, code);
    check_operator_resumed(&run.csv, &bad);
    check_device_held(&run.csv, &bad, safe, fault != "exception");
    assert!(run.host_log.contains(logged), "expected {logged:?} in\n{}", run.host_log);
    drop(emulator);
}

/// The device got the last good valve (or `safe`) while the pool's valve was the operator's:
/// read back by the first good reads (`during`: the writes during the fault were applied, as
/// all but exception replies apply them) and through the `resume_after` cycles; once healthy
/// the live valve.
fn check_device_held(csv: &Csv, bad: &Range<usize>, safe: Option<f64>, during: bool) {
    let (valve, applied) = (csv.column("valve"), csv.column("valve_applied"));
    let held = safe.unwrap_or(valve[bad.start - 1]);
    let moved = bad.clone().filter(|&k| valve[k] > valve[bad.start - 1] + 20.0).count();
    assert!(moved >= 2, "the pool's valve moved during the fault: {:?}", &valve[bad.clone()]);
    let healthy = bad.end + RESUME_AFTER - 1;
    let first = if during { bad.end } else { bad.end + 1 };
    for (k, read) in applied.iter().enumerate().take(healthy + 1).skip(first) {
        assert!((read - held).abs() <= COUNT, "row {k}: the device read back {read} for {held}");
    }
    let live = valve[healthy];
    assert!((live - held).abs() > 20.0, "the live valve {live} differs from the held {held}");
    assert!(
        (applied[healthy + 1] - live).abs() <= COUNT,
        "healthy: the live valve is written, read {}",
        applied[healthy + 1]
    );
}

#[test]
fn a_time_out_writes_the_safe_value_whatever_the_operator_does() {
    held_while_the_operator_moves_the_valve("timeout", 1.0, Some(20.0), "no reply within the time-out");
}

#[test]
fn bad_crcs_hold_the_device_at_its_last_good_valve_whatever_the_operator_does() {
    held_while_the_operator_moves_the_valve("crc", 2.0, None, "reply with a bad CRC");
}

#[test]
fn garbage_holds_the_device_at_its_last_good_valve_whatever_the_operator_does() {
    held_while_the_operator_moves_the_valve("garbage", 3.0, None, "malformed reply");
}

#[test]
fn exceptions_hold_the_device_at_its_last_good_valve_whatever_the_operator_does() {
    held_while_the_operator_moves_the_valve("exception", 4.0, None, "exception response, code 4");
}

#[test]
fn noise_before_a_valid_reply_is_a_malformed_reply() {
    held_while_the_operator_moves_the_valve("noise", 3.0, None, "malformed reply: starts with unit 0, expected 1");
}

#[test]
fn junk_after_a_valid_unit_and_function_is_a_malformed_reply() {
    // The junk's length byte announces more than comes: the reply of 11 bytes stops short.
    held_while_the_operator_moves_the_valve("junk", 3.0, None, "malformed reply: the reply stopped after 11 bytes");
}

#[test]
fn a_cut_reply_is_a_malformed_reply() {
    // Half of the 11 bytes of a 3-register reply.
    held_while_the_operator_moves_the_valve("cut", 3.0, None, "malformed reply: the reply stopped after 5 bytes");
}

#[test]
fn a_host_asking_another_unit_gets_no_reply() {
    let dir = tempfile::tempdir().unwrap();
    let emulator = Emulator::start_with(dir.path(), SPEED, &["--slave", "17"]);
    let ticks = 10;
    let mut host = Host::start(dir.path(), "host", &config(&Setup { slave: 1, ..Setup::new(&emulator.link, ticks) }));
    let status = host.wait(Duration::from_secs(60));
    assert!(status.success(), "{}", host.stderr());
    let csv = Csv::read(&dir.path().join("run.csv"));
    check_rows(&csv, ticks);
    for (column, expected) in [("y.quality", BAD), ("main.mode", 0.0), ("csth.alarm", 1.0), ("csth.fault", 1.0)] {
        assert!(csv.column(column).iter().all(|&v| v == expected), "{column}: {:?}", csv.column(column));
    }
    assert!(host.stderr().contains("no reply within the time-out"), "{}", host.stderr());
    drop(emulator);
}

/// Seconds since midnight of a log line's timestamp (`2026-12-13T08:10:04.123456Z ...`).
fn log_time(line: &str) -> Option<f64> {
    let clock = line.split_whitespace().next()?.split('T').nth(1)?.trim_end_matches('Z');
    let mut parts = clock.split(':').map(|p| p.parse::<f64>().ok());
    Some(parts.next()?? * 3600.0 + parts.next()?? * 60.0 + parts.next()??)
}

/// The times of the failed attempts to open the device's port, from the host's debug log.
fn open_attempts(log: &str) -> Vec<f64> {
    log.lines()
        .filter(|l| l.contains("serial device 'csth': port lost: cannot open") && l.contains("retrying in"))
        .filter_map(log_time)
        .collect()
}

#[test]
fn a_device_missing_at_start_up_faults_the_loop_from_row_0_until_it_appears() {
    let dir = tempfile::tempdir().unwrap();
    let link = link_in(dir.path());
    let ticks = 30;
    // -v: each failed attempt to open the port is a debug line.
    let mut host = Host::start_with(dir.path(), "host", &config(&Setup::new(&link, ticks)), &["-v"]);
    let file = dir.path().join("run.csv");
    let missing = 8;
    wait_for_rows(&file, missing, Duration::from_secs(30));
    let emulator = Emulator::start(dir.path(), SPEED);
    let status = host.wait(Duration::from_secs(60));
    assert!(status.success(), "{}", host.stderr());

    let csv = Csv::read(&file);
    check_rows(&csv, ticks);
    let bad = bad_rows_from(&csv, &host.stderr(), 0);
    assert_eq!(bad.start, 0, "bad from the first row");
    assert!(bad.end >= missing, "bad until the device appears: {bad:?}");
    let fault = csv.column("csth.fault");
    for k in bad.clone() {
        assert_eq!(fault[k], 5.0, "row {k}: port lost");
    }
    let (mode, alarm) = (csv.column("main.mode"), csv.column("csth.alarm"));
    for k in bad.clone() {
        assert_eq!((mode[k], alarm[k]), (0.0, 1.0), "row {k}: manual, alarm set");
    }
    check_resumed_without_history(&csv, &bad);

    // Back-off: 50 ms, doubled up to 400 ms (the config's reconnect and reconnect_max), each
    // attempt made at the first tick boundary or 20 ms idle slice after it is due.
    let attempts = open_attempts(&host.stderr());
    assert!(attempts.len() >= 6, "{attempts:?}\n{}", host.stderr());
    for (i, gap) in attempts.windows(2).map(|w| w[1] - w[0]).enumerate() {
        let wait = (0.05 * 2f64.powi(i as i32)).min(0.4);
        assert!(gap >= wait - 0.002 && gap <= wait + 0.1, "attempt {}: {gap:.3} s after the last, not {wait} s", i + 1);
    }
    drop(emulator);
}

/// resume = "auto" after a fault with no good rows before it: 3 good cycles, then auto.
fn check_resumed_without_history(csv: &Csv, bad: &Range<usize>) {
    let (mode, alarm) = (csv.column("main.mode"), csv.column("csth.alarm"));
    let back = bad.end + RESUME_AFTER - 1;
    assert!(alarm[bad.end..back].iter().all(|&a| a == 1.0), "good again, not yet healthy");
    assert!(mode[back..].iter().all(|&m| m == 1.0) && alarm[back..].iter().all(|&a| a == 0.0), "auto once healthy");
}
