//! The pool over Zenoh, seen from outside a running host: what it publishes each tick, that a
//! run without `[zenoh]` opens no socket and one with it listens on loopback only, how bad
//! input is refused, and a remote input that goes stale while its publisher is paused.

use multicon::net::wire;
use multicon::pool::Quality;
use multicon_sdk::Shape;
use multicon_tests::hosts::{Host, client_session, endpoint, free_port, last_row, operator, text, wait_until};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// A host whose loop writes a ramp `level` and `doubled`; it also listens at ENDPOINT.
pub const PUBLISHER: &str = r#"
[system]
name = "pool"

[run]
clock = "realtime"

[zenoh]
host = "source"
listen = ["ENDPOINT"]

[[instance]]
name = "ramp"
plugin = "signal"
params = { ramp_rate = 1.0 }
alias = { y = "level" }

[[instance]]
name = "scale"
plugin = "sum"
params = { ka = 2.0, kb = 0.0 }
alias = { a = "level", y = "doubled" }

[[loop]]
name = "main"
period = "20ms"
tasks = ["ramp", "scale"]

[variables]
offset = 0.5
gains = [1.0, 2.0]
"#;

/// Sockets a process holds, as "tcp LOCAL_ADDRESS" or "udp ..." lines.
fn sockets(pid: u32) -> Vec<String> {
    let inodes: Vec<String> = std::fs::read_dir(format!("/proc/{pid}/fd"))
        .unwrap()
        .filter_map(|e| std::fs::read_link(e.ok()?.path()).ok())
        .filter_map(|l| l.to_str()?.strip_prefix("socket:[")?.strip_suffix(']').map(str::to_string))
        .collect();
    let mut found = Vec::new();
    for proto in ["tcp", "tcp6", "udp", "udp6"] {
        let table = std::fs::read_to_string(format!("/proc/{pid}/net/{proto}")).unwrap_or_default();
        for line in table.lines().skip(1) {
            let f: Vec<&str> = line.split_whitespace().collect();
            if f.len() > 9 && inodes.iter().any(|i| i == f[9]) {
                found.push(format!("{proto} {}", f[1]));
            }
        }
    }
    found
}

#[test]
fn a_run_without_zenoh_opens_no_socket_and_one_with_it_stays_on_loopback() {
    let dir = tempfile::tempdir().unwrap();
    let without =
        PUBLISHER.split("[zenoh]").next().unwrap().to_string() + &PUBLISHER[PUBLISHER.find("[[instance]]").unwrap()..];
    let host = Host::start(dir.path(), "plain", &without);
    host.wait_for_log("running 'pool'", Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(300));
    assert!(host.is_running(), "{}", host.stderr());
    assert_eq!(sockets(host.pid()), Vec::<String>::new(), "no [zenoh]: no network at all");

    let port = free_port();
    let with = PUBLISHER.replace("ENDPOINT", &endpoint(port));
    let host = Host::start(dir.path(), "zenoh", &with);
    host.wait_for_log("zenoh: peer", Duration::from_secs(20));
    let found = sockets(host.pid());
    let listening = format!("tcp 0100007F:{port:04X}");
    assert!(found.contains(&listening), "listens on 127.0.0.1:{port}: {found:?}");
    for s in &found {
        assert!(s.starts_with("tcp 0100007F:"), "every socket is TCP on 127.0.0.1 (no multicast scouting): {found:?}");
    }
}

