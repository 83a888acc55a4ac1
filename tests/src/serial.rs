//! Helpers for the serial I/O tests: the device emulator as a child process serving on a
//! pseudo-terminal it makes, fault commands to it, the host's config for it, and a historian
//! file read while the host is still writing it.

use crate::hosts::wait_until;
use crate::{Csv, multicon_bin};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::Duration;

/// How long a child gets to say it is ready.
pub const READY: Duration = Duration::from_secs(20);

/// `multicon emulate csth --pty <dir>/csth.tty` at `speed`, killed on drop.
pub struct Emulator {
    child: Child,
    stdin: ChildStdin,
    events: Receiver<String>,
    pub link: PathBuf,
}

/// Where the emulator links its pseudo-terminal in `dir` (the host's port).
pub fn link_in(dir: &Path) -> PathBuf {
    dir.join("csth.tty")
}

impl Emulator {
    /// Start it and wait until it serves.
    pub fn start(dir: &Path, speed: f64) -> Emulator {
        Emulator::start_with(dir, speed, &[])
    }

    /// Start it with more options (e.g. `--slave 17`) and wait until it serves.
    pub fn start_with(dir: &Path, speed: f64, options: &[&str]) -> Emulator {
        let link = link_in(dir);
        let err = std::fs::File::create(dir.join("emulator.stderr")).unwrap();
        let mut child = Command::new(multicon_bin())
            .args(["emulate", "csth", "--pty"])
            .arg(&link)
            .args(["--baud", "115200", "--parity", "none", "--speed", &speed.to_string()])
            .args(options)
            .env_remove("RUST_LOG")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(err)
            .spawn()
            .expect("start multicon emulate");
        let stdin = child.stdin.take().expect("piped");
        let stdout = child.stdout.take().expect("piped");
        let (send, events) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if send.send(line).is_err() {
                    break;
                }
            }
        });
        let mut emulator = Emulator { child, stdin, events, link };
        emulator.expect("ready", READY);
        emulator
    }

    /// Send a fault command and wait for the emulator to take it (`armed`, `unplugged`, ...).
    pub fn command(&mut self, line: &str, ack: &str) {
        writeln!(self.stdin, "{line}").expect("write to the emulator");
        self.stdin.flush().unwrap();
        self.expect(ack, Duration::from_secs(5));
    }

    /// Wait for an event line starting with `prefix`; the line.
    pub fn expect(&mut self, prefix: &str, timeout: Duration) -> String {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            match self.events.recv_timeout(left) {
                Ok(line) if line.starts_with(prefix) => return line,
                Ok(_) => {}
                Err(_) => panic!("the emulator did not say '{prefix}' within {timeout:?}"),
            }
        }
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// What varies between the tests' configs.
pub struct Setup<'a> {
    pub link: &'a Path,
    /// The emulator's speed-up: the loop's period is 8 s / speed.
    pub speed: f64,
    /// "auto" or "operator".
    pub resume: &'a str,
    /// The valve's safe value, if any.
    pub safe: Option<f64>,
    /// The valve's output limits (the engineering range is [0, 100]).
    pub limits: [f64; 2],
    /// A `[zenoh]` endpoint to listen on, for operator commands.
    pub zenoh: Option<&'a str>,
    /// Ticks to run.
    pub ticks: u32,
    /// Setpoint steps: (tick, degC); it starts at 35.
    pub steps: Vec<(u32, f64)>,
    /// The unit address the host asks.
    pub slave: u8,
    /// The host's time-out per request, in ms.
    pub timeout_ms: u32,
}

/// The tests' emulator speed-up: the thesis' 8 s periods take 0.5 s. A faulty cycle
/// (`TIMEOUT_MS` for the read and for the write, see docs/serial.md) then leaves more than
/// half of the period for the tasks and the scheduling jitter of a loaded machine.
pub const SPEED: f64 = 16.0;
/// The loop's period at [`SPEED`], in seconds.
pub const PERIOD: f64 = 8.0 / SPEED;
/// The host's time-out per request in the tests.
pub const TIMEOUT_MS: u32 = 100;

