//! The commissioning side of the `autotune` ACT (plugins/autotune, docs/autotune.md): start an
//! experiment, watch it, and apply what it proposes to a `pid` as one atomic set, only when
//! confirmed.
//!
//! - On a running host over Zenoh: `multicon autotune start|status|confirm|abort TUNE`.
//! - In a run of its own: `multicon run CONFIG --confirm-tuning TUNE=PID` applies each proposal
//!   of instance TUNE to instance PID as it is made (the flag is the confirmation, given in
//!   advance); without it proposals are only logged.
//!
//! Both paths build the set with [`confirmation`], so they apply the same three changes.

use crate::engine::{Driver, Engine};
use crate::net::operator::{Client, Target};
use crate::net::protocol::{Assignment, Command, HostInfo};
use crate::net::wire;
use crate::plan::ParamChange;
use clap::{Subcommand, ValueEnum};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// The ACT's `state` output's values (plugins/autotune).
pub const STATE_NAMES: [&str; 7] = ["idle", "quiet phase", "relay", "step", "proposed", "aborted", "no result"];
/// `state` once gains are proposed.
pub const PROPOSED: f64 = 4.0;

/// What an `autotune` instance reports: its state and results, read from its outputs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Report {
    pub state: f64,
    pub ku: f64,
    pub pu: f64,
    pub amplitude: f64,
    pub hysteresis: f64,
    pub noise: f64,
    pub gain: f64,
    pub time_constant: f64,
    pub dead_time: f64,
    pub kc: f64,
    pub ki: f64,
    pub kd: f64,
}

/// The outputs a report is read from, `TUNE.<port>`, in [`Report`]'s order.
const OUTPUTS: [&str; 12] = [
    "state",
    "ku",
    "pu",
    "amplitude",
    "hysteresis_used",
    "noise",
    "gain",
    "time_constant",
    "dead_time",
    "kc",
    "ki",
    "kd",
];

impl Report {
    /// From `value(name)` of each output variable `TUNE.<port>` (their default names).
    pub fn read(tune: &str, value: impl Fn(&str) -> Option<f64>) -> Result<Report, String> {
        let mut v = [0.0; 12];
        for (slot, port) in v.iter_mut().zip(OUTPUTS) {
            let name = format!("{tune}.{port}");
            *slot = value(&name).ok_or_else(|| {
                format!("no value for {name}: is '{tune}' an autotune instance with its outputs unaliased?")
            })?;
        }
        let [state, ku, pu, amplitude, hysteresis, noise, gain, time_constant, dead_time, kc, ki, kd] = v;
        Ok(Report { state, ku, pu, amplitude, hysteresis, noise, gain, time_constant, dead_time, kc, ki, kd })
    }

    pub fn state_name(&self) -> &'static str {
        STATE_NAMES.get(self.state as usize).copied().unwrap_or("unknown")
    }

    /// What it found, for people.
    pub fn describe(&self, tune: &str) -> String {
        let mut out = format!("{tune}: {}", self.state_name());
        if self.ku > 0.0 {
            out += &format!(
                "; relay: Ku = {:.6}, Pu = {:.4} s (a = {:.6}, hysteresis {:.6}, noise sigma {:.6})",
                self.ku, self.pu, self.amplitude, self.hysteresis, self.noise
            );
        }
        if self.time_constant > 0.0 {
            out += &format!(
                "; FOPDT: K = {:.6}, tau = {:.4} s, theta = {:.4} s",
                self.gain, self.time_constant, self.dead_time
            );
        }
        if self.state == PROPOSED {
            out += &format!("; proposed kc = {:.6}, ki = {:.6}, kd = {:.6}", self.kc, self.ki, self.kd);
        }
        out
    }
}

/// The one atomic set that applies a proposal to instance `pid`; refused unless gains are
/// proposed.
pub fn confirmation(report: &Report, tune: &str, pid: &str) -> Result<Vec<ParamChange>, String> {
    if report.state != PROPOSED {
        return Err(format!("{tune} proposes nothing (it is {})", report.state_name()));
    }
    let change = |param: &str, v: f64| ParamChange { instance: pid.into(), param: param.into(), data: vec![v] };
    Ok(vec![change("kc", report.kc), change("ki", report.ki), change("kd", report.kd)])
}

/// `multicon run --confirm-tuning TUNE=PID`: each new proposal of TUNE is applied to PID at
/// the tick boundary after it is made, and logged.
pub struct ConfirmEach {
    pairs: Vec<(String, String)>,
    /// The state each TUNE was in after the last tick.
    last_state: Vec<f64>,
}

impl ConfirmEach {
    /// `TUNE=PID` pairs, checked against the engine's variables.
    pub fn new(pairs: &[String], engine: &Engine) -> Result<ConfirmEach, String> {
        let mut parsed = Vec::new();
        for p in pairs {
            let (tune, pid) = p.split_once('=').ok_or_else(|| {
                format!("--confirm-tuning takes TUNE=PID (an autotune and a pid instance), got '{p}'")
            })?;
            Report::read(tune, |name| engine.pool.id(name).map(|id| engine.pool.data(id)[0]))?;
            parsed.push((tune.to_string(), pid.to_string()));
        }
        Ok(ConfirmEach { last_state: vec![0.0; parsed.len()], pairs: parsed })
    }
}

impl Driver for ConfirmEach {
    fn before_tick(&mut self, _engine: &mut Engine, _loop_index: usize, _time: f64) {}

