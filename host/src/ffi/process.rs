//! The system calls an isolated instance needs that std does not offer: waiting on a pipe with
//! a time limit, making a pipe end non-blocking, and moving a worker's standard streams out of
//! the way of its protocol pipes. Each is a thin wrapper; `crate::isolate` builds on them.

use std::io;
use std::os::fd::{AsRawFd, BorrowedFd};
use std::time::Duration;

/// What to wait for on a file descriptor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Readiness {
    /// Data to read, or the other end closed (a read then returns 0).
    Readable,
    /// Room to write, or the other end closed (a write then fails with `EPIPE`).
    Writable,
}

/// Wait until `fd` is ready as `what` says, for at most `timeout`; `Ok(false)` when the time
/// ran out or a signal interrupted the wait (the caller recomputes its time left and asks
/// again). A closed other end counts as ready: the read or write that follows reports it.
pub fn wait_ready(fd: BorrowedFd<'_>, what: Readiness, timeout: Duration) -> io::Result<bool> {
    let events = match what {
        Readiness::Readable => libc::POLLIN,
        Readiness::Writable => libc::POLLOUT,
    };
    // Rounded up: a wait of 0.2 ms must not become a non-blocking check that spins.
    let ms = timeout.as_micros().div_ceil(1000).min(i32::MAX as u128) as i32;
    let mut pollfd = libc::pollfd { fd: fd.as_raw_fd(), events, revents: 0 };
    // SAFETY: `pollfd` is one valid, writable pollfd and the count says one; `fd` is borrowed
    // open for the call.
    let n = unsafe { libc::poll(&mut pollfd, 1, ms) };
    if n < 0 {
        let e = io::Error::last_os_error();
        return if e.kind() == io::ErrorKind::Interrupted { Ok(false) } else { Err(e) };
    }
    Ok(n > 0)
}

/// Block until every writer of the pipe `fd` reads from has closed it (`POLLHUP`), without
/// reading: a worker's watchdog thread learns so that its parent is gone while the worker's
/// main thread may be stuck in a plugin.
pub fn wait_hangup(fd: BorrowedFd<'_>) -> io::Result<()> {
    loop {
        // No events asked for: only POLLHUP and POLLERR, which poll always reports, wake it.
        let mut pollfd = libc::pollfd { fd: fd.as_raw_fd(), events: 0, revents: 0 };
        // SAFETY: as in `wait_ready`; -1 waits without a time limit.
        let n = unsafe { libc::poll(&mut pollfd, 1, -1) };
        if n > 0 {
            return Ok(());
        }
        let e = io::Error::last_os_error();
        if n < 0 && e.kind() != io::ErrorKind::Interrupted {
            return Err(e);
        }
    }
}

/// Make reads and writes on `fd` return `WouldBlock` instead of waiting, so that a caller with
/// a deadline waits only in [`wait_ready`].
pub fn set_nonblocking(fd: BorrowedFd<'_>) -> io::Result<()> {
    // SAFETY: F_GETFL and F_SETFL on a borrowed open descriptor take and return plain ints.
    let flags = unsafe { libc::fcntl(fd.as_raw_fd(), libc::F_GETFL) };
    if flags < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: as above.
    if unsafe { libc::fcntl(fd.as_raw_fd(), libc::F_SETFL, flags | libc::O_NONBLOCK) } < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}

/// Point descriptor `target` (0, 1: a standard stream) at what `source` refers to, closing
/// what `target` referred to before. A worker moves its protocol pipes to private descriptors
/// first, then sends its standard output to standard error (a plugin that prints must not
/// write into the protocol) and reads its standard input from /dev/null.
pub fn redirect(source: BorrowedFd<'_>, target: i32) -> io::Result<()> {
    // SAFETY: dup2 on a borrowed open descriptor; `target` is a standard stream's number,
    // which this process owns and whose previous file nothing in Rust holds a handle to
    // (std's stdin/stdout handles use the number, not a file of their own).
    if unsafe { libc::dup2(source.as_raw_fd(), target) } < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}
