//! The operator's commands, client side (the successor of MULTICON's sys_poc): each opens a
//! Zenoh client session, finds the host(s) that answer, sends one request and prints the reply.
//!
//! Exit codes: 0 done; 1 the host refused the command (its reason is printed; nothing changed),
//! no host answered in time, or none could be reached.

use super::protocol::{Assignment, Command, HostInfo, PROTOCOL_VERSION, Reply, Request, VariableInfo};
use super::wire;
use crate::duration::parse_duration;
use crate::output::say;
use crate::settings::keys::{self, KeySpace};
use crate::settings::zenoh::{DEFAULT_ENDPOINT, SessionMode, check_endpoint, session_config};
use clap::{Args, Subcommand, ValueEnum};
use std::collections::BTreeMap;
use std::process::ExitCode;
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::query::{ConsolidationMode, QueryTarget};

#[derive(Subcommand, Debug)]
pub enum OperatorCommand {
    /// List the variables of running hosts: type, unit, writer, quality, description.
    Ls {
        #[command(flatten)]
        target: Target,
    },
    /// Read current values: KEY is a key expression (multicon/demo/y, multicon/demo/**) or a
    /// variable name of the --system (any system when not given).
    Get {
        key: String,
        #[command(flatten)]
        target: Target,
    },
    /// Print values as hosts publish them, until Ctrl-C (or --count values, or --for a while).
    Watch {
        keyexpr: String,
        /// Stop after this many values.
        #[arg(long)]
        count: Option<u64>,
        /// Stop after this long, e.g. 10s.
        #[arg(long = "for", value_parser = parse_duration, value_name = "DURATION")]
        duration: Option<Duration>,
        #[command(flatten)]
        target: Target,
    },
    /// Change parameters: INSTANCE.PARAM VALUE, repeated. All are applied at one tick boundary,
    /// or none (the host says why). VALUE is config syntax: 2.5, [1, 2], { num = [1], den = [1, -0.5] }.
    Set {
        #[arg(required = true, num_args = 2.., allow_negative_numbers = true, value_names = ["INSTANCE.PARAM", "VALUE"])]
        assignments: Vec<String>,
        #[command(flatten)]
        target: Target,
    },
    /// Switch a loop to auto or manual.
    Mode {
        #[arg(value_name = "LOOP")]
        loop_name: String,
        mode: ModeArg,
        #[command(flatten)]
        target: Target,
    },
    /// Hold every loop of a host between ticks.
    Pause {
        #[command(flatten)]
        target: Target,
    },
    /// Let a paused host run again.
    Resume {
        #[command(flatten)]
        target: Target,
    },
    /// End a host's run after the current tick; its historian files are closed complete.
    Quit {
        #[command(flatten)]
        target: Target,
    },
    /// Write a snapshot of a host's run now (`multicon run --resume FILE` continues from it).
    Snapshot {
        /// Where, on the host's machine (default: the host's snapshot file, `--snapshot`).
        #[arg(long, value_name = "PATH")]
        path: Option<String>,
        #[command(flatten)]
        target: Target,
    },
    /// Replace a running instance with its rebuilt plugin, at a tick boundary, without stopping
    /// its loop: the new instance takes over the old one's state. If the new plugin does not
    /// load, create or take the state, the old instance runs on and the host says why.
    Reload {
        instance: String,
        /// The rebuilt library, on the host's machine (default: the file the instance's plugin
        /// was loaded from).
        path: Option<String>,
        #[command(flatten)]
        target: Target,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ModeArg {
    Auto,
    Manual,
}

/// Which hosts to talk to, and how to reach them.
#[derive(Args, Debug, Clone)]
pub struct Target {
    /// A Zenoh endpoint of a host (or router) to connect to; repeat for several.
    #[arg(long, value_name = "ENDPOINT", default_value = DEFAULT_ENDPOINT)]
    pub connect: Vec<String>,
    /// The key prefix the hosts use.
    #[arg(long, default_value = keys::DEFAULT_PREFIX)]
    pub prefix: String,
    /// Only this system (default: any).
    #[arg(long)]
    pub system: Option<String>,
    /// Only this host (default: the one that answers; for mode and set, the one that runs the
    /// loop or instance).
    #[arg(long)]
    pub host: Option<String>,
    /// How long to wait for answers.
    #[arg(long, default_value = "3s", value_parser = parse_duration)]
    pub timeout: Duration,
}

impl Target {
    /// The default endpoint, prefix and time-out, any system and host.
    pub fn at(endpoint: &str) -> Target {
        Target {
            connect: vec![endpoint.into()],
            prefix: keys::DEFAULT_PREFIX.into(),
            system: None,
            host: None,
            timeout: Duration::from_secs(3),
        }
    }
}

pub fn run(command: OperatorCommand) -> ExitCode {
    match execute(command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(1)
        }
    }
}

fn execute(command: OperatorCommand) -> Result<(), String> {
    match command {
        OperatorCommand::Ls { target } => {
            let client = Client::connect(&target)?;
            for host in client.discover()? {
                let reply = client.ask(&host, Command::Ls)?;
                print_host(&host);
                print_variables(reply.variables.as_deref().unwrap_or_default());
            }
            Ok(())
        }
        OperatorCommand::Get { key, target } => Client::connect(&target)?.get(&key),
        OperatorCommand::Watch { keyexpr, count, duration, target } => {
            Client::connect(&target)?.watch(&keyexpr, count, duration)
        }
        OperatorCommand::Set { assignments, target } => {
            let changes = pairs(&assignments)?;
            let client = Client::connect(&target)?;
            let instances: Vec<&str> = changes.iter().map(|c| c.param.split('.').next().unwrap_or_default()).collect();
            let host = client.owner("instance", &instances, |h, name| h.instances.iter().any(|i| i == name))?;
            client.command(&host, Command::Set { changes })
        }
        OperatorCommand::Mode { loop_name, mode, target } => {
            let client = Client::connect(&target)?;
            let host = client.owner("loop", &[&loop_name], |h, name| h.loops.iter().any(|l| l.name == name))?;
            let mode = match mode {
                ModeArg::Auto => "auto",
                ModeArg::Manual => "manual",
            };
            client.command(&host, Command::Mode { loop_name, mode: mode.into() })
        }
        OperatorCommand::Pause { target } => Client::connect(&target)?.command_the_host(Command::Pause),
        OperatorCommand::Resume { target } => Client::connect(&target)?.command_the_host(Command::Resume),
        OperatorCommand::Quit { target } => Client::connect(&target)?.command_the_host(Command::Quit),
        OperatorCommand::Snapshot { path, target } => {
            Client::connect(&target)?.command_the_host(Command::Snapshot { path })
        }
        OperatorCommand::Reload { instance, path, target } => {
            let client = Client::connect(&target)?;
            let host = client.owner("instance", &[&instance], |h, name| h.instances.iter().any(|i| i == name))?;
            client.command(&host, Command::Reload { instance, path })
        }
    }
}

/// `INSTANCE.PARAM VALUE ...` as assignments.
fn pairs(words: &[String]) -> Result<Vec<Assignment>, String> {
    if !words.len().is_multiple_of(2) {
        return Err(format!("set takes INSTANCE.PARAM VALUE pairs; '{}' has no value", words[words.len() - 1]));
    }
    Ok(words.chunks(2).map(|p| Assignment { param: p[0].clone(), value: p[1].clone() }).collect())
}

/// A Zenoh client session to running hosts, and the requests the operator commands make.
pub struct Client {
    session: zenoh::Session,
    target: Target,
    /// Drop warnings (malformed replies) instead of printing them: a terminal UI owns the screen.
    quiet: bool,
}

impl Client {
    /// Open a client session to the target's endpoints; fails when none can be reached within
    /// the time-out.
    pub fn connect(target: &Target) -> Result<Client, String> {
        for e in &target.connect {
            check_endpoint(e)?;
        }
        keys::check_prefix(&target.prefix).map_err(|e| format!("--prefix: {e}"))?;
        for (what, name) in [("--system", &target.system), ("--host", &target.host)] {
            if let Some(n) = name {
                keys::check_chunk(n).map_err(|e| format!("{what}: {e}"))?;
            }
        }
        let mut config = session_config(SessionMode::Client, &[], &target.connect)?;
        // A host that accepts the connection but does not answer must not hold us longer.
        let open_timeout = target.timeout.as_millis().to_string();
        config.insert_json5("transport/unicast/open_timeout", &open_timeout).map_err(|e| e.to_string())?;
        let session = zenoh::open(config).wait().map_err(|_| {
            format!(
                "cannot reach a host at {} within {:?}: nothing listens there, or the host does not answer",
                target.connect.join(", "),
                target.timeout
            )
        })?;
        Ok(Client { session, target: target.clone(), quiet: false })
    }

