//! Cross-process latency of the pool over Zenoh, against raw Zenoh between the same two kinds of
//! process, in one run. Each sample is a round trip to a child process (this bench binary run
//! again as an echo): one-way latency is half of it.
//!
//! - raw: `put` of a 40-byte payload (the size of a scalar value) → the child takes it from its
//!   subscriber and `put`s it back → received.
//! - link: host A ticks (a `signal` writes `ping`), its link publishes every variable the loop
//!   wrote → host B's link takes `ping` into its pool, B ticks (a `sum` copies it to `pong`), B's
//!   link publishes → A's link takes `pong` into A's pool. Both hosts poll their links without
//!   sleeping (yielding between polls), so this is the link's cost; a running host picks up a
//!   value at its next tick or idle slice (at most ~20 ms later).
//!
//! Both use the link's QoS (congestion control drop, no express). Each host publishes every
//! variable its loop writes (A: 13 keys, B: 9), as a running host does.
//!
//! `cargo bench -p multicon --bench zenoh_latency`

use criterion::{Criterion, criterion_group};
use multicon::diag::Source;
use multicon::engine::{Driver, Engine};
use multicon::net::link::Link;
use multicon::net::settings::{SessionMode, session_config};
use multicon::wiring::{BuildOptions, build};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use zenoh::Wait;

const ROLE: &str = "MULTICON_BENCH_ECHO";
const PAYLOAD: [u8; 40] = [7; 40];

fn free_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    format!("tcp/127.0.0.1:{port}")
}

/// This binary again, as the echo side of `role`, connecting to `endpoint`.
struct Echo(Child);

impl Echo {
    fn spawn(role: &str, endpoint: &str) -> Echo {
        let child = Command::new(std::env::current_exe().unwrap())
            .env(ROLE, format!("{role} {endpoint}"))
            .stdin(Stdio::null())
            .spawn()
            .expect("spawn the echo process");
        Echo(child)
    }
}

impl Drop for Echo {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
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
    let pong = session.declare_subscriber("bench/raw/pong").wait().unwrap();
    let _echo = Echo::spawn("raw", &endpoint);
    // Until the child is connected and subscribed, pings are lost.
    let start = Instant::now();
    loop {
        ping.put(&PAYLOAD[..]).wait().unwrap();
        if pong.recv_timeout(Duration::from_millis(100)).unwrap().is_some() {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(20), "the raw echo process never answered");
    }
    while pong.try_recv().unwrap().is_some() {}
    c.bench_function("zenoh round trip between two processes, raw put/subscribe", |b| {
        b.iter_custom(|iters| {
            let start = Instant::now();
            for _ in 0..iters {
                ping.put(&PAYLOAD[..]).wait().unwrap();
                // Polled as the link polls its subscribers, so both wait the same way.
                let sent = Instant::now();
                while pong.try_recv().unwrap().is_none() {
                    assert!(sent.elapsed() < Duration::from_secs(5), "a pong");
                    std::thread::yield_now();
                }
            }
            start.elapsed()
        })
    });
}

fn raw_echo(endpoint: &str) {
    let session = peer(&[], &[endpoint.to_string()]);
    let pong = session
        .declare_publisher("bench/raw/pong")
        .congestion_control(zenoh::qos::CongestionControl::Drop)
        .wait()
        .unwrap();
    // Polled and answered from this thread, as the link's echo host does.
    let ping = session.declare_subscriber("bench/raw/ping").wait().unwrap();
    loop {
        match ping.try_recv().unwrap() {
            Some(sample) => pong.put(sample.payload().clone()).wait().unwrap(),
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
[variables]
pong = 0.0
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
        let link = Link::open(&settings, &engine).unwrap();
        Host { engine, link }
    }

    /// One tick with the link acting before and after it, as `Engine::run_with` does.
    fn tick(&mut self) {
        self.link.before_tick(&mut self.engine, 0, 0.0);
        self.engine.step_next();
        self.link.after_tick(&mut self.engine, 0, 0.0);
    }

    fn value(&self, name: &str) -> f64 {
        self.engine.pool.data(self.engine.pool.id(name).unwrap())[0]
    }
}

fn link(c: &mut Criterion) {
    let endpoint = free_endpoint();
    let mut a = Host::new(HOST_A, &format!("listen = [\"{endpoint}\"]\nhost = \"a\""));
    let _echo = Echo::spawn("link", &endpoint);
    // A round trip: tick A (ping changes), then take values until B's pong equals it.
    let round_trip = |a: &mut Host, limit: Duration| -> bool {
        a.tick();
        let want = a.value("ping");
        let start = Instant::now();
        while a.value("pong") != want {
            if a.link.receive(&mut a.engine) == 0 {
                // Spinning would starve Zenoh's own threads on a small machine.
                std::thread::yield_now();
            }
            if start.elapsed() > limit {
                return false;
            }
        }
        true
    };
    let start = Instant::now();
    while !round_trip(&mut a, Duration::from_millis(100)) {
        assert!(start.elapsed() < Duration::from_secs(20), "the link echo process never answered");
    }
    // A value dropped on the way (congestion control drop, on a busy machine) is counted and
    // its round trip measured again.
    let mut lost = 0;
    c.bench_function("multicon link round trip between two hosts, tick to pool", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                loop {
                    let start = Instant::now();
                    if round_trip(&mut a, Duration::from_millis(200)) {
                        total += start.elapsed();
                        break;
                    }
                    lost += 1;
                }
            }
            total
        })
    });
    eprintln!("link round trips lost and measured again: {lost}");
}

fn link_echo(endpoint: &str) {
    let mut b = Host::new(HOST_B, &format!("listen = []\nconnect = [\"{endpoint}\"]\nhost = \"b\""));
    loop {
        if b.link.receive(&mut b.engine) > 0 {
            b.tick();
        } else {
            std::thread::yield_now();
        }
    }
}

criterion_group!(benches, raw, link);

fn main() {
    if let Ok(role) = std::env::var(ROLE) {
        match role.split_once(' ') {
            Some(("raw", endpoint)) => raw_echo(endpoint),
            Some(("link", endpoint)) => link_echo(endpoint),
            _ => panic!("{ROLE}={role}: expected \"raw|link ENDPOINT\""),
        }
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
