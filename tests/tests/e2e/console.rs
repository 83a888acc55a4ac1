//! `multicon console` against a real host: headless (the console's own model, key handling,
//! network thread and drawing, on a `TestBackend`) and in a real terminal (tmux): read a value
//! off the screen, change a parameter by keystrokes, see the change in the host's historian;
//! a host that goes away is shown lost and is found again when it returns.

use multicon::console::app::App;
use multicon::console::feed::Feed;
use multicon::console::model::{Model, Update};
use multicon::console::ui::screen_text;
use multicon::console::{KeyCode, KeyEvent, KeyModifiers};
use multicon::net::operator::Target;
use multicon_tests::hosts::{Host, endpoint, free_port, wait_until};
use multicon_tests::{Csv, multicon_bin};
use std::process::Command;
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

/// A PI loop on a first-order plant, in real time, with a historian of pi.kc and y.
fn system_config(system: &str, host: &str, zenoh: &str, csv: &str) -> String {
    format!(
        r#"
[system]
name = "{system}"

[run]
clock = "realtime"

[zenoh]
host = "{host}"
{zenoh}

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
period = "100ms"
tasks = ["plant", "pi"]

[variables]
sp = {{ value = 1.0, unit = "degC", description = "setpoint" }}

[[historian]]
file = "{csv}"
loop = "main"
variables = ["pi.kc", "y"]
"#
    )
}

fn config(port: u16) -> String {
    system_config("contest", "board", &format!("listen = [\"{}\"]", endpoint(port)), "console.csv")
}

/// The last historian row's pi.kc.
fn recorded_kc(host: &Host) -> Option<f64> {
    recorded_kc_in(host, "console.csv")
}

fn recorded_kc_in(host: &Host, csv: &str) -> Option<f64> {
    multicon_tests::hosts::last_row(&host.dir.join(csv)).map(|row| row[1])
}

fn start(dir: &std::path::Path, port: u16) -> Host {
    let host = Host::start(dir, "board", &config(port));
    host.wait_for_log("zenoh: peer", Duration::from_secs(20));
    host
}

/// The console's pieces, wired as `multicon console` wires them, drawn on a test backend.
struct Headless {
    app: App,
    updates: Receiver<Update>,
    feed: Feed,
}

impl Headless {
    fn open(at: &str) -> Headless {
        let (tx, updates) = std::sync::mpsc::channel();
        let feed = Feed::start(Target::at(at), tx);
        Headless { app: App::new(Model::new("multicon", at, Instant::now())), updates, feed }
    }

    fn screen(&mut self) -> String {
        let now = Instant::now();
        while let Ok(u) = self.updates.try_recv() {
            self.app.apply(u, now);
        }
        screen_text(&self.app, 110, 34, now)
    }

    fn wait_for(&mut self, what: &str, timeout: Duration, ok: impl Fn(&str) -> bool) -> String {
        let mut last = String::new();
        let start = Instant::now();
        while start.elapsed() < timeout {
            last = self.screen();
            if ok(&last) {
                return last;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        panic!("timed out after {timeout:?} waiting for {what}; the screen:\n{last}");
    }

    fn keys(&mut self, keys: &[KeyCode]) {
        for &k in keys {
            for request in self.app.on_key(KeyEvent::new(k, KeyModifiers::NONE)) {
                self.feed.send(request);
            }
        }
    }
}

/// The `│kc ...│` row of the ports table.
fn row<'a>(screen: &'a str, port: &str) -> Option<&'a str> {
    screen.lines().find(|l| l.contains(&format!("│{port} ")))
}

