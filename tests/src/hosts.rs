//! Running `multicon` hosts as child processes for the Zenoh tests: free loopback ports, hosts
//! that are killed when dropped, operator commands, bounded waits.

use crate::multicon_bin;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// A TCP port on 127.0.0.1 that nothing listens on right now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").expect("bind 127.0.0.1:0").local_addr().unwrap().port()
}

/// `tcp/127.0.0.1:<port>`.
pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// A Zenoh client session to a host listening at `at`, as the operator commands open.
pub fn client_session(at: &str) -> zenoh::Session {
    let mode = multicon::settings::zenoh::SessionMode::Client;
    let config = multicon::settings::zenoh::session_config(mode, &[], &[at.to_string()]).unwrap();
    zenoh::open(config).wait().expect("a client session to the host")
}

/// Poll `ready` every 20 ms until it is true; panic with `what` after `timeout`.
pub fn wait_until(timeout: Duration, what: &str, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < timeout, "timed out after {timeout:?} waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A `multicon run` child process; killed on drop. Its stdout and stderr go to files.
pub struct Host {
    child: Option<Child>,
    pub dir: PathBuf,
    name: String,
}

impl Host {
    /// Write `config` to `dir/<name>.toml` and run it.
    pub fn start(dir: &Path, name: &str, config: &str) -> Host {
        Host::start_with(dir, name, config, &[])
    }

    /// The same with more options for `multicon run` (e.g. `-v` for debug lines).
    pub fn start_with(dir: &Path, name: &str, config: &str, options: &[&str]) -> Host {
        let file = dir.join(format!("{name}.toml"));
        std::fs::write(&file, config).expect("write config");
        let out = std::fs::File::create(dir.join(format!("{name}.stdout"))).unwrap();
        let err = std::fs::File::create(dir.join(format!("{name}.stderr"))).unwrap();
        let child = Command::new(multicon_bin())
            .arg("run")
            .args(options)
            .arg(&file)
            .current_dir(dir)
            .env_remove("RUST_LOG")
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .expect("start multicon run");
        Host { child: Some(child), dir: dir.to_path_buf(), name: name.into() }
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().expect("running").id()
    }

    pub fn stderr(&self) -> String {
        std::fs::read_to_string(self.dir.join(format!("{}.stderr", self.name))).unwrap_or_default()
    }

    pub fn stdout(&self) -> String {
        std::fs::read_to_string(self.dir.join(format!("{}.stdout", self.name))).unwrap_or_default()
    }

    /// Wait until the log says `text` (e.g. that the Zenoh link is up).
    pub fn wait_for_log(&self, text: &str, timeout: Duration) {
        wait_until(timeout, &format!("'{text}' in the log of {}", self.name), || {
            assert!(self.is_running(), "{} exited:\n{}", self.name, self.stderr());
            self.stderr().contains(text)
        });
    }

    /// Alive, and not a zombie waiting to be reaped.
    pub fn is_running(&self) -> bool {
        let pid = self.child.as_ref().expect("not waited for yet").id();
        std::fs::read_to_string(format!("/proc/{pid}/status"))
            .is_ok_and(|s| !s.lines().any(|l| l.starts_with("State:") && l.contains('Z')))
    }

    /// SIGTERM, then wait (at most `timeout`) for the exit status.
    pub fn terminate(&mut self, timeout: Duration) -> std::process::ExitStatus {
        let pid = self.pid().to_string();
        let _ = Command::new("kill").args(["-TERM", &pid]).status();
        self.wait(timeout)
    }

    /// Wait for the process to end by itself (e.g. after `multicon quit`).
    pub fn wait(&mut self, timeout: Duration) -> std::process::ExitStatus {
        let child = self.child.as_mut().expect("running");
        let start = Instant::now();
        loop {
            if let Some(status) = child.try_wait().expect("try_wait") {
                self.child = None;
                return status;
            }
            assert!(start.elapsed() < timeout, "{} did not exit within {timeout:?}:\n{}", self.name, self.stderr());
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Host {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Run an operator command (`multicon ls ...`) with a time limit.
pub fn operator(args: &[&str]) -> Output {
    let child = Command::new(multicon_bin())
        .args(args)
        .env_remove("RUST_LOG")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run multicon");
    wait_output(child, Duration::from_secs(20), &args.join(" "))
}

/// Collect a child's output, killing it if it runs past `timeout`.
pub fn wait_output(mut child: Child, timeout: Duration, what: &str) -> Output {
    let start = Instant::now();
    while child.try_wait().expect("try_wait").is_none() {
        if start.elapsed() > timeout {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!("`{what}` ran past {timeout:?}:\n{}", String::from_utf8_lossy(&out.stderr));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().expect("output")
}

/// The last complete row of a historian file that a running host is still writing, or None
/// before its first row.
pub fn last_row(csv: &Path) -> Option<Vec<f64>> {
    let text = std::fs::read_to_string(csv).unwrap_or_default();
    let complete: Vec<&str> = text.split_inclusive('\n').filter(|l| l.ends_with('\n')).skip(1).collect();
    complete.last().map(|l| l.trim_end().split(',').map(|v| v.parse().expect("a number")).collect())
}

pub fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}
