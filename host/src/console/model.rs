//! What the console knows of the running hosts: each host's loops, instances and variables (from
//! `hello` and `ls`), the latest value of every key (from `get` and the live subscription), and
//! the trends the operator picked. No terminal here: [`super::app`] turns keys into requests,
//! [`super::ui`] draws this.

use crate::net::protocol::{HostInfo, PortInfo, TaskPorts, VariableInfo};
use crate::net::wire::WireValue;
use crate::pool::Quality;
use std::collections::{HashMap, VecDeque};
use std::time::{Duration, Instant};

/// A periodic value is shown stale when nothing newer came for this many of its periods (the
/// hosts' own default `stale_after`).
pub const STALE_AFTER_PERIODS: f64 = 3.0;
/// Points kept per trend.
pub const TREND_POINTS: usize = 600;

/// What the network side tells the console.
#[derive(Debug, Clone)]
pub enum Update {
    /// The session to the endpoint is open.
    Connected,
    /// No session: the endpoint cannot be reached (the reason); tried again shortly.
    Unreachable(String),
    /// The hosts that answered `hello` just now (possibly none).
    Hosts(Vec<HostInfo>),
    /// One host's variables (`ls`).
    Variables { system: String, host: String, variables: Vec<VariableInfo> },
    /// A value, from the subscription or a `get`.
    Value { key: String, value: WireValue },
    /// The outcome of a request the console sent: what was done, or the host's refusal.
    Reply { what: String, result: Result<String, String> },
}

/// The session to the endpoint.
#[derive(Debug, Clone, PartialEq)]
pub enum Link {
    Connecting,
    Connected,
    /// Cannot reach the endpoint (why), since when.
    Unreachable(String, Instant),
}

#[derive(Debug, Clone)]
pub struct HostState {
    pub info: HostInfo,
    pub variables: Vec<VariableInfo>,
    /// When it last answered `hello`; `None` while it answers.
    pub lost_since: Option<Instant>,
}

impl HostState {
    pub fn label(&self) -> String {
        format!("{}/{}", self.info.system, self.info.host)
    }

    pub fn variable(&self, name: &str) -> Option<&VariableInfo> {
        self.variables.iter().find(|v| v.name == name)
    }

    pub fn key(&self, prefix: &str, variable: &str) -> String {
        format!("{prefix}/{}/{variable}", self.info.system)
    }
}

/// The latest value of a key, and when the console received it.
#[derive(Debug, Clone)]
pub struct Sample {
    pub value: WireValue,
    pub received: Instant,
}

/// How far a shown value can be trusted, as the console sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Freshness {
    Fresh,
    /// The writer flagged it stale, or nothing newer came within its allowed age.
    Stale,
    Bad,
    /// No value received yet.
    Missing,
}

impl Freshness {
    pub const fn name(self) -> &'static str {
        match self {
            Freshness::Fresh => "fresh",
            Freshness::Stale => "stale",
            Freshness::Bad => "bad",
            Freshness::Missing => "-",
        }
    }
}

/// A variable the operator follows on the trend panel.
#[derive(Debug, Clone)]
pub struct Trend {
    pub key: String,
    /// Shown in the legend: the variable's name.
    pub label: String,
    /// (seconds since the console started, value); scalars and flags only.
    pub points: VecDeque<(f64, f64)>,
}

pub struct Model {
    pub prefix: String,
    pub endpoint: String,
    pub link: Link,
    /// Sorted by system, then host.
    pub hosts: Vec<HostState>,
    pub values: HashMap<String, Sample>,
    pub trends: Vec<Trend>,
    pub started: Instant,
}

impl Model {
    pub fn new(prefix: &str, endpoint: &str, now: Instant) -> Model {
        Model {
            prefix: prefix.into(),
            endpoint: endpoint.into(),
            link: Link::Connecting,
            hosts: Vec::new(),
            values: HashMap::new(),
            trends: Vec::new(),
            started: now,
        }
    }

