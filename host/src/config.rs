//! The TOML config as written, with the place of every value kept for error messages.
//!
//! ```toml
//! [system]
//! name = "demo"                 # names the run (and, later, its Zenoh key space)
//! plugin_path = ["../plugins"]  # searched first, relative to this file
//!
//! [run]
//! clock = "sim"                 # or "realtime"
//! duration = "600s"
//!
//! [[instance]]
//! name = "plant"
//! plugin = "tf"
//! params = { num = [0.0, 0.5], den = [1.0, -0.8], delay = 2 }
//! alias = { u = { var = "u", delay = 1 }, y = "y" }
//!
//! [[loop]]
//! name = "main"
//! period = "1s"
//! tasks = ["plant", "pid"]
//!
//! [variables]                   # variables nothing writes: their initial values
//! sp = 1.0                      # or { value = 1.0, unit = "degC", description = "...", remote = true }
//!
//! [[historian]]
//! file = "run.csv"
//! loop = "main"
//! variables = ["sp", "y", "u"]
//!
//! [[summary]]                   # printed with the run's report (see `summary`)
//! label = "setpoint tracking"
//! difference = ["y", "sp"]
//!
//! [rerun]                       # stream to Rerun (all optional; none: nothing is logged)
//! save = "run.rrd"              # and/or spawn = true, connect = "rerun+http://127.0.0.1:9876/proxy"
//!
//! [zenoh]                       # share the pool over Zenoh (docs/zenoh.md); absent: no network
//! listen = ["tcp/127.0.0.1:7447"]
//!
//! [[serial]]                    # a Modbus RTU device (docs/serial.md); absent: no serial I/O
//! name = "csth"
//! port = "/dev/ttyUSB0"
//! baud = 115200
//! [[serial.input]]
//! var = "y"
//! register = 0
//! raw = [0, 4095]
//! eng = [0.0, 100.0]
//! ```
//!
//! Structure (unknown keys, wrong TOML types) is checked here by serde; meaning (does the plugin
//! exist, do the shapes agree) is checked when the system is built (`wiring`).

