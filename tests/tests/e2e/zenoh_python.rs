//! Values read and written from Python (the eclipse-zenoh package) against a running host: the
//! wire format and the command protocol are usable from another language.

use multicon_tests::hosts::{Host, endpoint, free_port, text, wait_output};
use multicon_tests::workspace_root;
use std::process::{Command, Stdio};
use std::time::Duration;

fn config(port: u16) -> String {
    format!(
        r#"
[system]
name = "pytest"

[run]
clock = "realtime"

[zenoh]
host = "pyhost"
listen = ["{}"]

[[instance]]
name = "copy"
plugin = "sum"
params = {{ kb = 0.0 }}
alias = {{ a = "sp", y = "sp_copy" }}

[[instance]]
name = "plant"
plugin = "tf"
params = {{ num = [0.0, 0.1], den = [1.0, -0.9] }}
alias = {{ u = "sp_copy", y = "y" }}

[[loop]]
name = "main"
period = "50ms"
tasks = ["copy", "plant"]

[variables]
sp = 1.0
gains = [[0.0, 0.0], [0.0, 0.0]]
enable = false
weights = [0.0, 0.0, 0.0]
filter = {{ num = [0.0], den = [1.0, 0.0] }}
"#,
        endpoint(port)
    )
}

/// The Python interpreter, with eclipse-zenoh importable: a clear failure otherwise.
fn python() -> String {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let probe = Command::new(&python).args(["-c", "import zenoh"]).output();
    match probe {
        Ok(out) if out.status.success() => python,
        Ok(out) => panic!(
            "this test needs the Python package eclipse-zenoh: pip install eclipse-zenoh==1.10.2 ({python}: {})",
            text(&out.stderr).trim()
        ),
        Err(e) => panic!("this test needs {python} with eclipse-zenoh (pip install eclipse-zenoh==1.10.2): {e}"),
    }
}

#[test]
fn python_reads_and_writes_values_and_commands_a_running_host() {
    let python = python();
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let host = Host::start(dir.path(), "pyhost", &config(port));
    host.wait_for_log("zenoh: peer", Duration::from_secs(20));
    let script = workspace_root().join("tests/python/zenoh_client.py");
    let child = Command::new(&python)
        .arg(&script)
        .args(["--connect", &endpoint(port), "--system", "pytest", "--host", "pyhost"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run python");
    let out = wait_output(child, Duration::from_secs(60), "zenoh_client.py");
    assert!(
        out.status.success(),
        "python client failed:\n{}\n{}\nhost log:\n{}",
        text(&out.stdout),
        text(&out.stderr),
        host.stderr()
    );
    assert!(text(&out.stdout).contains("python client: 12 checks passed"), "{}", text(&out.stdout));
    // The host said why it refused the bad payloads, with their key, and went on.
    let log = host.stderr();
    assert!(log.contains("multicon/pytest/sp: malformed value ignored: 11 bytes is shorter"), "{log}");
    assert!(log.contains("multicon/pytest/sp: 'sp' is a scalar, got a vector[2]; ignored"), "{log}");
    assert!(host.is_running(), "the host must go on after bad input:\n{log}");
}