    /// Take in one update; true when something shown may have changed.
    pub fn apply(&mut self, update: Update, now: Instant) -> bool {
        match update {
            Update::Connected => self.link = Link::Connected,
            Update::Unreachable(why) => {
                if !matches!(self.link, Link::Unreachable(..)) {
                    self.link = Link::Unreachable(why, now);
                }
                self.mark_lost(&[], now);
            }
            Update::Hosts(answered) => {
                self.link = Link::Connected;
                for info in &answered {
                    match self.host_mut(&info.system, &info.host) {
                        Some(h) => {
                            h.info = info.clone();
                            h.lost_since = None;
                        }
                        None => {
                            self.hosts.push(HostState { info: info.clone(), variables: Vec::new(), lost_since: None })
                        }
                    }
                }
                self.hosts.sort_by(|a, b| (&a.info.system, &a.info.host).cmp(&(&b.info.system, &b.info.host)));
                self.mark_lost(&answered, now);
            }
            Update::Variables { system, host, variables } => {
                if let Some(h) = self.host_mut(&system, &host) {
                    h.variables = variables;
                }
            }
            Update::Value { key, value } => {
                let t = now.duration_since(self.started).as_secs_f64();
                if let Some(trend) = self.trends.iter_mut().find(|tr| tr.key == key)
                    && let Some(&y) = value.data.first()
                    && value.data.len() == 1
                {
                    if trend.points.len() == TREND_POINTS {
                        trend.points.pop_front();
                    }
                    trend.points.push_back((t, y));
                }
                self.values.insert(key, Sample { value, received: now });
            }
            Update::Reply { .. } => return false,
        }
        true
    }

    /// Hosts not among `answered` have gone: remember since when.
    fn mark_lost(&mut self, answered: &[HostInfo], now: Instant) {
        for h in &mut self.hosts {
            let present = answered.iter().any(|a| a.system == h.info.system && a.host == h.info.host);
            if !present && h.lost_since.is_none() {
                h.lost_since = Some(now);
            }
        }
    }

    fn host_mut(&mut self, system: &str, host: &str) -> Option<&mut HostState> {
        self.hosts.iter_mut().find(|h| h.info.system == system && h.info.host == host)
    }

    /// The latest value of `variable` of host `h`'s system.
    pub fn sample(&self, h: &HostState, variable: &str) -> Option<&Sample> {
        self.values.get(&h.key(&self.prefix, variable))
    }

    /// Fresh, stale or bad: the writer's flag, and the console's own view of the value's age
    /// (a host that went away sends nothing more). A value of a lost host is stale.
    pub fn freshness(&self, h: &HostState, variable: &str, now: Instant) -> Freshness {
        let Some(s) = self.sample(h, variable) else { return Freshness::Missing };
        match s.value.quality {
            Quality::Bad => return Freshness::Bad,
            Quality::Stale => return Freshness::Stale,
            Quality::Good => {}
        }
        let writer_lost = h.lost_since.is_some() && !is_declared(h.variable(variable));
        let period = s.value.period;
        let too_old =
            period > 0.0 && now.duration_since(s.received) > Duration::from_secs_f64(STALE_AFTER_PERIODS * period);
        if writer_lost || too_old { Freshness::Stale } else { Freshness::Fresh }
    }

    /// Follow `key` on the trend panel, or stop following it; true when it is now followed.
    pub fn toggle_trend(&mut self, key: &str, label: &str) -> bool {
        if let Some(i) = self.trends.iter().position(|t| t.key == key) {
            self.trends.remove(i);
            return false;
        }
        self.trends.push(Trend { key: key.into(), label: label.into(), points: VecDeque::new() });
        true
    }

    /// Every (host, task) in display order.
    pub fn tasks(&self) -> Vec<(usize, &TaskPorts)> {
        self.hosts.iter().enumerate().flat_map(|(i, h)| h.info.tasks.iter().map(move |t| (i, t))).collect()
    }

    /// Every (host, loop index) in display order.
    pub fn loops(&self) -> Vec<(usize, usize)> {
        self.hosts.iter().enumerate().flat_map(|(i, h)| (0..h.info.loops.len()).map(move |l| (i, l))).collect()
    }
}

/// A `[variables]` entry, subscribed from elsewhere: its writer is another host.
fn is_declared(v: Option<&VariableInfo>) -> bool {
    v.is_some_and(|v| v.writer.starts_with("remote"))
}

/// The ports of a task in the order shown: inputs, outputs, parameters.
pub fn ordered_ports(task: &TaskPorts) -> Vec<&PortInfo> {
    let mut ports: Vec<&PortInfo> = task.ports.iter().collect();
    ports.sort_by_key(|p| match p.role.as_str() {
        "input" => 0,
        "output" => 1,
        _ => 2,
    });
    ports
}
