//! Two hosts as separate processes, linked over TCP on loopback, run the shipped two-host demo
//! (configs/two_hosts_*.toml): the plant host runs the process in real time, the controller
//! host closes the loop through Zenoh and tracks its setpoint. Stopping the plant host cuts the
//! link: the controller's `y` goes stale, its loop goes to manual with `u` held (and the
//! operator's auto is refused); when the plant host is back, the loop returns to auto and
//! tracks again. The same with both hosts running and a forwarder between them that cuts the
//! TCP link and restores it, and with the controller host stopped (SIGSTOP): the plant host's
//! loop keeps its period throughout. A controller host started before its plant host waits in
//! manual without winding up (`y` is `remote = true`), and while its PI is held a reader on the
//! network gets `u` with quality stale.

use multicon_tests::forwarder::Forwarder;
use multicon_tests::hosts::{Host, endpoint, free_port, last_row, operator, text, wait_until};
use multicon_tests::workspace_root;
use std::path::Path;
use std::time::Duration;

/// The shipped configs with free ports in place of the default ones.
fn configs(plant_port: u16, controller_port: u16) -> (String, String) {
    let read = |name: &str| std::fs::read_to_string(workspace_root().join("configs").join(name)).unwrap();
    let ports = |text: String| {
        text.replace("tcp/127.0.0.1:7447", &endpoint(plant_port))
            .replace("tcp/127.0.0.1:7448", &endpoint(controller_port))
    };
    (ports(read("two_hosts_plant.toml")), ports(read("two_hosts_controller.toml")))
}

/// Complete rows of a historian file that is still being written, by column name.
struct History {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl History {
    fn read(path: &Path) -> History {
        let text = std::fs::read_to_string(path).unwrap_or_default();
        let mut lines = text.split_inclusive('\n').filter(|l| l.ends_with('\n')).map(str::trim_end);
        let header: Vec<String> = lines.next().map(|h| h.split(',').map(str::to_string).collect()).unwrap_or_default();
        let rows = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
        History { header, rows }
    }

    fn col(&self, name: &str) -> usize {
        self.header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no {name} in {:?}", self.header))
    }

