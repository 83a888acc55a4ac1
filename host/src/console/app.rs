//! The console's state and its key bindings: which pane has the focus, what is selected, what
//! is being typed, which parameter changes are staged, which question is asked. A key gives
//! [`Request`]s for the network side; nothing here touches a terminal or a socket, so tests
//! drive it with key events and read what [`super::ui`] draws on a `TestBackend`.

use super::model::{Model, Update, ordered_ports};
use crate::net::protocol::{Assignment, PortInfo, TaskPorts};
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use std::time::Instant;

/// Something for the network side to send to a host.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// One atomic set: every change at one tick boundary, or none.
    Set {
        system: String,
        host: String,
        changes: Vec<Assignment>,
    },
    Mode {
        system: String,
        host: String,
        loop_name: String,
        mode: String,
    },
    Pause {
        system: String,
        host: String,
    },
    Resume {
        system: String,
        host: String,
    },
    /// End the host's run (asked for with a confirmation first).
    Quit {
        system: String,
        host: String,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pane {
    Loops,
    Instances,
    Ports,
}

/// A staged parameter change, not yet sent.
#[derive(Debug, Clone, PartialEq)]
pub struct Staged {
    pub system: String,
    pub host: String,
    /// `instance.parameter`.
    pub param: String,
    pub value: String,
}

/// A yes/no question; `y` does it, anything else does not.
#[derive(Debug, Clone, PartialEq)]
pub enum Confirm {
    /// End this host's run.
    QuitHost { system: String, host: String },
    /// Leave the console with changes staged and not sent.
    Leave,
}

/// The last thing worth telling the operator.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    None,
    Info(String),
    /// A refusal or an error: shown until the next status.
    Error(String),
}

pub struct App {
    pub model: Model,
    pub focus: Pane,
    /// Index into `model.loops()`.
    pub loop_sel: usize,
    /// Index into `model.tasks()`.
    pub task_sel: usize,
    /// Index into the selected task's ordered ports.
    pub port_sel: usize,
    /// Text being typed for the selected parameter.
    pub editing: Option<String>,
    pub staged: Vec<Staged>,
    pub confirm: Option<Confirm>,
    pub status: Status,
    /// Requests sent and not yet answered, to show that something is under way.
    pub pending: usize,
    pub exit: bool,
}

impl App {
    pub fn new(model: Model) -> App {
        App {
            model,
            focus: Pane::Instances,
            loop_sel: 0,
            task_sel: 0,
            port_sel: 0,
            editing: None,
            staged: Vec::new(),
            confirm: None,
            status: Status::None,
            pending: 0,
            exit: false,
        }
    }

    /// Take in an update from the network; true when the screen may have changed.
    pub fn apply(&mut self, update: Update, now: Instant) -> bool {
        if let Update::Reply { what, result } = &update {
            self.pending = self.pending.saturating_sub(1);
            match result {
                Ok(message) => {
                    if what == "set" {
                        self.staged.clear();
                    }
                    self.status = Status::Info(message.clone());
                }
                Err(reason) => self.status = Status::Error(reason.clone()),
            }
            return true;
        }
        let changed = self.model.apply(update, now);
        self.clamp_selection();
        changed
    }

    fn clamp_selection(&mut self) {
        let clamp = |sel: &mut usize, len: usize| *sel = (*sel).min(len.saturating_sub(1));
        clamp(&mut self.loop_sel, self.model.loops().len());
        clamp(&mut self.task_sel, self.model.tasks().len());
        let ports = self.selected_task().map_or(0, |(_, t)| t.ports.len());
        clamp(&mut self.port_sel, ports);
    }

    /// The selected task and its host's index.
    pub fn selected_task(&self) -> Option<(usize, &TaskPorts)> {
        self.model.tasks().get(self.task_sel).copied()
    }

    /// The selected port of the selected task.
    pub fn selected_port(&self) -> Option<(usize, &TaskPorts, &PortInfo)> {
        let (h, task) = self.selected_task()?;
        let port = *ordered_ports(task).get(self.port_sel)?;
        Some((h, task, port))
    }

    /// The host the selection belongs to (the loop's in the loops pane, the instance's elsewhere).
    fn selected_host(&self) -> Option<(String, String)> {
        let h = match self.focus {
            Pane::Loops => self.model.loops().get(self.loop_sel).map(|&(h, _)| h),
            _ => self.selected_task().map(|(h, _)| h),
        }
        .or(if self.model.hosts.len() == 1 { Some(0) } else { None })?;
        let info = &self.model.hosts[h].info;
        Some((info.system.clone(), info.host.clone()))
    }