use crate::diag::{Diagnostics, Source};
use serde::Deserialize;
use std::collections::BTreeMap;
use toml::Spanned;

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Config {
    #[serde(default)]
    pub system: SystemSection,
    #[serde(default)]
    pub run: RunSection,
    #[serde(default, rename = "instance")]
    pub instances: Vec<InstanceSection>,
    #[serde(default, rename = "loop")]
    pub loops: Vec<LoopSection>,
    #[serde(default)]
    pub variables: BTreeMap<Spanned<String>, Spanned<toml::Value>>,
    #[serde(default, rename = "historian")]
    pub historians: Vec<HistorianSection>,
    #[serde(default)]
    pub rerun: RerunSection,
    #[serde(default)]
    pub zenoh: Option<ZenohSection>,
    /// Process I/O devices on serial lines (`[[serial]]`, see `io` and docs/serial.md).
    #[serde(default)]
    pub serial: Vec<SerialSection>,
    /// Changes the run makes by itself at given times (`[[schedule]]`, see `schedule`).
    #[serde(default)]
    pub schedule: Vec<ScheduleSection>,
    /// What the run's report says about its signals (`[[summary]]`, see `summary`).
    #[serde(default)]
    pub summary: Vec<SummarySection>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SystemSection {
    pub name: Option<Spanned<String>>,
    #[serde(default)]
    pub plugin_path: Vec<Spanned<String>>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// "sim" or "realtime".
    pub clock: Option<Spanned<String>>,
    /// How long to run: a duration string or seconds.
    pub duration: Option<Spanned<toml::Value>>,
    /// Real time only: run the control thread under SCHED_FIFO at this priority (1-99).
    pub priority: Option<Spanned<i64>>,
    /// Real time only: run the control thread on this CPU only (numbered as `taskset -c` does).
    pub cpu: Option<Spanned<i64>>,
    /// Real time only: lock the process's memory into RAM (mlockall).
    pub lock_memory: Option<Spanned<bool>>,
    /// Real time only: hold the CPUs' wake-up latency at most this many µs (0: no idle states).
    pub cpu_dma_latency_us: Option<Spanned<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InstanceSection {
    pub name: Spanned<String>,
    pub plugin: Spanned<String>,
    #[serde(default)]
    pub params: BTreeMap<Spanned<String>, Spanned<toml::Value>>,
    /// Port name → variable name, or `{ var = "name", delay = 1 }`.
    #[serde(default)]
    pub alias: BTreeMap<Spanned<String>, Spanned<toml::Value>>,
    /// Port name → unit, for a generic plugin whose ports name none (a `tf` standing for a
    /// plant: `units = { u = "%", y = "degC" }`); see `units`.
    #[serde(default)]
    pub units: BTreeMap<Spanned<String>, Spanned<String>>,
    /// Run the instance in a child process of its own (`multicon worker`): a crash or a hang of
    /// its plugin costs it a restart, not the host its life.
    #[serde(default)]
    pub isolate: Option<Spanned<bool>>,
    /// An isolated instance's deadline per call: a duration string or seconds (default: its
    /// loop's period, at least 10 ms).
    #[serde(default)]
    pub deadline: Option<Spanned<toml::Value>>,
    /// An isolated instance's state is kept every this many steps (default 1: every step), so
    /// a restart goes on from there.
    #[serde(default)]
    pub checkpoint: Option<Spanned<i64>>,
    /// An isolated instance's restarts: `{ first = "10ms", max = "5s" }`, the wait after a
    /// death, doubling while it keeps dying up to `max`.
    #[serde(default)]
    pub backoff: Option<Spanned<toml::Value>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopSection {
    pub name: Spanned<String>,
    /// A duration string or seconds.
    pub period: Spanned<toml::Value>,
    pub tasks: Spanned<Vec<Spanned<String>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HistorianSection {
    pub file: Spanned<String>,
    #[serde(rename = "loop")]
    pub loop_name: Spanned<String>,
    /// Empty: every variable in the pool.
    #[serde(default)]
    pub variables: Vec<Spanned<String>>,
}

/// One `[[schedule]]` entry: at run time `at`, set parameters (`"instance.param" = value`) and
/// switch loops' modes (`loop = "auto" | "manual"`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleSection {
    pub at: Spanned<toml::Value>,
    #[serde(default)]
    pub set: BTreeMap<Spanned<String>, Spanned<toml::Value>>,
    #[serde(default)]
    pub mode: BTreeMap<Spanned<String>, Spanned<String>>,
}

/// One `[[summary]]` entry: a difference of two scalars (`difference = [a, b]`, optionally `lag`
/// ticks apart), a scalar itself (`signal = name`) or a variable's values (`value = name`), from
/// `from` on, sampled by `loop`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SummarySection {
    pub label: Spanned<String>,
    #[serde(rename = "loop")]
    pub loop_name: Option<Spanned<String>>,
    pub difference: Option<Spanned<Vec<Spanned<String>>>>,
    pub signal: Option<Spanned<String>>,
    pub lag: Option<Spanned<i64>>,
    pub value: Option<Spanned<String>>,
    pub from: Option<Spanned<toml::Value>>,
}

/// Streaming to Rerun (see `recorder`): any of `save`, `spawn`, `connect`; none logs nothing.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RerunSection {
    /// Write a recording to this .rrd file (relative to the working directory).
    pub save: Option<Spanned<String>>,
    /// Start a Rerun viewer (the `rerun` executable on PATH) and stream to it.
    pub spawn: Option<Spanned<bool>>,
    /// Stream to a running viewer, e.g. "rerun+http://127.0.0.1:9876/proxy".
    pub connect: Option<Spanned<String>>,
    /// At most this many frequency-response and pole-zero updates per transfer function and
    /// second of run time.
    pub tf_rate: Option<Spanned<f64>>,
    /// Points of each frequency response, log-spaced up to Nyquist.
    pub bode_points: Option<Spanned<i64>>,
    /// Decades below Nyquist the frequency responses cover.
    pub bode_decades: Option<Spanned<f64>>,
    /// Ticks the queue to the recorder thread holds.
    pub queue: Option<Spanned<i64>>,
    /// When the queue is full: "drop" the tick's sample (counted) or "wait" for room.
    /// Default: wait on simulated time (every tick recorded), drop in real time.
    pub when_full: Option<Spanned<String>>,
    /// Chunks per segment of the saved recording (`run.rrd`, `run.001.rrd`, ...): each
    /// segment's footer is held in memory until the segment ends.
    pub segment_chunks: Option<Spanned<i64>>,
    /// Time each task's step on ticks at least this far apart in run time (default "100ms").
    pub task_timing: Option<Spanned<String>>,
}

/// The data pool over Zenoh (see `net` and docs/zenoh.md). Only a config with this section
/// opens a Zenoh session, so a run without it touches no network.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ZenohSection {
    /// False: the section is ignored (no session).
    pub enabled: Option<Spanned<bool>>,
    /// "peer" (default), "client" or "router".
    pub mode: Option<Spanned<String>>,
    /// Endpoints to listen on, e.g. "tcp/127.0.0.1:7447" (default in peer and router mode).
    pub listen: Option<Spanned<Vec<Spanned<String>>>>,
    /// Endpoints to connect to.
    #[serde(default)]
    pub connect: Vec<Spanned<String>>,
    /// First chunk of every key (default "multicon").
    pub prefix: Option<Spanned<String>>,
    /// This process's name for operator commands (default: the system's name).
    pub host: Option<Spanned<String>>,
    /// A remote value older than this many periods is stale (default 3).
    pub stale_after: Option<Spanned<f64>>,
}

