//! The console's network side, on a thread of its own: keeps a Zenoh client session to the
//! endpoint (opened again while it cannot be reached), asks every host `hello` every second and
//! `ls` when a host appears (and every few seconds), reads every value with a `get` every few
//! seconds and follows them live with a subscription, and sends the operator's requests. It
//! tells the UI through [`Update`]s; it never blocks the UI.

use super::app::Request;
use super::model::Update;
use crate::net::operator::{Client, Target};
use crate::net::protocol::{Command, HostInfo};
use crate::net::wire;
use std::sync::mpsc::{Receiver, Sender, TryRecvError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// How often hosts are asked who they are (modes, timing).
const HELLO_EVERY: Duration = Duration::from_secs(1);
/// How often every value is read again (declared variables and parameters of slow loops are
/// published rarely or never) and each host's variables are listed again.
const REREAD_EVERY: Duration = Duration::from_secs(3);
/// How long to wait before trying an unreachable endpoint again.
const RETRY_AFTER: Duration = Duration::from_secs(1);
/// The time-out of the periodic queries: short, so a lost host is noticed quickly.
const POLL_TIMEOUT: Duration = Duration::from_millis(800);

pub struct Feed {
    thread: Option<JoinHandle<()>>,
    requests: Option<Sender<Request>>,
}

impl Feed {
    /// Start the thread; updates arrive on `updates`.
    pub fn start(target: Target, updates: Sender<Update>) -> Feed {
        let (requests, incoming) = std::sync::mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("console-feed".into())
            .spawn(move || run(target, updates, incoming))
            .expect("spawn the console's network thread");
        Feed { thread: Some(thread), requests: Some(requests) }
    }

    pub fn send(&self, request: Request) {
        if let Some(r) = &self.requests {
            let _ = r.send(request);
        }
    }
}

impl Drop for Feed {
    /// Closing the request channel ends the thread at its next turn.
    fn drop(&mut self) {
        self.requests.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The session and what hangs on it.
struct Session {
    client: Client,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    hosts: Vec<HostInfo>,
    /// The operator's `--timeout`, for commands (the client's own is the polls' short one).
    command_timeout: Duration,
}

fn run(target: Target, updates: Sender<Update>, requests: Receiver<Request>) {
    let mut session: Option<Session> = None;
    let mut next_hello = Instant::now();
    let mut next_reread = Instant::now();
    loop {
        let request = match requests.try_recv() {
            Ok(r) => Some(r),
            Err(TryRecvError::Disconnected) => return,
            Err(TryRecvError::Empty) => None,
        };
        if session.is_none() {
            match open(&target, &updates) {
                Ok(s) => {
                    session = Some(s);
                    next_hello = Instant::now();
                    let _ = updates.send(Update::Connected);
                }
                Err(e) => {
                    if updates.send(Update::Unreachable(e)).is_err() {
                        return;
                    }
                    if let Some(r) = request {
                        let _ = updates.send(refused(&r, "not connected: the endpoint cannot be reached".into()));
                    }
                    std::thread::sleep(RETRY_AFTER);
                    continue;
                }
            }
        }
        let s = session.as_mut().expect("opened above");
        if let Some(r) = request {
            let reply = send(s, r);
            let _ = updates.send(reply);
            reread(s, &updates);
        }
        let now = Instant::now();
        if now >= next_hello {
            next_hello = now + HELLO_EVERY;
            let hosts = s.client.discover().unwrap_or_default();
            let appeared = hosts.iter().any(|h| !s.hosts.iter().any(|o| same(o, h)));
            s.hosts = hosts.clone();
            if updates.send(Update::Hosts(hosts)).is_err() {
                return;
            }
            if appeared || now >= next_reread {
                next_reread = now + REREAD_EVERY;
                list(s, &updates);
                reread(s, &updates);
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn same(a: &HostInfo, b: &HostInfo) -> bool {
    a.system == b.system && a.host == b.host
}

/// A client session and a subscription to every variable of the target's systems, whose values
/// go straight to the UI.
fn open(target: &Target, updates: &Sender<Update>) -> Result<Session, String> {
    let mut polling = target.clone();
    polling.timeout = POLL_TIMEOUT.min(target.timeout);
    let client = Client::connect(&polling)?.quiet();
    let selector = all_variables(target);
    let tx = updates.clone();
    let subscriber = client
        .session()
        .declare_subscriber(&selector)
        .callback(move |sample| {
            if let Ok(value) = wire::decode(&sample.payload().to_bytes()) {
                let _ = tx.send(Update::Value { key: sample.key_expr().to_string(), value });
            }
        })
        .wait()
        .map_err(|e| format!("cannot subscribe to {selector}: {e}"))?;
    Ok(Session { client, _subscriber: subscriber, hosts: Vec::new(), command_timeout: target.timeout })
}

/// Every variable of the target's system, or of every system.
fn all_variables(target: &Target) -> String {
    format!("{}/{}/**", target.prefix, target.system.as_deref().unwrap_or("*"))
}

fn list(s: &Session, updates: &Sender<Update>) {
    for h in &s.hosts {
        if let Ok(reply) = s.client.ask(h, Command::Ls) {
            let variables = reply.variables.unwrap_or_default();
            let _ = updates.send(Update::Variables { system: h.system.clone(), host: h.host.clone(), variables });
        }
    }
}

fn reread(s: &Session, updates: &Sender<Update>) {
    if let Ok(values) = s.client.values(&all_variables(s.client.target())) {
        for (key, value) in values {
            let _ = updates.send(Update::Value { key, value });
        }
    }
}

/// Send one request to its host; the reply as an update.
fn send(s: &Session, request: Request) -> Update {
    let (what, system, host, command) = match request.clone() {
        Request::Set { system, host, changes } => ("set", system, host, Command::Set { changes }),
        Request::Mode { system, host, loop_name, mode } => ("mode", system, host, Command::Mode { loop_name, mode }),
        Request::Pause { system, host } => ("pause", system, host, Command::Pause),
        Request::Resume { system, host } => ("resume", system, host, Command::Resume),
        Request::Quit { system, host } => ("quit", system, host, Command::Quit),
    };
    let Some(info) = s.hosts.iter().find(|h| h.system == system && h.host == host) else {
        return refused(&request, format!("host '{host}' of system '{system}' does not answer"));
    };
    // Commands get the operator's time-out, not the polls' short one.
    let result = s.client.ask_within(info, command, s.command_timeout);
    Update::Reply { what: what.into(), result: result.map(|r| r.message.unwrap_or_else(|| "done".into())) }
}

fn refused(request: &Request, why: String) -> Update {
    let what = match request {
        Request::Set { .. } => "set",
        Request::Mode { .. } => "mode",
        Request::Pause { .. } => "pause",
        Request::Resume { .. } => "resume",
        Request::Quit { .. } => "quit",
    };
    Update::Reply { what: what.into(), result: Err(why) }
}
