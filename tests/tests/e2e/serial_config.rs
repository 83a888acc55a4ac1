//! `[[serial]]` sections: what a good one gives the system, and each mistake reported at its
//! place before anything runs (no port is opened to check a config).

use multicon::io::modbus::Table;
use multicon::io::settings::Resume;
use multicon::pool::Writer;
use multicon_tests::build;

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
    let even = multicon::io::serial::parity("even").unwrap();
    assert_eq!((device.line.baud, device.line.parity, device.unit), (19_200, even, 1));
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
    ];
    for (serial, message) in cases {
        let err = build(&with_serial(&serial), dir.path()).err().unwrap_or_else(|| panic!("accepted: {serial}"));
        assert!(err.to_string().contains(message), "expected {message:?} in\n{err}");
    }
    let unused = GOOD.replace("var = \"y\"", "var = \"t_room\"").replace("var = \"u\"", "var = \"sp\"");
    let err = build(&with_serial(&unused), dir.path()).err().expect("refused");
    assert!(err.to_string().contains("no loop uses serial device 'rig'"), "{err}");
}