    /// The staged value of `param` on host (system, host), if any.
    pub fn staged_value(&self, system: &str, host: &str, param: &str) -> Option<&str> {
        self.staged.iter().find(|s| s.system == system && s.host == host && s.param == param).map(|s| s.value.as_str())
    }

    /// One key press; what to send.
    pub fn on_key(&mut self, key: KeyEvent) -> Vec<Request> {
        if key.modifiers.contains(KeyModifiers::CONTROL) && key.code == KeyCode::Char('c') {
            self.leave();
            return Vec::new();
        }
        if let Some(confirm) = self.confirm.take() {
            return self.answer(confirm, key.code);
        }
        if let Some(text) = self.editing.as_mut() {
            match key.code {
                KeyCode::Enter => self.stage(),
                KeyCode::Esc => {
                    self.editing = None;
                    self.status = Status::Info("edit cancelled".into());
                }
                KeyCode::Backspace => {
                    text.pop();
                }
                KeyCode::Char(c) => text.push(c),
                _ => {}
            }
            return Vec::new();
        }
        match key.code {
            KeyCode::Tab => self.focus = next_pane(self.focus),
            KeyCode::BackTab => self.focus = next_pane(next_pane(self.focus)),
            KeyCode::Up | KeyCode::Char('k') => self.move_selection(-1),
            KeyCode::Down | KeyCode::Char('j') => self.move_selection(1),
            KeyCode::Left => self.focus = if self.focus == Pane::Ports { Pane::Instances } else { self.focus },
            KeyCode::Right => self.focus = if self.focus == Pane::Instances { Pane::Ports } else { self.focus },
            KeyCode::Enter | KeyCode::Char('e') => self.start_edit(),
            KeyCode::Char('s') => return self.send_staged(),
            KeyCode::Char('d') => self.discard(),
            KeyCode::Char('t') => self.toggle_trend(),
            KeyCode::Char('a') => return self.mode("auto"),
            KeyCode::Char('m') => return self.mode("manual"),
            KeyCode::Char('p') => return self.host_request(|system, host| Request::Pause { system, host }),
            KeyCode::Char('r') => return self.host_request(|system, host| Request::Resume { system, host }),
            KeyCode::Char('Q') => match self.selected_host() {
                Some((system, host)) => self.confirm = Some(Confirm::QuitHost { system, host }),
                None => self.status = Status::Error("no host to stop".into()),
            },
            KeyCode::Char('q') | KeyCode::Esc => self.leave(),
            _ => {}
        }
        Vec::new()
    }

    fn answer(&mut self, confirm: Confirm, key: KeyCode) -> Vec<Request> {
        if key != KeyCode::Char('y') && key != KeyCode::Char('Y') {
            self.status = Status::Info("not done".into());
            return Vec::new();
        }
        match confirm {
            Confirm::QuitHost { system, host } => {
                self.pending += 1;
                vec![Request::Quit { system, host }]
            }
            Confirm::Leave => {
                self.exit = true;
                Vec::new()
            }
        }
    }

    fn leave(&mut self) {
        if self.staged.is_empty() {
            self.exit = true;
        } else {
            self.confirm = Some(Confirm::Leave);
        }
    }

    fn move_selection(&mut self, by: isize) {
        let (sel, len) = match self.focus {
            Pane::Loops => (&mut self.loop_sel, self.model.loops().len()),
            Pane::Instances => (&mut self.task_sel, self.model.tasks().len()),
            Pane::Ports => {
                let len = self.selected_task().map_or(0, |(_, t)| t.ports.len());
                (&mut self.port_sel, len)
            }
        };
        if len > 0 {
            *sel = (*sel as isize + by).clamp(0, len as isize - 1) as usize;
        }
        if self.focus == Pane::Instances {
            self.port_sel = 0;
        }
    }

    fn start_edit(&mut self) {
        if self.focus == Pane::Instances {
            self.focus = Pane::Ports;
            return;
        }
        match self.selected_port() {
            Some((_, _, port)) if port.role == "parameter" => self.editing = Some(String::new()),
            Some((_, task, port)) => {
                self.status = Status::Error(format!(
                    "{}.{} is an {}: only parameters can be set",
                    task.instance, port.name, port.role
                ))
            }
            None => {}
        }
    }