    /// The same client, printing no warnings.
    pub fn quiet(mut self) -> Client {
        self.quiet = true;
        self
    }

    /// The Zenoh session, for subscribers of one's own.
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    pub fn target(&self) -> &Target {
        &self.target
    }

    fn warn(&self, message: String) {
        if !self.quiet {
            eprintln!("warning: {message}");
        }
    }

    fn where_(&self) -> String {
        let t = &self.target;
        format!(
            "system {}, host {}, via {}",
            t.system.as_deref().unwrap_or("any"),
            t.host.as_deref().unwrap_or("any"),
            t.connect.join(", ")
        )
    }

    /// Every host that answers `hello`, sorted by system and name.
    pub fn discover(&self) -> Result<Vec<HostInfo>, String> {
        let t = &self.target;
        let selector = keys::command_selector(&t.prefix, t.system.as_deref(), t.host.as_deref());
        let mut hosts: Vec<HostInfo> =
            self.query(&selector, &Command::Hello)?.into_iter().filter_map(|r| r.host).collect();
        if hosts.is_empty() {
            return Err(format!("no host answered within {:?} ({})", t.timeout, self.where_()));
        }
        hosts.sort_by(|a, b| (&a.system, &a.host).cmp(&(&b.system, &b.host)));
        Ok(hosts)
    }

