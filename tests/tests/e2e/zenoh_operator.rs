//! The operator's commands against a running host over Zenoh: ls, get, watch, set (checked and
//! atomic), mode, pause, resume, quit, snapshot, reload, and clear errors when a command is refused or no host
//! answers. The host's main loop ticks every 8 s: replies must not wait for ticks.

use multicon_tests::Csv;
use multicon_tests::hosts::{Host, client_session, endpoint, free_port, operator, text, wait_until};
use std::process::{Command, Output};
use std::time::{Duration, Instant};
use zenoh::Wait;

fn config(port: u16) -> String {
    format!(
        r#"
[system]
name = "optest"

[run]
clock = "realtime"

[zenoh]
host = "ophost"
listen = ["{}"]

[[instance]]
name = "setpoint"
plugin = "signal"
params = {{ initial = 1.0 }}
alias = {{ y = "sp" }}

[[instance]]
name = "plant"
plugin = "tf"
params = {{ num = [0.0, 0.1], den = [1.0, -0.9] }}
alias = {{ u = {{ var = "u", delay = 1 }}, y = "y" }}

[[instance]]
name = "pi"
plugin = "pid"
params = {{ kc = 1.0, ki = 0.1, u_min = 0.0, u_max = 100.0 }}
alias = {{ sp = "sp", y = "y", u = "u" }}

[[loop]]
name = "main"
period = "8s"
tasks = ["setpoint", "plant", "pi"]

[[instance]]
name = "ramp"
plugin = "signal"
params = {{ ramp_rate = 1.0 }}
alias = {{ y = "clock" }}

[[loop]]
name = "fast"
period = "100ms"
tasks = ["ramp"]

[variables]
outside = {{ value = 21.5, unit = "degC", description = "room temperature, from the building" }}

[[historian]]
file = "op.csv"
loop = "fast"
variables = ["clock"]
"#,
        endpoint(port)
    )
}

fn start(dir: &std::path::Path) -> (Host, String) {
    let port = free_port();
    let host = Host::start(dir, "ophost", &config(port));
    host.wait_for_log("zenoh: peer", Duration::from_secs(20));
    (host, endpoint(port))
}

/// `multicon <args> --connect <at>`, expected to succeed; its stdout.
fn ok(args: &[&str], at: &str) -> String {
    let out = run(args, at);
    assert!(out.status.success(), "multicon {}: {}\n{}", args.join(" "), text(&out.stderr), text(&out.stdout));
    text(&out.stdout)
}

/// `multicon <args> --connect <at>`, expected to fail with exit status 1; its stderr.
fn refused(args: &[&str], at: &str) -> String {
    let out = run(args, at);
    assert_eq!(out.status.code(), Some(1), "multicon {} should fail:\n{}", args.join(" "), text(&out.stdout));
    text(&out.stderr)
}

fn run(args: &[&str], at: &str) -> Output {
    let mut all = args.to_vec();
    all.extend(["--connect", at]);
    operator(&all)
}

/// The value printed by `get` for one key.
fn value(at: &str, name: &str) -> String {
    let out = ok(&["get", name], at);
    let line =
        out.lines().find(|l| l.starts_with(&format!("multicon/optest/{name} = "))).unwrap_or_else(|| panic!("{out}"));
    line.split_once(" = ").unwrap().1.split("    #").next().unwrap().to_string()
}

