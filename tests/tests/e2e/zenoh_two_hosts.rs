//! Two hosts as separate processes, linked over TCP on loopback, run the shipped two-host demo
//! (configs/two_hosts_*.toml): the plant host runs the process in real time, the controller
//! host closes the loop through Zenoh and tracks its setpoint. Stopping the plant host cuts the
//! link: the controller's `y` goes stale, its loop goes to manual with `u` held (and the
//! operator's auto is refused); when the plant host is back, the loop returns to auto and
//! tracks again.

use multicon_tests::hosts::{Host, endpoint, free_port, operator, text, wait_until};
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

#[test]
fn a_loop_closed_across_two_processes_tracks_and_holds_while_the_link_is_cut() {
    let dir = tempfile::tempdir().unwrap();
    let controller_port = free_port();
    let (plant_config, controller_config) = configs(free_port(), controller_port);
    let mut plant = Host::start(dir.path(), "plant", &plant_config);
    plant.wait_for_log("zenoh: peer", Duration::from_secs(20));
    let controller = Host::start(dir.path(), "controller", &controller_config);
    let csv = dir.path().join("two_hosts_controller.csv");
    wait_until(Duration::from_secs(30), "the loop across two processes to track its setpoint", || {
        assert!(controller.is_running(), "{}", controller.stderr());
        tracking(&csv)
    });
    // The plant host ran on the controller's valve: its own history has it.
    let plant_history = History::read(&dir.path().join("two_hosts_plant.csv"));
    let last = plant_history.tail(1, &["u", "y"])[0].clone();
    assert!(last[0] > 0.5 && (last[1] - 1.0).abs() < 0.05, "plant saw u, y = {last:?}");

    // Cut the link: stop the plant host.
    assert!(plant.terminate(Duration::from_secs(10)).success(), "{}", plant.stderr());
    wait_until(Duration::from_secs(5), "the controller to go to manual", || {
        History::read(&csv).tail(1, &["control.mode"])[0][0] == 0.0
    });
    std::thread::sleep(Duration::from_millis(500));
    let h = History::read(&csv);
    let (mode, u) = (h.col("control.mode"), h.col("u"));
    let held: Vec<f64> = h.rows.iter().filter(|r| r[mode] == 0.0).map(|r| r[u]).collect();
    assert!(held.len() >= 8, "half a second in manual is 10 ticks, got {}", held.len());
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
    wait_until(Duration::from_secs(30), "the loop to return to auto and track again", || {
        assert!(controller.is_running(), "{}", controller.stderr());
        tracking(&csv)
    });
    let log = controller.stderr();
    assert!(log.contains("multicon/two_hosts/y: fresh value again"), "{log}");
    assert!(log.contains("loop 'control' back in auto"), "{log}");
}