#[test]
fn every_written_variable_is_published_each_tick_and_bad_input_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let at = endpoint(free_port());
    let mut host = Host::start(dir.path(), "source", &PUBLISHER.replace("ENDPOINT", &at));
    host.wait_for_log("zenoh: peer", Duration::from_secs(20));
    let session = client_session(&at);
    let subscriber = session.declare_subscriber("multicon/pool/**").wait().unwrap();
    let mut seen: BTreeMap<String, Vec<wire::WireValue>> = BTreeMap::new();
    // 30 ticks' values, however long a busy machine takes to run them (0.6 s when idle).
    let start = Instant::now();
    let doubled_count =
        |seen: &BTreeMap<String, Vec<wire::WireValue>>| seen.get("multicon/pool/doubled").map_or(0, Vec::len);
    while doubled_count(&seen) < 30 {
        assert!(start.elapsed() < Duration::from_secs(60), "{} values of doubled in 60 s", doubled_count(&seen));
        if let Ok(Some(sample)) = subscriber.recv_timeout(Duration::from_millis(50)) {
            let value = wire::decode(&sample.payload().to_bytes()).expect("the host publishes valid values");
            seen.entry(sample.key_expr().to_string()).or_default().push(value);
        }
    }
    let keys: Vec<&str> = seen.keys().map(String::as_str).collect();
    for key in ["level", "doubled", "ramp.ramp_rate", "scale.ka", "main.mode", "main.overruns"] {
        assert!(keys.contains(&format!("multicon/pool/{key}").as_str()), "{key} not published: {keys:?}");
    }
    assert!(!keys.contains(&"multicon/pool/offset"), "declared variables are subscribed, not published");
    // One value per 20 ms tick that ran, in order, with the writer's period: a tick the machine
    // was too busy to start in time is skipped (and counted as an overrun), not published late.
    let doubled = &seen["multicon/pool/doubled"];
    let steps: Vec<f64> = doubled.windows(2).map(|w| (w[1].data[0] - w[0].data[0]) / 0.04).collect();
    assert!(doubled.windows(2).all(|w| w[1].time_ns > w[0].time_ns), "in time order");
    assert!(steps.iter().all(|s| s.round() >= 1.0 && (s - s.round()).abs() < 1e-6), "whole ticks: {steps:?}");
    // The overrun count goes out with each tick's values: between the first and the last tick
    // seen with both (a subscription may start in the middle of a tick's values), count the
    // ticks whose `doubled` never came.
    let overruns: BTreeMap<i64, f64> =
        seen["multicon/pool/main.overruns"].iter().map(|v| (v.time_ns, v.data[0])).collect();
    let paired: Vec<usize> = (0..doubled.len()).filter(|&i| overruns.contains_key(&doubled[i].time_ns)).collect();
    let (first, last) = (paired[0], paired[paired.len() - 1]);
    let overran = overruns[&doubled[last].time_ns] - overruns[&doubled[first].time_ns];
    let unpublished: f64 = steps[first..last].iter().map(|s| s.round() - 1.0).sum();
    assert!(doubled.iter().all(|v| v.period == 0.02 && v.quality == Quality::Good && v.shape == Shape::scalar()));
    // The local fast path: `scale` reads `level` in the tick `ramp` wrote it, so the values of
    // one tick (one time on the wire) give doubled = 2 level, not 2 × the previous tick's level.
    let levels: BTreeMap<i64, f64> = seen["multicon/pool/level"].iter().map(|v| (v.time_ns, v.data[0])).collect();
    let same_tick: Vec<(f64, f64)> =
        doubled.iter().filter_map(|d| Some((*levels.get(&d.time_ns)?, d.data[0]))).collect();
    assert!(same_tick.len() * 10 >= doubled.len() * 9, "level and doubled share their tick's time");
    for (level, doubled) in &same_tick {
        assert_eq!(*doubled, 2.0 * level, "doubled from the same tick's level: {same_tick:?}");
    }
    assert!(same_tick.windows(2).all(|w| w[1].0 > w[0].0), "level grows each tick, so a stale read would show");
    let mode = &seen["multicon/pool/main.mode"][0];
    assert_eq!((mode.shape, mode.data[0]), (Shape::flag(), 1.0));

    // Bad input on a subscribed key: refused with the key and the reason, nothing changes.
    let mut good = Vec::new();
    wire::encode(Shape::scalar(), &[0.75], Quality::Good, multicon::net::link::now_ns(), 0.0, &mut good);
    session.put("multicon/pool/offset", good).wait().unwrap();
    let get = |name: &str| {
        let out = operator(&["get", name, "--system", "pool", "--connect", &at]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        text(&out.stdout)
    };
    wait_until(Duration::from_secs(20), "offset = 0.75", || get("offset").contains("offset = 0.75"));
    let mut vector = Vec::new();
    wire::encode(Shape::vector(2), &[1.0, 2.0], Quality::Good, 0, 0.0, &mut vector);
    let mut infinite = Vec::new();
    wire::encode(Shape::scalar(), &[f64::INFINITY], Quality::Good, 0, 0.0, &mut infinite);
    for bad in [b"0.9".to_vec(), vector, infinite] {
        session.put("multicon/pool/offset", bad).wait().unwrap();
    }
    let mut too_long = Vec::new();
    wire::encode(Shape::vector(3), &[7.0, 8.0, 9.0], Quality::Good, 0, 0.0, &mut too_long);
    session.put("multicon/pool/gains", too_long).wait().unwrap();
    host.wait_for_log("multicon/pool/offset: 'offset': inf is not a finite number; ignored", Duration::from_secs(20));
    host.wait_for_log("multicon/pool/gains: 'gains' is a vector[2], got a vector[3]; ignored", Duration::from_secs(20));
    let log = host.stderr();
    assert!(
        log.contains("multicon/pool/offset: malformed value ignored: 3 bytes is shorter than the 32-byte header"),
        "{log}"
    );
    assert!(log.contains("multicon/pool/offset: 'offset' is a scalar, got a vector[2]; ignored"), "{log}");
    assert!(get("offset").contains("offset = 0.75    # scalar, good"), "the last good value stays");
    assert!(get("gains").contains("gains = [1, 2]    # vector[2]"), "{}", get("gains"));
    let ticks_before = get("level");
    wait_until(Duration::from_secs(20), "the loop to go on", || get("level") != ticks_before);
    // The ticks missing between the values seen were not run (overruns) or, when the publisher
    // thread fell behind, dropped and counted at the end of the run.
    host.terminate(Duration::from_secs(20));
    let log = host.stderr();
    let dropped: f64 = log
        .lines()
        .find_map(|l| l.split("zenoh: ").nth(1)?.split(" tick(s) not published").next()?.parse().ok())
        .unwrap_or(0.0);
    assert!(
        overran + dropped >= unpublished,
        "{unpublished} ticks not published: {overran} overruns, {dropped} dropped"
    );
}

