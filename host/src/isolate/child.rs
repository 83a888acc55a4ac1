//! A worker process as its parent holds it: the `multicon` executable started in its hidden
//! worker mode, the pipes to it, and its end, always reaped (no zombie outlives a call that saw
//! the process go).

use super::channel::{self, Failure, Inbox};
use crate::ffi::process::{Readiness, set_nonblocking, wait_ready};
use std::fs::File;
use std::io;
use std::os::fd::{AsFd, OwnedFd};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The hidden subcommand that makes `multicon` a worker (see `cli.rs`).
pub const WORKER_COMMAND: &str = "worker";

/// Names the executable to start workers from, over the running one.
pub const WORKER_EXE_VAR: &str = "MULTICON_WORKER_EXE";

/// The executable workers are started from: `explicit` if given, else `MULTICON_WORKER_EXE`,
/// else the running executable (which must be `multicon`: inside `cargo test` it is the test
/// program, so tests name the binary).
pub fn worker_exe(explicit: Option<&Path>) -> io::Result<PathBuf> {
    if let Some(path) = explicit {
        return Ok(path.to_path_buf());
    }
    match std::env::var_os(WORKER_EXE_VAR) {
        Some(path) if !path.is_empty() => Ok(PathBuf::from(path)),
        _ => std::env::current_exe(),
    }
}

/// The command-line flags that give a worker the parent's log level (`-q` errors only, `-v`
/// debug, `-vv` trace; none: info), so a plugin logs alike in process and isolated.
pub fn verbosity_args(level: tracing::level_filters::LevelFilter) -> &'static [&'static str] {
    use tracing::level_filters::LevelFilter;
    if level >= LevelFilter::TRACE {
        &["-vv"]
    } else if level >= LevelFilter::DEBUG {
        &["-v"]
    } else if level >= LevelFilter::INFO {
        &[]
    } else {
        &["-q"]
    }
}

/// A running worker: the process and its two pipes (requests to its standard input, answers
/// from its standard output), the parent's ends non-blocking.
pub struct Worker {
    child: Child,
    requests: File,
    answers: File,
}

impl Worker {
    /// Start `exe worker`; its standard error is the parent's (the plugin's log lines), and it
    /// logs as much as the parent does ([`verbosity_args`]; `RUST_LOG` it inherits anyway).
    pub fn spawn(exe: &Path) -> io::Result<Worker> {
        let mut child = Command::new(exe)
            .args(verbosity_args(tracing::level_filters::LevelFilter::current()))
            .arg(WORKER_COMMAND)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", exe.display())))?;
        let requests = File::from(OwnedFd::from(child.stdin.take().expect("piped")));
        let answers = File::from(OwnedFd::from(child.stdout.take().expect("piped")));
        let worker = Worker { child, requests, answers };
        if let Err(e) = set_nonblocking(worker.requests.as_fd()).and_then(|()| set_nonblocking(worker.answers.as_fd()))
        {
            worker.kill();
            return Err(e);
        }
        Ok(worker)
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Go on sending `frame` from `*sent` until `until` (see [`channel::send`]).
    pub fn send(&mut self, frame: &[u8], sent: &mut usize, until: Instant) -> Result<(), Failure> {
        channel::send(&mut self.requests, frame, sent, Some(until))
    }

    /// The next answer into `inbox`, by `until`.
    pub fn receive(&mut self, inbox: &mut Inbox, until: Instant) -> Result<(), Failure> {
        inbox.receive(&mut self.answers, Some(until))
    }

    /// Kill it (SIGKILL, which it cannot ignore) and reap it: how it ended. A process that has
    /// already died keeps the status it died with. The wait is the kernel's teardown of the
    /// process, which a SIGKILL makes short.
    pub fn kill(mut self) -> Option<ExitStatus> {
        kill_and_reap(&mut self.child)
    }

    /// End it gently: close its requests, so that it destroys its instance and exits, and wait
    /// `grace` at most for that (its answers pipe closes when it exits) before killing it.
    pub fn end(self, grace: Duration) {
        let Worker { mut child, requests, answers } = self;
        drop(requests);
        let _ = wait_ready(answers.as_fd(), Readiness::Readable, grace);
        kill_and_reap(&mut child);
    }
}

fn kill_and_reap(child: &mut Child) -> Option<ExitStatus> {
    let _ = child.kill();
    child.wait().ok()
}

/// How a worker ended, for an error message: "died of SIGSEGV", "exited with status 1".
pub fn describe(status: Option<ExitStatus>) -> String {
    let Some(status) = status else {
        return "ended (its status could not be read)".into();
    };
    if let Some(signal) = status.signal() {
        let core = if status.core_dumped() { " (core dumped)" } else { "" };
        return format!("died of {}{core}", signal_name(signal));
    }
    match status.code() {
        Some(code) => format!("exited with status {code}"),
        None => format!("ended ({status})"),
    }
}

/// A signal's name: the ones a crash or a kill gives by name, others by number.
fn signal_name(signal: i32) -> String {
    let name = match signal {
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGFPE => "SIGFPE",
        libc::SIGILL => "SIGILL",
        libc::SIGTRAP => "SIGTRAP",
        libc::SIGSYS => "SIGSYS",
        libc::SIGKILL => "SIGKILL",
        libc::SIGTERM => "SIGTERM",
        libc::SIGINT => "SIGINT",
        libc::SIGHUP => "SIGHUP",
        libc::SIGQUIT => "SIGQUIT",
        libc::SIGPIPE => "SIGPIPE",
        libc::SIGXCPU => "SIGXCPU",
        _ => return format!("signal {signal}"),
    };
    name.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_worker_is_told_the_parents_log_level() {
        use tracing::level_filters::LevelFilter;
        assert_eq!(verbosity_args(LevelFilter::TRACE), ["-vv"]);
        assert_eq!(verbosity_args(LevelFilter::DEBUG), ["-v"]);
        assert!(verbosity_args(LevelFilter::INFO).is_empty());
        assert_eq!(verbosity_args(LevelFilter::WARN), ["-q"]);
        assert_eq!(verbosity_args(LevelFilter::ERROR), ["-q"]);
        assert_eq!(verbosity_args(LevelFilter::OFF), ["-q"]);
    }

    fn status_of(script: &str) -> ExitStatus {
        Command::new("sh").args(["-c", script]).status().unwrap()
    }

    #[test]
    fn an_ending_is_named_by_its_signal_or_status() {
        assert_eq!(describe(Some(status_of("kill -SEGV $$"))), "died of SIGSEGV");
        assert_eq!(describe(Some(status_of("kill -ABRT $$"))), "died of SIGABRT");
        assert_eq!(describe(Some(status_of("exit 3"))), "exited with status 3");
        assert_eq!(describe(Some(status_of("kill -USR1 $$"))), format!("died of signal {}", libc::SIGUSR1));
    }

    #[test]
    fn the_worker_exe_is_the_explicit_one_first() {
        let explicit = Path::new("/opt/multicon");
        assert_eq!(worker_exe(Some(explicit)).unwrap(), explicit);
    }
}