/// A Modbus RTU device on a serial line (see `io` and docs/serial.md): read before, written
/// after each tick of the loops that use its variables.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SerialSection {
    /// Names the device's status variables, `<name>.alarm` and `<name>.fault`.
    pub name: Spanned<String>,
    /// The serial device, e.g. "/dev/ttyUSB0" (relative to the working directory).
    pub port: Spanned<String>,
    /// Default 19200 (the Modbus serial-line default, as are even parity and 1 stop bit).
    pub baud: Option<Spanned<i64>>,
    /// "none", "even" (default) or "odd".
    pub parity: Option<Spanned<String>>,
    /// 7 or 8 (default).
    pub data_bits: Option<Spanned<i64>>,
    /// 1 (default) or 2.
    pub stop_bits: Option<Spanned<i64>>,
    /// The device's unit address, 1-247 (default 1).
    pub slave: Option<Spanned<i64>>,
    /// How long to wait for a reply (default "100ms").
    pub timeout: Option<Spanned<toml::Value>>,
    /// First wait before reopening a lost port (default "100ms"); doubled after each failure.
    pub reconnect: Option<Spanned<toml::Value>>,
    /// Longest wait between reopening attempts (default "5s").
    pub reconnect_max: Option<Spanned<toml::Value>>,
    /// After a fault: "operator" (default) leaves the loops in manual until told; "auto" returns
    /// them to auto once the device is healthy again.
    pub resume: Option<Spanned<String>>,
    /// Good read cycles in a row after which a faulted device is healthy again (default 3).
    pub resume_after: Option<Spanned<i64>>,
    #[serde(default, rename = "input")]
    pub inputs: Vec<SerialInputSection>,
    #[serde(default, rename = "output")]
    pub outputs: Vec<SerialOutputSection>,
}

/// A register read into a pool variable (which the device then writes).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SerialInputSection {
    pub var: Spanned<String>,
    pub register: Spanned<i64>,
    /// "input" (function 4, default) or "holding" (function 3).
    pub table: Option<Spanned<String>>,
    /// Raw counts [lo, hi], e.g. [0, 4095], mapped linearly to `eng`.
    pub raw: Spanned<Vec<f64>>,
    /// Engineering range [lo, hi], e.g. [0.0, 100.0].
    pub eng: Spanned<Vec<f64>>,
    /// Value before the first good read (default 0).
    pub initial: Option<Spanned<f64>>,
    pub unit: Option<Spanned<String>>,
}

/// A pool variable written to a holding register after each tick.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SerialOutputSection {
    pub var: Spanned<String>,
    pub register: Spanned<i64>,
    pub raw: Spanned<Vec<f64>>,
    pub eng: Spanned<Vec<f64>>,
    /// [lo, hi] in engineering units, applied before every write (default: the `eng` range).
    pub limits: Option<Spanned<Vec<f64>>>,
    /// Written while the device is faulted instead of the last good value.
    pub safe: Option<Spanned<f64>>,
}

/// Parse a config's text; a syntax or structure error points at its place.
pub fn parse(source: &Source) -> Result<Config, Diagnostics> {
    toml::from_str(&source.text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        Diagnostics(vec![source.at(span, e.message().trim_end().to_string())])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_keys_are_refused_at_their_line() {
        let src = Source::new(
            "c.toml",
            "[system]\nname = \"x\"\n\n[[loop]]\nname = \"a\"\nperiod = 1\ntasks = []\nspeed = 3\n",
        );
        let err = parse(&src).unwrap_err();
        assert_eq!(err.0[0].line, 8, "{err}");
        assert!(err.0[0].message.contains("unknown field `speed`"), "{err}");
    }

    #[test]
    fn spans_survive_for_map_keys_and_values() {
        let src = Source::new("c.toml", "[[instance]]\nname = \"p\"\nplugin = \"tf\"\nparams = { num = [1.0] }\n");
        let cfg = parse(&src).unwrap();
        let (key, value) = cfg.instances[0].params.iter().next().unwrap();
        assert_eq!(src.line_column(key.span().start), (4, 12));
        assert_eq!(src.line_column(value.span().start).0, 4);
    }
}