impl<'a> Setup<'a> {
    /// The loop at [`SPEED`], resuming by itself, the setpoint stepping 35 -> 37 degC at
    /// tick 10, the valve limited to its engineering range, unit 1.
    pub fn new(link: &'a Path, ticks: u32) -> Setup<'a> {
        Setup {
            link,
            speed: SPEED,
            resume: "auto",
            safe: None,
            limits: [0.0, 100.0],
            zenoh: None,
            ticks,
            steps: vec![(10, 37.0)],
            slave: 1,
            timeout_ms: TIMEOUT_MS,
        }
    }
}

/// Columns every test reads.
pub const COLUMNS: &str = r#"["sp", "y", "y_pred", "valve", "valve_applied", "flow", "main.mode", "main.overruns", "csth.alarm", "csth.fault"]"#;

/// configs/serial_csth.toml at another speed and port: the PI + Smith loop over the serial
/// line, with the setpoint steps, limits, unit and time-out of `s`.
pub fn config(s: &Setup) -> String {
    let period = 8.0 / s.speed;
    let ki = 0.019 * s.speed;
    let safe = s.safe.map(|v| format!("safe = {v}")).unwrap_or_default();
    let list = |values: Vec<String>| values.join(", ");
    let step_times = list(s.steps.iter().map(|(tick, _)| format!("{:?}", f64::from(*tick) * period)).collect());
    let step_values = list(s.steps.iter().map(|(_, v)| format!("{v:?}")).collect());
    let zenoh = s.zenoh.map(|at| format!("[zenoh]\nlisten = [\"{at}\"]\n")).unwrap_or_default();
    format!(
        r#"
[system]
name = "serial_test"

[run]
clock = "realtime"
duration = {duration}

{zenoh}

[[instance]]
name = "setpoint"
plugin = "signal"
params = {{ initial = 35.0, step_times = [{step_times}], step_values = [{step_values}] }}
alias = {{ y = "sp" }}

[[instance]]
name = "smith"
plugin = "smith"
params = {{ num = [0.0820777], den = [1.0, -0.8920031], delay = 1, kf = 0.0 }}
alias = {{ u = "valve_applied", y = "y", y_pred = "y_pred", residual = "residual" }}

[[instance]]
name = "pi"
plugin = "pid"
params = {{ kc = 3.0, ki = {ki}, kd = 0.0, structure = 0, u_min = -50.0, u_max = 50.0 }}
alias = {{ sp = "sp", y = "y_pred", u = "u_pi" }}

[[instance]]
name = "valve_bias"
plugin = "sum"
params = {{ ka = 1.0, kb = 0.0, bias = 50.0, lo = 0.0, hi = 100.0 }}
alias = {{ a = "u_pi", y = "valve" }}

[[loop]]
name = "main"
period = {period}
tasks = ["setpoint", "smith", "pi", "valve_bias"]

[[serial]]
name = "csth"
port = "{port}"
baud = 115200
parity = "none"
slave = {slave}
timeout = "{timeout}ms"
reconnect = "50ms"
reconnect_max = "400ms"
resume = "{resume}"
resume_after = 3

[[serial.input]]
var = "y"
register = 0
raw = [0, 4000]
eng = [0.0, 100.0]
initial = 35.0

[[serial.input]]
var = "flow"
register = 1
raw = [0, 4000]
eng = [0.0, 200.0]

[[serial.input]]
var = "valve_applied"
register = 2
raw = [0, 4000]
eng = [0.0, 100.0]
initial = 50.0

[[serial.output]]
var = "valve"
register = 0
raw = [0, 4000]
eng = [0.0, 100.0]
limits = [{lo:?}, {hi:?}]
{safe}

[[historian]]
file = "run.csv"
loop = "main"
variables = {COLUMNS}
"#,
        duration = f64::from(s.ticks) * period,
        slave = s.slave,
        timeout = s.timeout_ms,
        lo = s.limits[0],
        hi = s.limits[1],
        port = s.link.display(),
        resume = s.resume,
    )
}

/// The historian's complete rows so far (a row being written is left out).
pub fn rows_so_far(path: &Path) -> Option<Csv> {
    let text = std::fs::read_to_string(path).ok()?;
    let complete = &text[..text.rfind('\n')? + 1];
    complete.lines().nth(1)?;
    Some(Csv::parse(complete))
}

/// Wait until the host has written `rows` rows to `path`.
pub fn wait_for_rows(path: &Path, rows: usize, timeout: Duration) {
    wait_until(timeout, &format!("{rows} rows in {}", path.display()), || {
        rows_so_far(path).is_some_and(|csv| csv.rows.len() >= rows)
    });
}