#[test]
fn console_headless_reads_a_value_sets_a_parameter_by_keys_and_follows_a_host_that_goes_and_returns() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let at = endpoint(port);
    let mut host = start(dir.path(), port);
    let mut console = Headless::open(&at);

    // The pid's ports: select it (second instance), go to the ports pane.
    console.wait_for("the host's instances", Duration::from_secs(15), |s| s.contains("pi (pid)"));
    console.keys(&[KeyCode::Down, KeyCode::Tab]);
    let screen = console.wait_for("pi.kc's value", Duration::from_secs(15), |s| {
        row(s, "kc").is_some_and(|r| r.contains("pi.kc") && r.contains(" 1 ") && r.contains("fresh"))
    });
    let main = screen.lines().find(|l| l.contains("contest/board")).expect("the loop row");
    assert!(main.contains("main") && main.contains("auto") && main.contains("0.1 s"), "{screen}");
    assert!(row(&screen, "sp").is_some_and(|r| r.contains("degC") && r.contains("fresh")), "{screen}");

    // kc is the first parameter, after 3 inputs and 3 outputs.
    console.keys(&[KeyCode::Down; 6]);
    assert_eq!(console.app.selected_port().map(|p| p.2.name.clone()).as_deref(), Some("kc"));
    console.keys(&[KeyCode::Enter, KeyCode::Char('2'), KeyCode::Char('.'), KeyCode::Char('5'), KeyCode::Enter]);
    console.keys(&[KeyCode::Char('s')]);
    console.wait_for("the host's answer", Duration::from_secs(10), |s| s.contains("set pi.kc = 2.5"));
    wait_until(Duration::from_secs(10), "pi.kc = 2.5 in the historian", || recorded_kc(&host) == Some(2.5));
    console.wait_for("the new value on screen", Duration::from_secs(10), |s| {
        row(s, "kc").is_some_and(|r| r.contains("2.5") && !r.contains('→'))
    });

    // A value the plugin refuses (u_min above u_max): its reason is shown, nothing changes.
    console.keys(&[KeyCode::Down; 4]);
    assert_eq!(console.app.selected_port().map(|p| p.2.name.clone()).as_deref(), Some("u_min"));
    console.keys(&[KeyCode::Enter, KeyCode::Char('2'), KeyCode::Char('0'), KeyCode::Char('0'), KeyCode::Enter]);
    console.keys(&[KeyCode::Char('s')]);
    let screen = console.wait_for("the refusal", Duration::from_secs(10), |s| s.contains("refused"));
    let reason = "host 'board' refused: pi.u_min: limits must satisfy u_min <= u_max, got u_min = 200, u_max = 100";
    assert!(screen.contains(reason), "{screen}");
    assert!(row(&screen, "u_min").is_some_and(|r| r.contains("0 → 200")), "kept staged for another try:\n{screen}");
    console.keys(&[KeyCode::Char('d')]);
    assert_eq!(recorded_kc(&host), Some(2.5));

    // The host goes away: shown lost, values stale; it returns on the same endpoint: found again.
    host.terminate(Duration::from_secs(10));
    console.wait_for("the host shown lost", Duration::from_secs(15), |s| s.contains("contest/board LOST"));
    console.wait_for("stale values", Duration::from_secs(10), |s| row(s, "kc").is_some_and(|r| r.contains("stale")));
    let _host = start(dir.path(), port);
    let screen = console.wait_for("the host found again", Duration::from_secs(30), |s| {
        !s.contains("LOST") && row(s, "kc").is_some_and(|r| r.contains(" 1 ") && r.contains("fresh"))
    });
    assert!(screen.contains("connected"), "{screen}");
}

#[test]
fn console_shows_the_hosts_of_two_systems_behind_a_router_and_sets_a_parameter_on_the_far_one() {
    let dir = tempfile::tempdir().unwrap();
    let at = endpoint(free_port());
    let hub = Host::start(
        dir.path(),
        "hub",
        &system_config("north", "hub", &format!("mode = \"router\"\nlisten = [\"{at}\"]"), "north.csv"),
    );
    hub.wait_for_log("zenoh: router", Duration::from_secs(20));
    let edge = Host::start(
        dir.path(),
        "edge",
        &system_config("south", "edge", &format!("mode = \"client\"\nconnect = [\"{at}\"]"), "south.csv"),
    );
    edge.wait_for_log("zenoh: client", Duration::from_secs(20));
    let mut console = Headless::open(&at);
    let screen = console.wait_for("both systems' loops", Duration::from_secs(20), |s| {
        s.contains("north/hub") && s.contains("south/edge")
    });
    assert_eq!(screen.matches("pi (pid)").count(), 2, "{screen}");
    // The instances: north/hub's plant, pi, then south/edge's plant, pi.
    console.keys(&[KeyCode::Down, KeyCode::Down, KeyCode::Down, KeyCode::Tab]);
    console.wait_for("the far host's pi.kc", Duration::from_secs(15), |s| {
        s.contains("pi (pid) · loop main · south/edge") && row(s, "kc").is_some_and(|r| r.contains(" 1 "))
    });
    console.keys(&[KeyCode::Down; 6]);
    console.keys(&[KeyCode::Enter, KeyCode::Char('4'), KeyCode::Enter, KeyCode::Char('s')]);
    console.wait_for("the far host's answer", Duration::from_secs(10), |s| s.contains("set pi.kc = 4"));
    wait_until(Duration::from_secs(10), "pi.kc = 4 in south's historian", || {
        recorded_kc_in(&edge, "south.csv") == Some(4.0)
    });
    assert_eq!(recorded_kc_in(&hub, "north.csv"), Some(1.0), "north's pi is another instance");
}