/// A host that connects to ENDPOINT and follows `level` (followed = 1 · level), with a historian.
pub const CONSUMER: &str = r#"
[system]
name = "pool"

[run]
clock = "realtime"

[zenoh]
host = "sink"
listen = []
connect = ["ENDPOINT"]
stale_after = 5

[[instance]]
name = "follow"
plugin = "sum"
params = { kb = 0.0 }
alias = { a = "level", y = "followed" }

[[loop]]
name = "follower"
period = "20ms"
tasks = ["follow"]

[variables]
level = 0.0

[[historian]]
file = "sink.csv"
loop = "follower"
variables = ["level", "followed", "follower.mode"]
"#;

#[test]
fn a_remote_input_goes_stale_while_its_publisher_is_paused_and_its_loop_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let at = endpoint(free_port());
    let _source = Host::start(dir.path(), "source", &PUBLISHER.replace("ENDPOINT", &at));
    let sink = Host::start(dir.path(), "sink", &CONSUMER.replace("ENDPOINT", &at));
    let csv = dir.path().join("sink.csv");
    wait_until(Duration::from_secs(20), "the sink to follow the source", || {
        last_row(&csv).is_some_and(|r| r[1] > 0.1 && r[2] == r[1] && r[3] == 1.0)
    });
    let command = |cmd: &str| {
        let out = operator(&[cmd, "--host", "source", "--connect", &at]);
        assert!(out.status.success(), "{cmd}: {}", text(&out.stderr));
    };
    command("pause");
    wait_until(Duration::from_secs(20), "the follower to go to manual", || last_row(&csv).is_some_and(|r| r[3] == 0.0));
    let held = last_row(&csv).unwrap()[2];
    std::thread::sleep(Duration::from_millis(300));
    let r = last_row(&csv).unwrap();
    assert_eq!((r[2], r[3]), (held, 0.0), "the output is held while the input is stale");
    assert!(sink.stderr().contains("multicon/pool/level: no fresh value for"), "{}", sink.stderr());
    command("resume");
    wait_until(Duration::from_secs(20), "the follower back in auto", || {
        last_row(&csv).is_some_and(|r| r[3] == 1.0 && r[2] > held)
    });
    assert!(sink.stderr().contains("loop 'follower' back in auto"), "{}", sink.stderr());
}
