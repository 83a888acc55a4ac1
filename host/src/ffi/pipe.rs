//! Ending the process as a Unix tool does when the reader of its standard output goes away.
//!
//! Rust ignores `SIGPIPE`, so a write to a closed pipe is an `EPIPE` error (and `println!`
//! panics on it). Network code needs that: a peer's closed socket must not kill a running host.
//! Standard output is different: when `multicon ls | head` has read its lines, the tool should
//! stop quietly, and the shell should see the status a tool killed by `SIGPIPE` has (128 + 13).

/// Die of `SIGPIPE` with its default action, as a tool that never ignored it would.
pub fn die_of_broken_pipe() -> ! {
    // SAFETY: restoring a signal's default action and raising it in this process are plain
    // syscalls with no memory arguments; nothing runs after the signal ends the process.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        libc::raise(libc::SIGPIPE);
    }
    // Only reached if the signal were blocked: end with the status the shell would report.
    std::process::exit(128 + libc::SIGPIPE)
}