/// A tmux server of our own (its own socket), killed when dropped.
struct Tmux {
    socket: String,
}

impl Tmux {
    fn start(width: u16, height: u16, command: &str) -> Tmux {
        let socket = format!("multicon-test-{}-{}", std::process::id(), free_port());
        let status = Command::new("tmux")
            .args(["-L", &socket, "new-session", "-d", "-x", &width.to_string(), "-y", &height.to_string(), command])
            .env_remove("TMUX")
            .status()
            .expect("tmux (scripts/test installs it)");
        assert!(status.success(), "tmux new-session failed");
        Tmux { socket }
    }

    fn send(&self, keys: &[&str]) {
        let status = Command::new("tmux").args(["-L", &self.socket, "send-keys"]).args(keys).status().unwrap();
        assert!(status.success(), "tmux send-keys {keys:?}");
        // The console reads one key per event; give it time between batches.
        std::thread::sleep(Duration::from_millis(150));
    }

    fn screen(&self) -> String {
        let out = Command::new("tmux").args(["-L", &self.socket, "capture-pane", "-p"]).output().unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    fn wait_for(&self, what: &str, timeout: Duration, ok: impl Fn(&str) -> bool) -> String {
        let start = Instant::now();
        let mut last = String::new();
        while start.elapsed() < timeout {
            last = self.screen();
            if ok(&last) {
                return last;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        panic!("timed out after {timeout:?} waiting for {what} in tmux; the pane:\n{last}");
    }

    fn alive(&self) -> bool {
        Command::new("tmux")
            .args(["-L", &self.socket, "has-session"])
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ =
            Command::new("tmux").args(["-L", &self.socket, "kill-server"]).stderr(std::process::Stdio::null()).status();
    }
}

#[test]
fn console_in_a_real_terminal_sets_a_parameter_and_ends_the_host_run_after_confirmation() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let at = endpoint(port);
    let mut host = start(dir.path(), port);
    let command = format!("{} console --connect {at}", multicon_bin().display());
    let tmux = Tmux::start(110, 36, &command);
    tmux.wait_for("the instances", Duration::from_secs(20), |s| s.contains("pi (pid)"));
    tmux.send(&["Down", "Tab"]);
    tmux.wait_for("pi.kc = 1", Duration::from_secs(15), |s| {
        row(s, "kc").is_some_and(|r| r.contains("pi.kc") && r.contains(" 1 "))
    });
    tmux.send(&["Down", "Down", "Down", "Down", "Down", "Down"]);
    tmux.send(&["Enter"]);
    tmux.send(&["0.75"]);
    tmux.send(&["Enter"]);
    tmux.wait_for("the staged change", Duration::from_secs(5), |s| s.contains("staged: pi.kc = 0.75"));
    tmux.send(&["s"]);
    tmux.wait_for("the host's answer", Duration::from_secs(10), |s| s.contains("set pi.kc = 0.75"));
    wait_until(Duration::from_secs(10), "pi.kc = 0.75 in the historian", || recorded_kc(&host) == Some(0.75));

    // Q asks first; n declines, y ends the host's run (its historian closed complete).
    tmux.send(&["Q"]);
    tmux.wait_for("the question", Duration::from_secs(5), |s| s.contains("End the run of host 'board'"));
    tmux.send(&["n"]);
    tmux.wait_for("the declined question gone", Duration::from_secs(5), |s| !s.contains("End the run of host"));
    assert!(host.is_running());
    tmux.send(&["Q"]);
    tmux.wait_for("the question", Duration::from_secs(5), |s| s.contains("End the run of host 'board'"));
    tmux.send(&["y"]);
    let status = host.wait(Duration::from_secs(10));
    assert!(status.success(), "{}", host.stderr());
    let csv = Csv::read(&dir.path().join("console.csv"));
    assert_eq!(csv.column("pi.kc").last(), Some(&0.75));
    tmux.wait_for("the host shown lost", Duration::from_secs(15), |s| s.contains("LOST"));
    tmux.send(&["q"]);
    wait_until(Duration::from_secs(5), "the console to leave", || !tmux.alive());
}
