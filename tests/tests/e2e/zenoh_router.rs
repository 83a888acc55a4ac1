//! A router and a client-mode host as separate processes: the router host listens, the client
//! host connects to it and nowhere else. Values flow both ways through the router, and an
//! operator command that reaches the router is carried on to the client host.

use crate::zenoh_pool::{CONSUMER, PUBLISHER};
use multicon_tests::hosts::{Host, endpoint, free_port, last_row, operator, text, wait_until};
use std::time::Duration;

/// The pool test's publishing host as a router that also records what the client writes.
fn router_config(at: &str) -> String {
    let historian =
        "followed = 0.0\n\n[[historian]]\nfile = \"hub.csv\"\nloop = \"main\"\nvariables = [\"level\", \"followed\"]\n";
    PUBLISHER.replace("[zenoh]\n", "[zenoh]\nmode = \"router\"\n").replace("ENDPOINT", at) + historian
}

/// The pool test's following host in client mode: it connects to the router only.
fn client_config(at: &str) -> String {
    CONSUMER.replace("[zenoh]\n", "[zenoh]\nmode = \"client\"\n").replace("ENDPOINT", at)
}

#[test]
fn a_client_host_linked_through_a_router_host_exchanges_values_and_takes_commands() {
    let dir = tempfile::tempdir().unwrap();
    let at = endpoint(free_port());
    let router = Host::start(dir.path(), "hub", &router_config(&at));
    router.wait_for_log(&format!("zenoh: router on [\"{at}\"]"), Duration::from_secs(20));
    let client = Host::start(dir.path(), "edge", &client_config(&at));
    client.wait_for_log(&format!("zenoh: client on [], connecting to [\"{at}\"]"), Duration::from_secs(20));
    let (router_csv, client_csv) = (dir.path().join("hub.csv"), dir.path().join("sink.csv"));

    // Router to client: the client's loop follows the router's ramp (followed = 1 · level).
    wait_until(Duration::from_secs(20), "the client host to follow the router's level", || {
        assert!(client.is_running(), "{}", client.stderr());
        last_row(&client_csv).is_some_and(|r| r[1] > 0.1 && r[2] == r[1])
    });
    // Client to router: the router host records what the client wrote.
    wait_until(Duration::from_secs(10), "the router host to receive followed", || {
        last_row(&router_csv).is_some_and(|r| r[2] > 0.1 && r[2] <= r[1])
    });

    // The operator reaches both hosts through the router; `set` goes on to the client host.
    let ls = operator(&["ls", "--connect", &at]);
    let listing = text(&ls.stdout);
    assert!(ls.status.success(), "{}", text(&ls.stderr));
    for host in ["host 'source' of system 'pool'", "host 'sink' of system 'pool'"] {
        assert!(listing.contains(host), "{host} in\n{listing}");
    }
    let set = operator(&["set", "follow.ka", "3", "--connect", &at]);
    assert!(set.status.success(), "{}", text(&set.stderr));
    wait_until(Duration::from_secs(5), "the client host to run with ka = 3", || {
        last_row(&client_csv).is_some_and(|r| r[1] > 0.1 && r[2] == 3.0 * r[1])
    });
    assert!(client.stderr().contains("operator: set follow.ka = 3"), "{}", client.stderr());
    assert!(router.is_running(), "{}", router.stderr());
}