    /// The last `n` rows of columns `names`.
    fn tail(&self, n: usize, names: &[&str]) -> Vec<Vec<f64>> {
        let cols: Vec<usize> = names.iter().map(|c| self.col(c)).collect();
        self.rows.iter().rev().take(n).map(|r| cols.iter().map(|&c| r[c]).collect()).collect()
    }
}

/// The controller tracks: `y` within 2 % of the setpoint for its last 20 ticks (1 s), in auto.
fn tracking(csv: &Path) -> bool {
    let h = History::read(csv);
    h.rows.len() >= 20
        && h.tail(20, &["sp", "y", "control.mode"]).iter().all(|r| (r[1] - r[0]).abs() < 0.02 && r[2] == 1.0)
}

/// The shipped two-host demo running, plant host first, its loop tracking.
struct Demo {
    dir: tempfile::TempDir,
    controller_port: u16,
    plant_config: String,
    plant: Host,
    controller: Host,
    /// The controller's historian file.
    csv: std::path::PathBuf,
}

fn start_demo() -> Demo {
    let dir = tempfile::tempdir().unwrap();
    let controller_port = free_port();
    let (plant_config, controller_config) = configs(free_port(), controller_port);
    let plant = Host::start(dir.path(), "plant", &plant_config);
    plant.wait_for_log("zenoh: peer", Duration::from_secs(20));
    let controller = Host::start(dir.path(), "controller", &controller_config);
    let csv = dir.path().join("two_hosts_controller.csv");
    wait_tracking(&controller, &csv, "the loop across two processes to track its setpoint");
    Demo { dir, controller_port, plant_config, plant, controller, csv }
}

/// Wait (30 s at most) until the controller's loop tracks, the controller host running.
fn wait_tracking(controller: &Host, csv: &Path, what: &str) {
    wait_until(Duration::from_secs(30), what, || {
        assert!(controller.is_running(), "{}", controller.stderr());
        tracking(csv)
    });
}

#[test]
fn a_loop_closed_across_two_processes_tracks_and_holds_while_the_link_is_cut() {
    let Demo { dir, controller_port, plant_config, mut plant, controller, csv } = start_demo();
    // The plant host ran on the controller's valve: its own history has it.
    let plant_history = History::read(&dir.path().join("two_hosts_plant.csv"));
    let last = plant_history.tail(1, &["u", "y"])[0].clone();
    assert!(last[0] > 0.5 && (last[1] - 1.0).abs() < 0.05, "plant saw u, y = {last:?}");

    // Cut the link: stop the plant host.
    assert!(plant.terminate(Duration::from_secs(10)).success(), "{}", plant.stderr());
    wait_until(Duration::from_secs(5), "the controller to go to manual", || {
        History::read(&csv).tail(1, &["control.mode"])[0][0] == 0.0
    });
    // Ten ticks in manual, however long a busy machine takes to run them (half a second idle).
    wait_until(Duration::from_secs(30), "ten ticks in manual", || held_outputs(&csv).len() >= 10);
    let held = held_outputs(&csv);
    assert!(held.iter().all(|&v| v == held[0]) && held[0] > 0.5, "u is held while y is stale: {held:?}");
    let log = controller.stderr();
    assert!(log.contains("multicon/two_hosts/y: no fresh value for"), "{log}");
    assert!(log.contains("loop 'control' in manual with outputs held"), "{log}");
    // Auto while y is stale would show auto with the controller held: the operator is refused.
    let refused = operator(&["mode", "control", "auto", "--connect", &endpoint(controller_port)]);
    assert!(!refused.status.success(), "auto refused while y is stale");
    let why = text(&refused.stderr);
    assert!(
        why.contains("loop 'control' stays in manual: input 'y' of instance '") && why.contains("is stale"),
        "{why}"
    );
    assert_eq!(History::read(&csv).tail(1, &["control.mode"])[0][0], 0.0, "still manual");

    // Restore the link: the plant host runs again, the loop returns to auto and tracks.
    let _plant = Host::start(dir.path(), "plant-again", &plant_config);
    wait_tracking(&controller, &csv, "the loop to return to auto and track again");
    let log = controller.stderr();
    assert!(log.contains("multicon/two_hosts/y: fresh value again"), "{log}");
    // At the start, on the first `y`, and now.
    assert_eq!(log.matches("loop 'control' back in auto").count(), 2, "{log}");
}

/// The controller's `u` while in manual: rows after the loop left auto, at least `n` of them.
fn held_outputs(csv: &Path) -> Vec<f64> {
    let h = History::read(csv);
    let (mode, u) = (h.col("control.mode"), h.col("u"));
    let last_auto = h.rows.iter().rposition(|r| r[mode] == 1.0).unwrap_or(0);
    h.rows[last_auto + 1..].iter().map(|r| r[u]).collect()
}

/// The plant host's loop kept its period while its peer stalled for 3 s: its ticks stay on the
/// 50 ms grid, a tick that a busy machine started a period late or more is skipped and counted
/// as an overrun (never run late in a burst), and no gap comes near the stall: the loop never
/// waited for the stopped peer.
fn assert_undisturbed(plant_csv: &Path) {
    let h = History::read(plant_csv);
    let (t, overruns) = (h.col("t"), h.col("process.overruns"));
    assert!(h.rows.len() > 100, "{} rows", h.rows.len());
    for w in h.rows.windows(2) {
        let gap = (w[1][t] - w[0][t]) / 0.05;
        assert!(
            (gap - gap.round()).abs() < 1e-6 && gap.round() >= 1.0,
            "t = {} then {}: off the grid",
            w[0][t],
            w[1][t]
        );
        let missed = gap.round() - 1.0;
        assert!(
            w[1][overruns] - w[0][overruns] >= missed,
            "{missed} ticks missed before t = {} but not counted",
            w[1][t]
        );
        assert!(gap.round() * 0.05 < 1.5, "the plant host's loop stopped for {} s at t = {}", gap * 0.05, w[0][t]);
    }
}

fn signal(host: &Host, name: &str) {
    let status = std::process::Command::new("kill").args([name, &host.pid().to_string()]).status().unwrap();
    assert!(status.success(), "kill {name}");
}

#[test]
fn a_link_cut_between_two_running_hosts_holds_the_loop_until_it_is_restored() {
    let dir = tempfile::tempdir().unwrap();
    let plant_port = free_port();
    let (plant_config, controller_config) = configs(plant_port, free_port());
    let plant_config =
        plant_config.replace(r#"variables = ["u", "y"]"#, r#"variables = ["u", "y", "process.overruns"]"#);
    let plant = Host::start(dir.path(), "plant", &plant_config);
    plant.wait_for_log("zenoh: peer", Duration::from_secs(20));
    let link = Forwarder::start(([127, 0, 0, 1], plant_port).into());
    // The controller reaches the plant host only through the forwarder, and listens nowhere, so
    // the plant host cannot open a second path to it.
    let controller_config = controller_config
        .replace(&format!("connect = [\"{}\"]", endpoint(plant_port)), &format!("connect = [\"{}\"]", link.endpoint()));
    let controller_config = controller_config
        .replace(controller_config.lines().find(|l| l.starts_with("listen = ")).expect("a listen line"), "listen = []");
    let controller = Host::start(dir.path(), "controller", &controller_config);
    let (csv, plant_csv) = (dir.path().join("two_hosts_controller.csv"), dir.path().join("two_hosts_plant.csv"));
    wait_tracking(&controller, &csv, "the loop across the forwarder to track");

    link.cut();
    let cut_at = std::time::Instant::now();
    wait_until(Duration::from_secs(5), "the controller to go to manual", || {
        History::read(&csv).tail(1, &["control.mode"])[0][0] == 0.0
    });
    // Zenoh's default retries (after 1 s, then doubling to 4 s) would come at 1, 3 and 7 s: a
    // link back at 3.5 s would wait 3.5 s for the next; the host's retry is every 0.5 s.
    std::thread::sleep((cut_at + Duration::from_millis(3500)).saturating_duration_since(std::time::Instant::now()));
    assert!(plant.is_running() && controller.is_running(), "both hosts run on while the link is down");
    let held = held_outputs(&csv);
    assert!(!held.is_empty(), "ticks in manual while the link is down");
    assert!(held.iter().all(|&v| v == held[0]) && held[0] > 0.5, "u is held while y is stale: {held:?}");
    assert!(controller.stderr().contains("multicon/two_hosts/y: no fresh value for"), "{}", controller.stderr());

    // Restored: Zenoh connects again within its retry period (host/src/net/settings.rs).
    let connections = link.forwarded();
    // The loop went to auto once at the start already, when the first `y` arrived.
    let back_in_auto = || controller.stderr().matches("loop 'control' back in auto").count();
    let returns_before = back_in_auto();
    link.restore();
    let restored = std::time::Instant::now();
    wait_until(Duration::from_secs(10), "the loop back in auto", || back_in_auto() > returns_before);
    let back = restored.elapsed();
    assert!(back < Duration::from_secs(2), "fresh data {back:?} after the link came back");
    assert!(link.forwarded() > connections, "the new session runs through the forwarder");
    wait_until(Duration::from_secs(30), "the loop to track again", || tracking(&csv));

    // A stalled peer: the controller host stopped for 3 s, then continued.
    signal(&controller, "-STOP");
    std::thread::sleep(Duration::from_secs(3));
    signal(&controller, "-CONT");
    wait_until(Duration::from_secs(30), "the loop to track after the stall", || tracking(&csv));
    assert!(plant.is_running(), "{}", plant.stderr());
    assert_undisturbed(&plant_csv);
}

/// `y` is `remote = true` in the controller's config: a controller host started before its
/// plant host waits in manual with `u` at its initial value (a PI on y = 0 would wind up to
/// its limit in half a second) and refuses the operator's auto until the first `y` arrives;
/// then its loop goes to auto by itself and tracks.
#[test]
fn a_controller_started_before_its_plant_waits_in_manual_without_winding_up() {
    let dir = tempfile::tempdir().unwrap();
    let controller_port = free_port();
    let (plant_config, controller_config) = configs(free_port(), controller_port);
    let controller = Host::start(dir.path(), "controller", &controller_config);
    let csv = dir.path().join("two_hosts_controller.csv");
    wait_until(Duration::from_secs(30), "a second of the controller's ticks", || {
        assert!(controller.is_running(), "{}", controller.stderr());
        History::read(&csv).rows.len() >= 20
    });
    let h = History::read(&csv);
    let (mode, u) = (h.col("control.mode"), h.col("u"));
    let initial_u = h.rows[0][u];
    assert!(h.rows.iter().all(|r| r[mode] == 0.0), "manual from the first row while y never arrived");
    assert!(h.rows.iter().all(|r| r[u] == initial_u), "u held at its initial value {initial_u}: no windup");
    let refused = operator(&["mode", "control", "auto", "--connect", &endpoint(controller_port)]);
    assert!(!refused.status.success(), "auto refused before y ever arrived");
    let why = text(&refused.stderr);
    assert!(why.contains("input 'y' of instance 'pi' is stale"), "{why}");
    assert!(controller.stderr().contains("multicon/two_hosts/y: remote, never received"), "{}", controller.stderr());

    let _plant = Host::start(dir.path(), "plant", &plant_config);
    wait_tracking(&controller, &csv, "the loop to go to auto and track once the plant is there");
    let log = controller.stderr();
    assert!(log.contains("multicon/two_hosts/y: fresh value (the first received)"), "{log}");
    assert!(log.contains("loop 'control' back in auto"), "{log}");
}

/// One value of `u` as the controller host publishes it, read by the documented layout: the
/// quality byte (offset 4: 0 good, 1 stale, 2 bad) and the scalar (offset 32).
fn next_u(
    subscriber: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
) -> (u8, f64) {
    let sample = subscriber.recv_timeout(Duration::from_secs(5)).unwrap().expect("u is published every tick");
    let bytes = sample.payload().to_bytes();
    assert_eq!(bytes.len(), 40, "a scalar value");
    (bytes[4], f64::from_le_bytes(bytes[32..40].try_into().unwrap()))
}

/// While the plant host is gone the controller's PI is held: a reader of `u` on the network
/// gets it with quality stale (and `multicon get` says so), good again once the PI runs; a
/// third host's loop reading `u` goes to manual meanwhile, and back to auto.
#[test]
fn outputs_held_by_a_stale_input_are_published_stale() {
    use zenoh::Wait;
    let Demo { dir, controller_port, plant_config, mut plant, controller, csv } = start_demo();
    let session = multicon_tests::hosts::client_session(&endpoint(controller_port));
    let subscriber = session.declare_subscriber("multicon/two_hosts/u").wait().unwrap();
    let (quality, _) = next_u(&subscriber);
    assert_eq!(quality, 0, "the running PI's u is good");
    let monitor = Host::start(dir.path(), "monitor", &monitor_config(controller_port));
    let monitor_csv = dir.path().join("monitor.csv");
    let monitor_mode = || last_row(&monitor_csv).map(|r| r[2]);
    wait_until(Duration::from_secs(20), "the third host's loop in auto on u", || monitor_mode() == Some(1.0));

    assert!(plant.terminate(Duration::from_secs(10)).success(), "{}", plant.stderr());
    let start = std::time::Instant::now();
    while next_u(&subscriber).0 != 1 {
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "u never arrived stale after the plant host stopped: {}",
            controller.stderr()
        );
    }
    let held: Vec<(u8, f64)> = (0..10).map(|_| next_u(&subscriber)).collect();
    assert!(held.iter().all(|&(q, v)| q == 1 && v == held[0].1), "held u, published stale: {held:?}");
    assert_eq!(History::read(&csv).tail(1, &["control.mode"])[0][0], 0.0, "the loop is in manual");
    let get = operator(&["get", "u", "--connect", &endpoint(controller_port)]);
    assert!(text(&get.stdout).contains(", stale, "), "get reports the held u stale: {}", text(&get.stdout));
    wait_until(Duration::from_secs(5), "the third host's loop to go to manual on the stale u", || {
        monitor_mode() == Some(0.0)
    });

    let _plant = Host::start(dir.path(), "plant-again", &plant_config);
    let start = std::time::Instant::now();
    while next_u(&subscriber).0 != 0 {
        assert!(start.elapsed() < Duration::from_secs(30), "u never good again after the plant host returned");
    }
    wait_tracking(&controller, &csv, "the loop to track again");
    let after: Vec<u8> = (0..10).map(|_| next_u(&subscriber).0).collect();
    assert!(after.iter().all(|&q| q == 0), "u good while the PI runs: {after:?}");
    wait_until(Duration::from_secs(5), "the third host's loop back in auto", || monitor_mode() == Some(1.0));
    assert!(monitor.is_running(), "{}", monitor.stderr());
    assert!(monitor.stderr().contains("input 'u' is stale"), "{}", monitor.stderr());
    // It was fresh but held upstream: the monitor says how a process side would break the cycle.
    assert!(
        monitor.stderr().contains("multicon/two_hosts/u: arrives fresh but its publisher reports it stale"),
        "{}",
        monitor.stderr()
    );
    assert!(monitor.stderr().contains("hold_readers = false"), "{}", monitor.stderr());
}

/// A third host that reads the controller's `u` in a loop of its own (a copy of it).
fn monitor_config(controller_port: u16) -> String {
    format!(
        r#"
[system]
name = "two_hosts"
[run]
clock = "realtime"
[zenoh]
host = "monitor"
listen = []
connect = ["{}"]
stale_after = 4
[[instance]]
name = "copy"
plugin = "sum"
alias = {{ a = "u", y = "u_seen" }}
[[loop]]
name = "watch"
period = "50ms"
tasks = ["copy"]
[variables]
u = 0.0
[[historian]]
file = "monitor.csv"
loop = "watch"
variables = ["u_seen", "watch.mode"]
"#,
        endpoint(controller_port)
    )
}