#[test]
fn ls_get_and_watch_show_the_running_pool_promptly() {
    let dir = tempfile::tempdir().unwrap();
    let (_host, at) = start(dir.path());
    let started = Instant::now();
    let ls = ok(&["ls"], &at);
    assert!(
        ls.contains("host 'ophost' of system 'optest', running; loops: main (8 s, auto), fast (0.1 s, auto)"),
        "{ls}"
    );
    let row = |name: &str| {
        ls.lines().find(|l| l.split_whitespace().next() == Some(name)).unwrap_or_else(|| panic!("no {name} in\n{ls}"))
    };
    assert!(row("pi.kc").contains("scalar") && row("pi.kc").contains("parameter pi.kc"), "{ls}");
    assert!(row("pi.kc").contains("proportional gain"), "{ls}");
    assert!(row("pi.ki").contains("1/s"), "{ls}");
    assert!(row("u").contains("output pi.u") && row("u").contains("good"), "{ls}");
    assert!(row("plant.model").contains("transfer function[2/2]"), "{ls}");
    assert!(row("main.mode").contains("flag") && row("main.mode").contains("the host"), "{ls}");
    let declared: Vec<&str> = row("outside").split("  ").map(str::trim).filter(|c| !c.is_empty()).collect();
    assert_eq!(
        declared,
        [
            "outside",
            "scalar",
            "degC",
            "remote ([variables], subscribed)",
            "good",
            "room temperature, from the building"
        ],
        "{ls}"
    );
    // Served between ticks, not at the next one: sooner than the 8 s period (process start and
    // session included), however busy the machine.
    assert!(started.elapsed() < Duration::from_secs(8), "ls took {:?} with an 8 s period", started.elapsed());

    assert_eq!(value(&at, "sp"), "1");
    assert_eq!(value(&at, "plant.num"), "[0, 0.1]");
    assert_eq!(value(&at, "plant.model"), "{ num = [0, 0.1], den = [1, -0.9], ts = 8 }");
    let all_pi = ok(&["get", "multicon/optest/pi.$*"], &at);
    for name in ["pi.kc", "pi.ki", "pi.u_min", "pi.model"] {
        assert!(all_pi.contains(&format!("multicon/optest/{name} = ")), "{name}:\n{all_pi}");
    }
    assert!(all_pi.contains("# scalar, good, written"), "{all_pi}");

    let watched = ok(&["watch", "clock", "--count", "3", "--system", "optest"], &at);
    let values: Vec<f64> = watched
        .lines()
        .map(|l| l.strip_prefix("multicon/optest/clock = ").unwrap_or_else(|| panic!("{l}")))
        .map(|v| v.split_whitespace().next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(values.len(), 3, "{watched}");
    assert!(values.windows(2).all(|w| (w[1] - w[0] - 0.1).abs() < 1e-9), "one value per 100 ms tick: {values:?}");

    let missing = refused(&["get", "nosuch"], &at);
    assert!(missing.contains("no value for multicon/*/nosuch"), "{missing}");
}

#[test]
fn set_is_checked_and_atomic_and_mode_pause_resume_quit_act_on_the_host() {
    let dir = tempfile::tempdir().unwrap();
    let (mut host, at) = start(dir.path());

    assert!(ok(&["set", "pi.kc", "2.5"], &at).contains("set pi.kc = 2.5"));
    assert_eq!(value(&at, "pi.kc"), "2.5");
    ok(&["set", "pi.u_min", "-5"], &at);
    assert_eq!(value(&at, "pi.u_min"), "-5");
    // The plugin refuses u_min above u_max: the whole set is undone, kc included.
    let err = refused(&["set", "pi.kc", "4", "pi.u_min", "200"], &at);
    assert!(err.contains("host 'ophost' refused: pi.u_min: limits must satisfy u_min <= u_max"), "{err}");
    assert!(err.contains("nothing was changed"), "{err}");
    assert_eq!(value(&at, "pi.kc"), "2.5");
    assert_eq!(value(&at, "pi.u_min"), "-5");
    // A set is judged by its end state: from limits [-5, 10], raising both and then lowering
    // both passes through u_min > u_max in the order typed, and is accepted either way.
    ok(&["set", "pi.u_max", "10"], &at);
    ok(&["set", "pi.u_min", "50", "pi.u_max", "80"], &at);
    assert_eq!((value(&at, "pi.u_min"), value(&at, "pi.u_max")), ("50".into(), "80".into()));
    ok(&["set", "pi.u_max", "10", "pi.u_min", "-5"], &at);
    assert_eq!((value(&at, "pi.u_min"), value(&at, "pi.u_max")), ("-5".into(), "10".into()));
    ok(&["set", "pi.u_max", "100"], &at);
    for (args, reason) in [
        (vec!["set", "pi.nope", "1"], "instance 'pi' (pid) has no parameter 'nope' (parameters: kc, ki"),
        (vec!["set", "pi.u", "1"], "pi.u is an output and read-only"),
        (vec!["set", "nobody.kc", "1"], "no running instance 'nobody'"),
        (vec!["set", "pi.kc", "[1, 2]"], "pi.kc: expected a number, got an array"),
        (vec!["set", "plant.num", "[0, 0.1, 0.2]"], "plant.num: expected a vector[2], got a vector[3]"),
        (vec!["set", "pi.kc", "fast"], "'fast' is not a value"),
        (vec!["set", "plant.seed", "3"], "plant.seed is fixed once the instance is created"),
        (vec!["mode", "nosuch", "auto"], "host 'ophost' has no loop 'nosuch' (loops: main, fast)"),
    ] {
        let err = refused(&args, &at);
        assert!(err.contains(reason), "{args:?}: expected {reason:?} in\n{err}");
    }
    assert_eq!(value(&at, "pi.kc"), "2.5", "refused sets change nothing");
    assert!(ok(&["set", "pi.kc", "3", "plant.num", "[0, 0.2]"], &at).contains("plant.num = [0, 0.2]"));
    assert_eq!((value(&at, "pi.kc"), value(&at, "plant.num")), ("3".into(), "[0, 0.2]".into()));
    let log = host.stderr();
    assert!(log.contains("operator command refused: pi.u_min: limits must satisfy"), "{log}");

    assert!(ok(&["mode", "main", "manual"], &at).contains("loop 'main' in manual"));
    assert_eq!(value(&at, "main.mode"), "false");
    assert!(ok(&["ls"], &at).contains("main (8 s, manual)"));
    ok(&["mode", "main", "auto"], &at);
    assert_eq!(value(&at, "main.mode"), "true");

    assert!(ok(&["pause"], &at).contains("host 'ophost' paused"));
    assert!(ok(&["ls"], &at).contains("'optest', paused"));
    let frozen = value(&at, "clock");
    std::thread::sleep(Duration::from_millis(400));
    assert_eq!(value(&at, "clock"), frozen, "no tick while paused");
    ok(&["resume"], &at);
    wait_until(Duration::from_secs(5), "ticks after resume", || value(&at, "clock") != frozen);

    assert!(ok(&["quit"], &at).contains("stops after the current tick"));
    let status = host.wait(Duration::from_secs(10));
    assert!(status.success(), "{}", host.stderr());
    let content = std::fs::read_to_string(dir.path().join("op.csv")).unwrap();
    assert!(content.ends_with('\n'), "the historian's last row is complete");
    let rows = Csv::parse(&content).rows.len();
    assert!(host.stdout().contains(&format!("historian: op.csv ({rows} rows)")), "{}", host.stdout());
}

#[test]
fn snapshot_and_reload_act_on_the_running_host_between_ticks() {
    let dir = tempfile::tempdir().unwrap();
    let (mut host, at) = start(dir.path());
    let snapshot = dir.path().join("op.snapshot");
    let out = ok(&["snapshot", "--path", snapshot.to_str().unwrap()], &at);
    assert!(out.contains("host 'ophost': snapshot at t = ") && out.contains("op.snapshot"), "{out}");
    let taken = multicon::engine::Snapshot::read(&snapshot).unwrap_or_else(|e| panic!("{e}"));
    assert!(taken.time() > 0.0, "taken at a tick boundary of the running host");
    let err = refused(&["snapshot", "--path", "/proc/no/such/dir/op.snapshot"], &at);
    assert!(err.contains("no snapshot written"), "{err}");

    let out = ok(&["reload", "pi"], &at);
    assert!(out.contains("instance 'pi' (loop 'main') reloaded at t = ") && out.contains("s: plugin pid"), "{out}");
    let broken = dir.path().join("broken.so");
    std::fs::write(&broken, "a text file").unwrap();
    let err = refused(&["reload", "pi", broken.to_str().unwrap()], &at);
    assert!(err.contains("'pi' not reloaded, it runs on as before: the new plugin does not load"), "{err}");
    let err = refused(&["reload", "nobody"], &at);
    assert!(err.contains("nobody"), "{err}");
    // The host runs on: its fast loop still ticks.
    let before = value(&at, "clock");
    wait_until(Duration::from_secs(5), "ticks after the reloads", || value(&at, "clock") != before);
    assert!(host.is_running());
    ok(&["quit"], &at);
    assert!(host.wait(Duration::from_secs(10)).success(), "{}", host.stderr());
}

#[test]
fn commands_to_a_host_that_does_not_answer_end_with_a_clear_message() {
    let nobody = endpoint(free_port());
    let err = refused(&["ls"], &nobody);
    assert!(err.contains(&format!("cannot reach a host at {nobody} within 3s: nothing listens there")), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let (host, at) = start(dir.path());
    let err = refused(&["pause", "--system", "other", "--timeout", "2s"], &at);
    assert!(err.contains(&format!("no host answered within 2s (system other, host any, via {at})")), "{err}");

    // A host that is stopped (SIGSTOP) keeps its socket, so the connection is accepted, but it
    // answers nothing.
    let pid = host.pid().to_string();
    assert!(Command::new("kill").args(["-STOP", &pid]).status().unwrap().success());
    let started = Instant::now();
    let out = run(&["ls", "--timeout", "1s"], &at);
    let _ = Command::new("kill").args(["-CONT", &pid]).status();
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stdout));
    let expected = format!("cannot reach a host at {at} within 1s: nothing listens there, or the host does not answer");
    assert!(text(&out.stderr).contains(&expected), "{}", text(&out.stderr));
    assert!(started.elapsed() < Duration::from_secs(10), "the time-out must bound the wait");
    assert!(ok(&["ls"], &at).contains("running"), "the host answers again once it runs");
}