    /// The typed text becomes a staged change of the selected parameter (replacing one staged
    /// before); the host checks it when the set is sent.
    fn stage(&mut self) {
        let text = self.editing.take().unwrap_or_default().trim().to_string();
        let Some((h, task, port)) = self.selected_port() else { return };
        if text.is_empty() {
            self.status = Status::Info("nothing typed: nothing staged".into());
            return;
        }
        let info = &self.model.hosts[h].info;
        let staged = Staged {
            system: info.system.clone(),
            host: info.host.clone(),
            param: format!("{}.{}", task.instance, port.name),
            value: text,
        };
        self.staged.retain(|s| !(s.system == staged.system && s.host == staged.host && s.param == staged.param));
        self.status = Status::Info(format!(
            "staged {} = {} ({} change(s); s sends them as one set)",
            staged.param,
            staged.value,
            self.staged.len() + 1
        ));
        self.staged.push(staged);
    }

    /// Every staged change as one atomic set to the one host that runs them.
    fn send_staged(&mut self) -> Vec<Request> {
        let Some(first) = self.staged.first() else {
            self.status = Status::Info("nothing staged (Enter on a parameter to type a value)".into());
            return Vec::new();
        };
        if let Some(other) = self.staged.iter().find(|s| s.system != first.system || s.host != first.host) {
            self.status = Status::Error(format!(
                "staged changes span hosts {}/{} and {}/{}: one set goes to one host (d discards)",
                first.system, first.host, other.system, other.host
            ));
            return Vec::new();
        }
        let changes =
            self.staged.iter().map(|s| Assignment { param: s.param.clone(), value: s.value.clone() }).collect();
        self.pending += 1;
        self.status =
            Status::Info(format!("sending {} change(s) to {}/{}", self.staged.len(), first.system, first.host));
        vec![Request::Set { system: first.system.clone(), host: first.host.clone(), changes }]
    }

    fn discard(&mut self) {
        let n = self.staged.len();
        self.staged.clear();
        self.status = Status::Info(format!("{n} staged change(s) discarded"));
    }

    fn toggle_trend(&mut self) {
        let Some((h, _, port)) = self.selected_port() else {
            self.status = Status::Info("select a port (Tab to the ports pane) to follow it on the trend".into());
            return;
        };
        let host = &self.model.hosts[h];
        let key = host.key(&self.model.prefix, &port.variable);
        let label = port.variable.clone();
        let scalar = host.variable(&port.variable).is_none_or(|v| v.type_name == "scalar" || v.type_name == "flag");
        if !scalar {
            self.status = Status::Error(format!("{label} is not a scalar: it cannot be drawn as a trend"));
            return;
        }
        let on = self.model.toggle_trend(&key, &label);
        self.status = Status::Info(format!("{label} {} the trend", if on { "added to" } else { "removed from" }));
    }

    /// Auto or manual for the selected loop (loops pane) or the selected instance's loop.
    fn mode(&mut self, mode: &str) -> Vec<Request> {
        let target = match self.focus {
            Pane::Loops => {
                self.model.loops().get(self.loop_sel).map(|&(h, l)| (h, self.model.hosts[h].info.loops[l].name.clone()))
            }
            _ => self.selected_task().map(|(h, t)| (h, t.loop_name.clone())),
        };
        let Some((h, loop_name)) = target else {
            self.status = Status::Error("no loop selected".into());
            return Vec::new();
        };
        let info = &self.model.hosts[h].info;
        self.pending += 1;
        vec![Request::Mode { system: info.system.clone(), host: info.host.clone(), loop_name, mode: mode.into() }]
    }

    fn host_request(&mut self, make: impl Fn(String, String) -> Request) -> Vec<Request> {
        match self.selected_host() {
            Some((system, host)) => {
                self.pending += 1;
                vec![make(system, host)]
            }
            None => {
                self.status = Status::Error("no host selected".into());
                Vec::new()
            }
        }
    }
}

fn next_pane(p: Pane) -> Pane {
    match p {
        Pane::Loops => Pane::Instances,
        Pane::Instances => Pane::Ports,
        Pane::Ports => Pane::Loops,
    }
}

/// The key bindings as the help line shows them (docs/console.md explains each).
pub const KEYS: &[(&str, &str)] = &[
    ("Tab", "pane"),
    ("↑↓", "select"),
    ("Enter", "edit"),
    ("s", "send set"),
    ("d", "discard"),
    ("t", "trend"),
    ("a/m", "auto/manual"),
    ("p/r", "pause/resume"),
    ("Q", "end run"),
    ("q", "leave"),
];
