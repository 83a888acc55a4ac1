//! The operator command protocol (version 1): a Zenoh query on a host's command key
//! (`<prefix>/<system>/@cmd/<host>`) whose payload is a JSON [`Request`]; the host answers with
//! one JSON [`Reply`]. Specified in docs/zenoh.md.

use serde::{Deserialize, Serialize};

pub const PROTOCOL_VERSION: u32 = 1;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Request {
    /// The protocol version the client speaks.
    pub v: u32,
    #[serde(flatten)]
    pub command: Command,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "cmd", rename_all = "lowercase")]
pub enum Command {
    /// Who are you: the host's name, loops and instances.
    Hello,
    /// The host's variables.
    Ls,
    /// Change parameters, all at once at the next tick boundary, or none.
    Set {
        changes: Vec<Assignment>,
    },
    /// Switch a loop between auto and manual.
    Mode {
        #[serde(rename = "loop")]
        loop_name: String,
        mode: String,
    },
    Pause,
    Resume,
    /// End the run after the current tick; historians are closed complete.
    Quit,
    /// Write a snapshot of the run now, at this tick boundary (to the host's snapshot file, or
    /// to `path` on the host's machine).
    Snapshot {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        path: Option<String>,
    },
    /// Replace a running instance with its plugin rebuilt (the same file, or `path` on the
    /// host's machine), at a tick boundary, carrying its state over.
    Reload {
        instance: String,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        path: Option<String>,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Assignment {
    /// `instance.parameter`.
    pub param: String,
    /// The value as config text: `2.5`, `[1, 2]`, `{ num = [1], den = [1, -0.5] }`.
    pub value: String,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Reply {
    pub ok: bool,
    /// Why the command was refused (nothing was changed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// What was done.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host: Option<HostInfo>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variables: Option<Vec<VariableInfo>>,
}

impl Reply {
    pub fn done(message: impl Into<String>) -> Reply {
        Reply { ok: true, message: Some(message.into()), ..Reply::default() }
    }

    pub fn refused(error: impl Into<String>) -> Reply {
        Reply { ok: false, error: Some(error.into()), ..Reply::default() }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HostInfo {
    pub system: String,
    pub host: String,
    pub paused: bool,
    pub loops: Vec<LoopState>,
    pub instances: Vec<String>,
    /// Each running instance's ports and the variables they are wired to (added in protocol
    /// version 1 without a version change: older hosts leave it out, readers default to empty).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tasks: Vec<TaskPorts>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LoopState {
    pub name: String,
    /// Seconds.
    pub period: f64,
    /// "auto" or "manual".
    pub mode: String,
    /// How the loop's ticks have gone so far (absent from older hosts).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<LoopTiming>,
}

/// A loop's tick counts and timing since the run started, as `multicon run` summarises them
/// at the end. Durations in nanoseconds; percentiles to within 12.5 % (see `stats`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LoopTiming {
    pub ticks: u64,
    pub overruns: u64,
    pub exec_p50_ns: u64,
    pub exec_p99_ns: u64,
    pub exec_max_ns: u64,
    /// How late ticks started after their deadlines; 0 on simulated time.
    pub late_p99_ns: u64,
    pub late_max_ns: u64,
    /// False on simulated time, where lateness means nothing.
    pub realtime: bool,
}

/// One running instance: its plugin, its loop, and every port with the variable behind it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TaskPorts {
    pub instance: String,
    pub plugin: String,
    #[serde(rename = "loop")]
    pub loop_name: String,
    pub ports: Vec<PortInfo>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PortInfo {
    pub name: String,
    /// "input", "output" or "parameter".
    pub role: String,
    /// The pool variable the port is wired to (its alias, or `instance.port`).
    pub variable: String,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VariableInfo {
    pub name: String,
    pub key: String,
    /// The shape, e.g. "scalar", "vector[3]", "transfer function[2/2]".
    #[serde(rename = "type")]
    pub type_name: String,
    pub unit: String,
    pub description: String,
    /// Who writes it, e.g. "output pi.u", "parameter pi.kc", "remote (subscribed)".
    pub writer: String,
    /// "good", "stale" or "bad".
    pub quality: String,
}