    /// The one host that has every named loop or instance.
    pub fn owner(&self, what: &str, names: &[&str], has: impl Fn(&HostInfo, &str) -> bool) -> Result<HostInfo, String> {
        let hosts = self.discover()?;
        let owners: Vec<&HostInfo> = hosts.iter().filter(|h| names.iter().all(|n| has(h, n))).collect();
        match owners.as_slice() {
            [one] => Ok((*one).clone()),
            [] if hosts.len() == 1 => Ok(hosts[0].clone()),
            [] => Err(format!("no host runs every {what} of {} (hosts: {})", names.join(", "), host_names(&hosts))),
            _ => {
                Err(format!("several hosts run {}: {}; choose one with --host", names.join(", "), host_names(&owners)))
            }
        }
    }

    /// A command for the one host that answers.
    fn command_the_host(&self, command: Command) -> Result<(), String> {
        let hosts = self.discover()?;
        match hosts.as_slice() {
            [host] => self.command(host, command),
            _ => Err(format!("several hosts answer: {}; choose one with --host", host_names(&hosts))),
        }
    }

    fn command(&self, host: &HostInfo, command: Command) -> Result<(), String> {
        let reply = self.ask(host, command)?;
        say!("{}", reply.message.unwrap_or_else(|| "done".into()));
        Ok(())
    }

    /// One request to one host; a refusal is an error carrying the host's reason.
    pub fn ask(&self, host: &HostInfo, command: Command) -> Result<Reply, String> {
        self.ask_within(host, command, self.target.timeout)
    }

    /// [`Client::ask`] with another time-out than the target's.
    pub fn ask_within(&self, host: &HostInfo, command: Command, timeout: Duration) -> Result<Reply, String> {
        let key = KeySpace::new(&self.target.prefix, &host.system).commands(&host.host);
        let reply = self.query_within(&key, &command, timeout)?.into_iter().next().ok_or_else(|| {
            format!("host '{}' of system '{}' did not answer within {timeout:?}", host.host, host.system)
        })?;
        if !reply.ok {
            return Err(format!("host '{}' refused: {}", host.host, reply.error.unwrap_or_default()));
        }
        Ok(reply)
    }

    fn query(&self, selector: &str, command: &Command) -> Result<Vec<Reply>, String> {
        self.query_within(selector, command, self.target.timeout)
    }

    fn query_within(&self, selector: &str, command: &Command, timeout: Duration) -> Result<Vec<Reply>, String> {
        let request =
            serde_json::to_vec(&Request { v: PROTOCOL_VERSION, command: command.clone() }).expect("serialises");
        let replies = self
            .session
            .get(selector)
            .payload(request)
            .target(QueryTarget::All)
            .consolidation(ConsolidationMode::None)
            .timeout(timeout)
            .wait()
            .map_err(|e| format!("{selector}: {e}"))?;
        let mut out = Vec::new();
        while let Ok(reply) = replies.recv() {
            match reply.result() {
                Ok(sample) => match serde_json::from_slice::<Reply>(&sample.payload().to_bytes()) {
                    Ok(r) => out.push(r),
                    Err(e) => self.warn(format!("{}: not a command reply: {e}", sample.key_expr())),
                },
                Err(e) => {
                    self.warn(format!("{selector}: error reply: {}", String::from_utf8_lossy(&e.payload().to_bytes())))
                }
            }
        }
        Ok(out)
    }

