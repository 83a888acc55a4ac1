//! One-way cross-process latency of the pool over Zenoh, against raw Zenoh between the same two
//! kinds of process, in one run. The receiver is a child process (this bench binary run again);
//! both processes are on one machine and read the same `CLOCK_MONOTONIC`
//! (`multicon::ffi::clock::now_ns`), so a send time taken in one and an arrival time taken in
//! the other subtract directly. The child reports each arrival on its stdout pipe, which is not
//! on the measured path: the next sample starts after the report is in.
//!
//! - raw: the parent stamps a 40-byte payload (the size of a scalar value) with a sequence number
//!   and `put`s it; the child takes it from its subscriber and records the arrival time.
//! - link: host A ticks (a `signal` writes `ping` into A's pool), A's clock is read, then its
//!   link publishes every variable the loop wrote (through the publisher thread); host B's link
//!   takes `ping` into B's pool, and B's clock is read. That is the write-to-pool latency a loop
//!   in B sees, without B's wait for its next tick or idle slice (at most ~20 ms in a running
//!   host).
//!
//! Both receivers poll without sleeping (yielding between polls), and both senders use the
//! link's QoS (congestion control drop, no express). Host A publishes its 13 variables a tick,
//! as a running host does. `iter_custom` sums the one-way times.
//!
//! `cargo bench -p multicon --bench zenoh_latency`

use criterion::{Criterion, criterion_group};
use multicon::diag::Source;
use multicon::engine::{Driver, Engine};
use multicon::ffi::clock::now_ns;
use multicon::net::link::Link;
use multicon::settings::zenoh::{SessionMode, session_config};
use multicon::wiring::{BuildOptions, build};
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};
use zenoh::Wait;

const ROLE: &str = "MULTICON_BENCH_RECEIVER";
/// A sample not reported within this is counted lost (congestion control drop) and sent again.
const LOST_AFTER: Duration = Duration::from_millis(200);

fn free_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    format!("tcp/127.0.0.1:{port}")
}

/// This binary again, as the receiving side of `role`, connecting to `endpoint`; its reports,
/// `<what arrived> <arrival ns>` lines on its stdout, come through a channel.
struct Receiving {
    child: Child,
    reports: Receiver<(String, u64)>,
}

impl Receiving {
    fn spawn(role: &str, endpoint: &str) -> Receiving {
        let mut child = Command::new(std::env::current_exe().unwrap())
            .env(ROLE, format!("{role} {endpoint}"))
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .spawn()
            .expect("spawn the receiving process");
        let stdout = BufReader::new(child.stdout.take().unwrap());
        let (tx, reports) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in stdout.lines().map_while(Result::ok) {
                let (what, at) = line.split_once(' ').expect("<what> <ns>");
                if tx.send((what.to_string(), at.parse().expect("ns"))).is_err() {
                    break;
                }
            }
        });
        Receiving { child, reports }
    }

    /// The arrival time of `what`, or None if it is not reported in time (lost on the way).
    fn arrival(&self, what: &str) -> Option<u64> {
        let end = Instant::now() + LOST_AFTER;
        loop {
            let left = end.saturating_duration_since(Instant::now());
            match self.reports.recv_timeout(left) {
                Ok((seen, at)) if seen == what => return Some(at),
                Ok(_) => {}
                Err(RecvTimeoutError::Timeout) => return None,
                Err(RecvTimeoutError::Disconnected) => panic!("the receiving process ended"),
            }
        }
    }
}

impl Drop for Receiving {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Print one arrival for the parent; flushed at once, after the time was taken.
fn report(what: impl std::fmt::Display, at: u64) {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{what} {at}").and_then(|()| out.flush()).expect("the parent reads the reports");
}

/// Measure with `send` (returns what was sent and its send time) until the receiver has
/// reported one arrival, then once per criterion iteration; lost samples are sent again.
fn one_way(c: &mut Criterion, name: &str, receiver: &Receiving, mut send: impl FnMut() -> (String, u64)) {
    let start = Instant::now();
    loop {
        let (what, _) = send();
        if receiver.arrival(&what).is_some() {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(20), "{name}: the receiving process never reported");
    }
    let mut lost = 0;
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                loop {
                    let (what, sent) = send();
                    if let Some(arrived) = receiver.arrival(&what) {
                        total += Duration::from_nanos(arrived - sent);
                        break;
                    }
                    lost += 1;
                }
            }
            total
        })
    });
    eprintln!("{name}: samples lost and measured again: {lost}");
}