    fn after_tick(&mut self, engine: &mut Engine, _loop_index: usize, time: f64) {
        for (i, (tune, pid)) in self.pairs.iter().enumerate() {
            let value = |name: &str| engine.pool.id(name).map(|id| engine.pool.data(id)[0]);
            let Ok(report) = Report::read(tune, value) else { continue };
            let new = report.state == PROPOSED && self.last_state[i] != PROPOSED;
            self.last_state[i] = report.state;
            if !new {
                continue;
            }
            let changes = confirmation(&report, tune, pid).expect("proposed");
            match engine.set_params(&changes) {
                Ok(()) => tracing::info!(
                    "autotune at t = {time} s: confirmed (--confirm-tuning): set {pid}.kc = {}, {pid}.ki = {}, {pid}.kd = {}",
                    report.kc,
                    report.ki,
                    report.kd
                ),
                Err(e) => tracing::error!("autotune at t = {time} s: {pid} refused {tune}'s proposal: {e}"),
            }
        }
    }
}

#[derive(Subcommand, Debug)]
pub enum AutotuneCommand {
    /// Start an experiment on a running host: the ACT's settings (SETTING VALUE pairs, e.g.
    /// relay_amplitude 5 band 3) and `run` go as one set.
    Start {
        /// The autotune instance.
        tune: String,
        #[arg(long, value_enum, default_value = "relay")]
        experiment: Experiment,
        #[arg(num_args = 0.., allow_negative_numbers = true, value_names = ["SETTING", "VALUE"])]
        settings: Vec<String>,
        /// Wait until it ends, printing its state (up to this long, e.g. 30m).
        #[arg(long, value_parser = crate::duration::parse_duration)]
        wait: Option<Duration>,
        #[command(flatten)]
        target: Target,
    },
    /// What the experiment is doing, or what it found and proposes.
    Status {
        tune: String,
        #[command(flatten)]
        target: Target,
    },
    /// Apply the proposed gains to PID as one atomic set of its kc, ki and kd.
    Confirm {
        tune: String,
        /// The pid instance to retune.
        #[arg(long)]
        pid: String,
        #[command(flatten)]
        target: Target,
    },
    /// Stop a running experiment: the output goes back to where it was.
    Abort {
        tune: String,
        #[command(flatten)]
        target: Target,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Experiment {
    Relay,
    Step,
}

pub fn run(command: AutotuneCommand) -> ExitCode {
    match execute(command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(1)
        }
    }
}

/// The host that runs instance `tune`.
fn host_of(client: &Client, tune: &str) -> Result<HostInfo, String> {
    client.owner("instance", &[tune], |h, name| h.instances.iter().any(|i| i == name))
}

/// The instance's report, read with a `get` of its outputs.
fn remote_report(client: &Client, host: &HostInfo, tune: &str) -> Result<Report, String> {
    let prefix = &client.target().prefix;
    let values = client.values(&format!("{prefix}/{}/{tune}.$*", host.system))?;
    report_from_values(tune, prefix, &host.system, &values)
}

fn set(client: &Client, host: &HostInfo, changes: Vec<Assignment>) -> Result<String, String> {
    Ok(client.ask(host, Command::Set { changes })?.message.unwrap_or_default())
}

fn execute(command: AutotuneCommand) -> Result<(), String> {
    match command {
        AutotuneCommand::Start { tune, experiment, settings, wait, target } => {
            if !settings.len().is_multiple_of(2) {
                return Err("settings go in SETTING VALUE pairs".into());
            }
            let client = Client::connect(&target)?;
            let host = host_of(&client, &tune)?;
            let mut changes: Vec<Assignment> = settings
                .chunks(2)
                .map(|p| Assignment { param: format!("{tune}.{}", p[0]), value: p[1].clone() })
                .collect();
            let code = match experiment {
                Experiment::Relay => "1",
                Experiment::Step => "2",
            };
            changes.push(Assignment { param: format!("{tune}.run"), value: code.into() });
            println!("{}", set(&client, &host, changes)?);
            if let Some(limit) = wait {
                let start = Instant::now();
                let mut last = String::new();
                loop {
                    std::thread::sleep(Duration::from_millis(500));
                    let report = remote_report(&client, &host, &tune)?;
                    let line = report.describe(&tune);
                    if line != last {
                        println!("{line}");
                        last = line;
                    }
                    if report.state >= PROPOSED {
                        break;
                    }
                    if start.elapsed() > limit {
                        return Err(format!("{tune} still running after {limit:?}"));
                    }
                }
            }
            Ok(())
        }
        AutotuneCommand::Status { tune, target } => {
            let client = Client::connect(&target)?;
            let host = host_of(&client, &tune)?;
            println!("{}", remote_report(&client, &host, &tune)?.describe(&tune));
            Ok(())
        }
        AutotuneCommand::Confirm { tune, pid, target } => {
            let client = Client::connect(&target)?;
            let host = host_of(&client, &tune)?;
            let report = remote_report(&client, &host, &tune)?;
            let changes = confirmation(&report, &tune, &pid)?
                .into_iter()
                .map(|c| Assignment { param: format!("{}.{}", c.instance, c.param), value: format!("{:?}", c.data[0]) })
                .collect();
            println!("{}", report.describe(&tune));
            println!("{}", set(&client, &host, changes)?);
            Ok(())
        }
        AutotuneCommand::Abort { tune, target } => {
            let client = Client::connect(&target)?;
            let host = host_of(&client, &tune)?;
            set(&client, &host, vec![Assignment { param: format!("{tune}.run"), value: "0".into() }])?;
            println!("{tune}: stopped; the output is back where it was");
            Ok(())
        }
    }
}

/// The report of `tune` from the values a `get` returned.
fn report_from_values(
    tune: &str,
    prefix: &str,
    system: &str,
    values: &std::collections::BTreeMap<String, wire::WireValue>,
) -> Result<Report, String> {
    Report::read(tune, |name| values.get(&format!("{prefix}/{system}/{name}")).and_then(|v| v.data.first().copied()))
}