    /// A key expression as given, or a variable name under the prefix and system.
    fn key_expr(&self, text: &str) -> Result<String, String> {
        let t = &self.target;
        let key = if text.starts_with(&format!("{}/", t.prefix)) {
            text.to_string()
        } else {
            format!("{}/{}/{text}", t.prefix, t.system.as_deref().unwrap_or("*"))
        };
        zenoh::key_expr::KeyExpr::try_from(key.as_str())
            .map_err(|e| format!("'{key}' is not a key expression: {e}"))?;
        Ok(key)
    }

    /// Print the current value of every matching key. Several hosts may hold one variable (its
    /// writer and its subscribers): the most recently written copy is shown.
    fn get(&self, text: &str) -> Result<(), String> {
        let selector = self.key_expr(text)?;
        let latest = self.values(&selector)?;
        if latest.is_empty() {
            return Err(format!("no value for {selector}: no host answered within {:?}", self.target.timeout));
        }
        for (key, v) in &latest {
            say!("{}", value_line(key, v));
        }
        Ok(())
    }

    /// The current value of every key `selector` matches, the most recently written copy of each.
    pub fn values(&self, selector: &str) -> Result<BTreeMap<String, wire::WireValue>, String> {
        let replies = self
            .session
            .get(selector)
            .target(QueryTarget::All)
            .consolidation(ConsolidationMode::None)
            .timeout(self.target.timeout)
            .wait()
            .map_err(|e| format!("{selector}: {e}"))?;
        let mut latest: BTreeMap<String, wire::WireValue> = BTreeMap::new();
        while let Ok(reply) = replies.recv() {
            let Ok(sample) = reply.result() else { continue };
            let key = sample.key_expr().to_string();
            match wire::decode(&sample.payload().to_bytes()) {
                Ok(v) if latest.get(&key).is_none_or(|old| old.time_ns <= v.time_ns) => {
                    latest.insert(key, v);
                }
                Ok(_) => {}
                Err(e) => self.warn(format!("{key}: malformed value: {e}")),
            }
        }
        Ok(latest)
    }

    fn watch(&self, text: &str, count: Option<u64>, duration: Option<Duration>) -> Result<(), String> {
        let selector = self.key_expr(text)?;
        let subscriber =
            self.session.declare_subscriber(&selector).wait().map_err(|e| format!("cannot watch {selector}: {e}"))?;
        let end = duration.map(|d| Instant::now() + d);
        let mut seen = 0;
        while count.is_none_or(|c| seen < c) && end.is_none_or(|e| Instant::now() < e) {
            let Ok(Some(sample)) = subscriber.recv_timeout(Duration::from_millis(50)) else { continue };
            let key = sample.key_expr().to_string();
            match wire::decode(&sample.payload().to_bytes()) {
                Ok(v) => {
                    say!("{}", value_line(&key, &v));
                    seen += 1;
                }
                Err(e) => eprintln!("warning: {key}: malformed value: {e}"),
            }
        }
        Ok(())
    }
}

fn host_names(hosts: &[impl std::borrow::Borrow<HostInfo>]) -> String {
    hosts.iter().map(|h| format!("{}/{}", h.borrow().system, h.borrow().host)).collect::<Vec<_>>().join(", ")
}

/// `key = value    # type, quality, age`.
fn value_line(key: &str, v: &wire::WireValue) -> String {
    let age_ms = (super::link::now_ns() - v.time_ns) as f64 / 1e6;
    let refresh = if v.period > 0.0 { format!("every {} s", v.period) } else { "held".into() };
    format!(
        "{key} = {}    # {}, {}, written {age_ms:.0} ms ago, {refresh}",
        wire::format_value(v.shape, &v.data),
        v.shape,
        v.quality.name()
    )
}

fn print_host(h: &HostInfo) {
    let loops: Vec<String> = h.loops.iter().map(|l| format!("{} ({} s, {})", l.name, l.period, l.mode)).collect();
    let state = if h.paused { "paused" } else { "running" };
    say!("host '{}' of system '{}', {state}; loops: {}", h.host, h.system, loops.join(", "));
}

fn print_variables(vars: &[VariableInfo]) {
    let rows: Vec<[&str; 6]> =
        vars.iter().map(|v| [v.name.as_str(), &v.type_name, &v.unit, &v.writer, &v.quality, &v.description]).collect();
    let header = ["NAME", "TYPE", "UNIT", "WRITER", "QUALITY", "DESCRIPTION"];
    let mut widths = header.map(str::len);
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    for row in std::iter::once(&header).chain(&rows) {
        let cells: Vec<String> = row.iter().zip(widths).map(|(c, w)| format!("{c:<w$}")).collect();
        say!("  {}", cells.join("  ").trim_end());
    }
}