/// Send a raw payload to the host's command key, as a client in another language would; the
/// host's JSON reply.
fn raw_command(session: &zenoh::Session, payload: &[u8]) -> serde_json::Value {
    let replies = session.get("multicon/optest/@cmd/ophost").payload(payload).wait().unwrap();
    let reply = replies.recv_timeout(Duration::from_secs(5)).unwrap().expect("the host replies");
    let bytes = reply.result().expect("a reply, not an error").payload().to_bytes();
    serde_json::from_slice(&bytes).expect("the reply is JSON")
}

#[test]
fn a_malformed_or_foreign_command_gets_a_reason_back_and_the_host_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let (host, at) = start(dir.path());
    let session = client_session(&at);
    let cases: [(&[u8], &str); 4] = [
        (b"{\"v\": 1, \"cmd\": ", "not a command request (JSON like {\"v\":1,\"cmd\":\"ls\"}): EOF"),
        (b"\xff\xfe", "not a command request"),
        (br#"{"v": 1, "cmd": "dance"}"#, "unknown variant `dance`"),
        (br#"{"v": 2, "cmd": "ls"}"#, "command protocol version 2 is not understood (this host speaks 1)"),
    ];
    for (payload, reason) in cases {
        let reply = raw_command(&session, payload);
        assert_eq!(reply["ok"], false, "{reply}");
        let error = reply["error"].as_str().unwrap_or_default();
        assert!(error.contains(reason), "{:?}: expected {reason:?} in {error:?}", String::from_utf8_lossy(payload));
    }
    assert!(host.stderr().contains("operator command refused: command protocol version 2"), "{}", host.stderr());
    let reply = raw_command(&session, br#"{"v": 1, "cmd": "hello"}"#);
    assert_eq!((reply["ok"].clone(), reply["host"]["host"].clone()), (true.into(), "ophost".into()), "{reply}");
    let clock = value(&at, "clock");
    wait_until(Duration::from_secs(5), "the host to go on ticking", || value(&at, "clock") != clock);
}

#[test]
fn ls_and_get_into_a_closed_pipe_end_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let (_host, at) = start(dir.path());
    for command in [&["ls"][..], &["get", "sp"]] {
        let mut args = command.to_vec();
        args.extend(["--connect", &at]);
        let (status, stderr) = multicon_tests::run_into_closed_pipe(dir.path(), &args);
        multicon_tests::assert_ended_by_closed_pipe(&args.join(" "), status, &stderr);
    }
}
