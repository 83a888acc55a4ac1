//! `[[serial]]` sections: what a good one gives the system, and each mistake reported at its
//! place before anything runs (no port is opened to check a config).

use multicon::modbus::line::{self as serial, LineSettings};
use multicon::modbus::protocol::Table;
use multicon::pool::Writer;
use multicon::settings::serial::Resume;
use multicon_tests::{build, multicon_bin};
use std::time::Duration;

fn ms(n: u64) -> Duration {
    Duration::from_millis(n)
}

const LOOP: &str = r#"
[[instance]]
name = "pi"
plugin = "pid"
alias = { sp = "sp", y = "y", u = "u" }

[variables]
sp = 1.0

[[loop]]
name = "main"
period = "1s"
tasks = ["pi"]
"#;

/// GOOD's port, which no test opens.
const GOOD_PORT: &str = "/dev/does-not-exist";

fn line(path: &str, baud: u32, parity: &str, data_bits: i64, stop_bits: i64) -> LineSettings {
    LineSettings {
        path: path.into(),
        baud,
        parity: serial::parity(parity).unwrap(),
        data_bits: serial::data_bits(data_bits).unwrap(),
        stop_bits: serial::stop_bits(stop_bits).unwrap(),
    }
}

fn with_serial(serial: &str) -> String {
    format!("{LOOP}\n{serial}")
}

const GOOD: &str = r#"
[[serial]]
name = "rig"
port = "/dev/does-not-exist"
resume = "auto"
[[serial.input]]
var = "y"
register = 3
table = "holding"
raw = [800, 4000]
eng = [-50.0, 150.0]
initial = 20.0
[[serial.output]]
var = "u"
register = 7
raw = [0, 4095]
eng = [0.0, 100.0]
safe = 0.0
"#;

#[test]
fn a_device_gets_its_variables_loops_and_modbus_defaults() {
    let dir = tempfile::tempdir().unwrap();
    let system = build(&with_serial(GOOD), dir.path()).unwrap_or_else(|e| panic!("{e}"));
    let [device] = &system.serial[..] else { panic!("one device") };
    let line = line(GOOD_PORT, 19_200, "even", 8, 1);
    assert_eq!((&device.line, device.unit), (&line, 1), "Modbus RTU's defaults: 19200 8E1, unit 1");
    assert_eq!((device.timeout, device.reconnect, device.reconnect_max), (ms(100), ms(100), ms(5000)));
    assert_eq!((device.resume, device.resume_after, device.loops.as_slice()), (Resume::Auto, 3, &[0][..]));
    let y = system.pool.id("y").unwrap();
    assert_eq!(system.pool.get(y).writer, Writer::Driver { device: "rig".into() });
    assert_eq!(system.pool.data(y), [20.0]);
    assert_eq!((device.inputs[0].var, device.inputs[0].table, device.inputs[0].register), (y, Table::Holding, 3));
    assert_eq!(device.outputs[0].safe, Some(0.0));
    assert_eq!((device.outputs[0].limits.lo, device.outputs[0].limits.hi), (0.0, 100.0), "limits default to eng");
    for status in ["rig.alarm", "rig.fault"] {
        assert_eq!(system.pool.get(system.pool.id(status).unwrap()).writer, Writer::Host);
    }
}

#[test]
fn mistakes_are_reported_at_their_lines() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (GOOD.replace("resume = \"auto\"", "parity = \"mark\""), "parity must be \"none\", \"even\" or \"odd\""),
        (GOOD.replace("var = \"u\"", "var = \"nope\""), "serial output 'nope': no such variable"),
        (GOOD.replace("register = 7", "register = 70000"), "register must be 0-65535"),
        (GOOD.replace("raw = [800, 4000]", "raw = [800]"), "raw must be [lo, hi]"),
        (GOOD.replace("safe = 0.0", "safe = 120.0"), "safe value 120 is outside the limits"),
        (GOOD.replace("table = \"holding\"", "table = \"coil\""), "table must be \"input\" or \"holding\""),
        (GOOD.replace("var = \"y\"", "var = \"sp\""), "variable 'sp' has two writers: [variables] and I/O device rig"),
        (GOOD.replace("resume = \"auto\"", "timeout = \"0s\""), "timeout: duration '0s' must be positive"),
        (GOOD.replace("resume = \"auto\"", "baud = 0"), "baud must be 1-4000000, got 0"),
        (GOOD.replace("resume = \"auto\"", "data_bits = 5"), "data_bits must be 7 or 8, not 5"),
        (GOOD.replace("resume = \"auto\"", "stop_bits = 3"), "stop_bits must be 1 or 2, not 3"),
        (GOOD.replace("resume = \"auto\"", "slave = 248"), "slave must be 1-247, got 248"),
        (GOOD.replace("resume = \"auto\"", "slave = 0"), "slave must be 1-247, got 0"),
        (GOOD.replace("resume = \"auto\"", "reconnect = \"soon\""), "reconnect: unknown unit 'soon'"),
        (GOOD.replace("resume = \"auto\"", "reconnect_max = -1"), "reconnect_max: "),
        (GOOD.replace("resume = \"auto\"", "resume_after = 0"), "resume_after must be 1-1000000, got 0"),
        (GOOD.replace("resume = \"auto\"", "resume = \"never\""), "resume must be \"operator\" or \"auto\""),
    ];
    for (serial, message) in cases {
        let err = build(&with_serial(&serial), dir.path()).err().unwrap_or_else(|| panic!("accepted: {serial}"));
        assert!(err.to_string().contains(message), "expected {message:?} in\n{err}");
    }
    let unused = GOOD.replace("var = \"y\"", "var = \"t_room\"").replace("var = \"u\"", "var = \"sp\"");
    let err = build(&with_serial(&unused), dir.path()).err().expect("refused");
    assert!(err.to_string().contains("no loop uses serial device 'rig'"), "{err}");
}