fn peer(listen: &[String], connect: &[String]) -> zenoh::Session {
    zenoh::open(session_config(SessionMode::Peer, listen, connect).unwrap()).wait().unwrap()
}

fn raw(c: &mut Criterion) {
    let endpoint = free_endpoint();
    let session = peer(std::slice::from_ref(&endpoint), &[]);
    // The link's publishers' QoS: congestion control drop, no express.
    let ping = session
        .declare_publisher("bench/raw/ping")
        .congestion_control(zenoh::qos::CongestionControl::Drop)
        .wait()
        .unwrap();
    let receiver = Receiving::spawn("raw", &endpoint);
    let mut sequence = 0u64;
    one_way(c, "zenoh one way between two processes, raw put to subscriber", &receiver, || {
        sequence += 1;
        let mut payload = [0u8; 40];
        payload[..8].copy_from_slice(&sequence.to_le_bytes());
        let sent = now_ns();
        ping.put(&payload[..]).wait().unwrap();
        (sequence.to_string(), sent)
    });
}

fn raw_receiver(endpoint: &str) {
    let session = peer(&[], &[endpoint.to_string()]);
    // Polled from this thread, as the link's receiving host does.
    let ping = session.declare_subscriber("bench/raw/ping").wait().unwrap();
    loop {
        match ping.try_recv().unwrap() {
            Some(sample) => {
                let arrived = now_ns();
                let bytes = sample.payload().to_bytes();
                let sequence = u64::from_le_bytes(bytes[..8].try_into().expect("a stamped payload"));
                report(sequence, arrived);
            }
            None => std::thread::yield_now(),
        }
    }
}

const HOST_A: &str = r#"
[system]
name = "bench"
[[instance]]
name = "source"
plugin = "signal"
params = { ramp_rate = 1.0 }
alias = { y = "ping" }
[[loop]]
name = "a"
period = "1ms"
tasks = ["source"]
"#;

const HOST_B: &str = r#"
[system]
name = "bench"
[[instance]]
name = "copy"
plugin = "sum"
params = { kb = 0.0 }
alias = { a = "ping", y = "pong" }
[[loop]]
name = "b"
period = "1ms"
tasks = ["copy"]
[variables]
ping = 0.0
"#;

/// A host's engine and link, stepped by hand (simulated time: ticks on demand).
struct Host {
    engine: Engine,
    link: Link,
}

impl Host {
    fn new(config: &str, zenoh: &str) -> Host {
        // Between measurements nothing is published for a while: staleness must not hold a loop.
        let text = format!("{config}\n[zenoh]\n{zenoh}\nstale_after = 1e9\n");
        let system = build(Source::new("bench.toml", text), Path::new("."), &BuildOptions::default())
            .unwrap_or_else(|e| panic!("{e}"));
        let settings = system.zenoh.clone().expect("a [zenoh] section");
        let engine = Engine::new(system, None).unwrap();
        let mut engine = engine;
        let link = Link::open(&settings, &mut engine).unwrap();
        Host { engine, link }
    }

    fn value(&self, name: &str) -> f64 {
        self.engine.pool.data(self.engine.pool.id(name).unwrap())[0]
    }
}

fn link(c: &mut Criterion) {
    let endpoint = free_endpoint();
    let mut a = Host::new(HOST_A, &format!("listen = [\"{endpoint}\"]\nhost = \"a\""));
    let receiver = Receiving::spawn("link", &endpoint);
    one_way(c, "multicon link one way between two hosts, write in A to B's pool", &receiver, || {
        // One tick as `Engine::run_with` drives it; the write time is when `ping` is in A's pool.
        a.link.before_tick(&mut a.engine, 0, 0.0);
        a.engine.step_next();
        let written = now_ns();
        a.link.after_tick(&mut a.engine, 0, 0.0);
        (a.value("ping").to_string(), written)
    });
}

fn link_receiver(endpoint: &str) {
    let mut b = Host::new(HOST_B, &format!("listen = []\nconnect = [\"{endpoint}\"]\nhost = \"b\""));
    loop {
        if b.link.receive(&mut b.engine) > 0 {
            let arrived = now_ns();
            report(b.value("ping"), arrived);
        } else {
            std::thread::yield_now();
        }
    }
}

criterion_group!(benches, raw, link);

fn main() {
    if let Ok(role) = std::env::var(ROLE) {
        match role.split_once(' ') {
            Some(("raw", endpoint)) => raw_receiver(endpoint),
            Some(("link", endpoint)) => link_receiver(endpoint),
            _ => panic!("{ROLE}={role}: expected \"raw|link ENDPOINT\""),
        }
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