#[test]
fn every_line_setting_and_timing_is_taken_from_the_config() {
    let dir = tempfile::tempdir().unwrap();
    let settings = r#"baud = 9600
parity = "odd"
data_bits = 7
stop_bits = 2
slave = 17
timeout = "150ms"
reconnect = 0.5
reconnect_max = "10s"
resume = "operator"
resume_after = 5"#;
    let system =
        build(&with_serial(&GOOD.replace("resume = \"auto\"", settings)), dir.path()).unwrap_or_else(|e| panic!("{e}"));
    let [device] = &system.serial[..] else { panic!("one device") };
    let line = line(GOOD_PORT, 9600, "odd", 7, 2);
    assert_eq!((&device.line, device.unit), (&line, 17));
    assert_eq!((device.timeout, device.reconnect, device.reconnect_max), (ms(150), ms(500), ms(10_000)));
    assert_eq!((device.resume, device.resume_after), (Resume::Operator, 5));
    assert_eq!(device.line.describe(), "/dev/does-not-exist at 9600 baud 7O2");
}

/// The bound docs/serial.md gives for GOOD's device (one 1-register read, one 1-register
/// write, at 19200 baud 8E1: 11 bits a character), in ms: each transaction waits the time-out
/// and then its longest reply (7 and 8 characters) plus 20 ms of latency; each of the two
/// failures adds a drain of at most a whole frame (256 characters plus the latency) or the
/// time-out, whichever is less.
fn worst_case_ms(timeout_ms: f64) -> f64 {
    let char_ms = 11.0 / 19_200.0 * 1e3;
    let reply = |chars: f64| timeout_ms + chars * char_ms + 20.0;
    reply(7.0) + reply(8.0) + 2.0 * (256.0 * char_ms + 20.0).min(timeout_ms)
}

#[test]
fn a_faulty_cycle_as_long_as_the_period_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let slow = GOOD.replace("resume = \"auto\"", "timeout = \"600ms\"");
    let err = build(&with_serial(&slow), dir.path()).err().expect("refused");
    let worst = worst_case_ms(600.0);
    let expected = format!(
        "a faulty read-write cycle of serial device 'rig' can take {worst:.0} ms (time-outs, replies and drains, \
         see docs/serial.md), {:.0} % of loop 'main''s period of 1s: during a fault ticks would be skipped",
        worst / 10.0
    );
    assert!(err.to_string().contains(&expected), "expected {expected:?} in\n{err}");
    assert!(err.to_string().contains("test.toml:"), "at its place: {err}");
}

#[test]
fn a_faulty_cycle_close_to_the_period_is_a_warning_from_check() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("close.toml");
    let close = GOOD.replace("resume = \"auto\"", "timeout = \"250ms\"");
    std::fs::write(&file, with_serial(&close)).unwrap();
    let out =
        std::process::Command::new(multicon_bin()).arg("check").arg(&file).env_remove("RUST_LOG").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "a warning, not an error: {stderr}");
    let worst = worst_case_ms(250.0);
    assert!((750.0..1000.0).contains(&worst), "the case is between 3/4 of the period and all of it: {worst}");
    let expected = format!("can take {worst:.0} ms");
    assert!(stderr.contains(&expected) && stderr.contains("little is left"), "expected {expected:?} in\n{stderr}");
    // At the default time-out, nothing to say.
    std::fs::write(&file, with_serial(GOOD)).unwrap();
    let out =
        std::process::Command::new(multicon_bin()).arg("check").arg(&file).env_remove("RUST_LOG").output().unwrap();
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("faulty read-write cycle"),
        "no warning at the default time-out"
    );
}
