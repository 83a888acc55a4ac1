//! Frames over a pipe, with or without a deadline.
//!
//! The parent's pipe ends are non-blocking and it waits only in `poll` with the time left, so
//! a worker that stops answering (or reading) costs it its deadline and no more. The worker's
//! ends block: it has nothing else to do until the next request.

use super::protocol::{MAX_FRAME, Malformed};
use crate::ffi::process::{Readiness, wait_ready};
use std::fs::File;
use std::io::{self, Read, Write};
use std::os::fd::AsFd;
use std::time::Instant;

/// Why a frame did not cross.
#[derive(Debug)]
pub enum Failure {
    /// The deadline passed first.
    TimedOut,
    /// The other end is closed: end of file on a read, `EPIPE` on a write.
    Closed,
    /// What arrived is not a frame of the protocol.
    Malformed(Malformed),
    Io(io::Error),
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::TimedOut => f.write_str("timed out"),
            Failure::Closed => f.write_str("the pipe is closed"),
            Failure::Malformed(m) => m.fmt(f),
            Failure::Io(e) => e.fmt(f),
        }
    }
}

impl From<Malformed> for Failure {
    fn from(m: Malformed) -> Failure {
        Failure::Malformed(m)
    }
}

/// How much a receive reads at once: small frames (a step's) arrive in one read.
const CHUNK: usize = 4096;

/// Receives frames into a buffer kept from one to the next (no allocation once it has grown
/// to the largest frame).
#[derive(Default)]
pub struct Inbox {
    data: Vec<u8>,
    /// Bytes of the frame being received so far (a receive that timed out goes on from here).
    filled: usize,
    /// Length of the last frame received.
    len: usize,
}

impl Inbox {
    /// The last frame received, without its length.
    pub fn frame(&self) -> &[u8] {
        &self.data[4..4 + self.len]
    }

    /// Forget a frame partly received (its sender is gone).
    pub fn reset(&mut self) {
        self.filled = 0;
    }

    /// Read one frame from `from`, waiting until `until` at most (`None`: `from` blocks and
    /// there is no deadline); after `TimedOut` the next call goes on with the same frame. The
    /// sender sends nothing after a frame until it is answered, so bytes beyond it are a
    /// broken protocol.
    pub fn receive(&mut self, from: &mut File, until: Option<Instant>) -> Result<(), Failure> {
        loop {
            let filled = self.filled;
            let need = if filled < 4 { 4 } else { 4 + frame_len(&self.data)? };
            if filled >= need {
                self.filled = 0;
                if filled > need {
                    return Err(Malformed("bytes after the message").into());
                }
                self.len = need - 4;
                return Ok(());
            }
            if self.data.len() < need.max(CHUNK) {
                self.data.resize(need.max(CHUNK), 0);
            }
            match from.read(&mut self.data[filled..]) {
                Ok(0) => return Err(Failure::Closed),
                Ok(n) => self.filled += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => wait(from, Readiness::Readable, until)?,
                Err(e) => return Err(Failure::Io(e)),
            }
        }
    }
}

/// The length a frame's first four bytes give, checked against [`MAX_FRAME`].
fn frame_len(data: &[u8]) -> Result<usize, Failure> {
    let len = u32::from_le_bytes(data[..4].try_into().expect("4 bytes")) as usize;
    if len == 0 || len > MAX_FRAME {
        return Err(Malformed("a frame of impossible length").into());
    }
    Ok(len)
}

/// Write `frame[*sent..]` to `to`, advancing `*sent`, until all of it is written or `until`
/// passes (then `TimedOut`, and a later call may go on where this one stopped).
pub fn send(to: &mut File, frame: &[u8], sent: &mut usize, until: Option<Instant>) -> Result<(), Failure> {
    while *sent < frame.len() {
        match to.write(&frame[*sent..]) {
            Ok(0) => return Err(Failure::Closed),
            Ok(n) => *sent += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => wait(to, Readiness::Writable, until)?,
            Err(e) if e.kind() == io::ErrorKind::BrokenPipe => return Err(Failure::Closed),
            Err(e) => return Err(Failure::Io(e)),
        }
    }
    Ok(())
}

/// Wait for `file` to be ready until `until`; `TimedOut` once it has passed.
fn wait(file: &File, what: Readiness, until: Option<Instant>) -> Result<(), Failure> {
    let Some(until) = until else {
        // Without a deadline the descriptor blocks and never says WouldBlock.
        return Err(Failure::Io(io::ErrorKind::WouldBlock.into()));
    };
    let left = until.saturating_duration_since(Instant::now());
    if left.is_zero() {
        return Err(Failure::TimedOut);
    }
    wait_ready(file.as_fd(), what, left).map(drop).map_err(Failure::Io)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::isolate::protocol::{begin, finish, put_values};
    use std::time::Duration;

    fn pipe() -> (File, File) {
        let (r, w) = std::io::pipe().unwrap();
        (File::from(std::os::fd::OwnedFd::from(r)), File::from(std::os::fd::OwnedFd::from(w)))
    }

    fn nonblocking(f: &File) {
        crate::ffi::process::set_nonblocking(f.as_fd()).unwrap();
    }

    #[test]
    fn a_frame_crosses_whole_and_the_buffer_is_kept() {
        let (mut r, mut w) = pipe();
        let mut frame = Vec::new();
        begin(&mut frame, 7);
        put_values(&mut frame, &[1.5; 1000]);
        finish(&mut frame);
        let mut sent = 0;
        send(&mut w, &frame, &mut sent, None).unwrap();
        let mut inbox = Inbox::default();
        inbox.receive(&mut r, None).unwrap();
        assert_eq!(inbox.frame(), &frame[4..]);
        let capacity = inbox.data.capacity();
        send(&mut w, &frame, &mut 0, None).unwrap();
        inbox.receive(&mut r, None).unwrap();
        assert_eq!((inbox.frame(), inbox.data.capacity()), (&frame[4..], capacity));
    }

    #[test]
    fn nothing_to_read_times_out_at_the_deadline() {
        let (mut r, _w) = pipe();
        nonblocking(&r);
        let start = Instant::now();
        let err = Inbox::default().receive(&mut r, Some(start + Duration::from_millis(30))).unwrap_err();
        assert!(matches!(err, Failure::TimedOut), "{err:?}");
        assert!(start.elapsed() >= Duration::from_millis(30));
    }

    #[test]
    fn a_closed_writer_or_reader_is_closed() {
        let (mut r, w) = pipe();
        drop(w);
        assert!(matches!(Inbox::default().receive(&mut r, None), Err(Failure::Closed)));
        let (r, mut w) = pipe();
        drop(r);
        assert!(matches!(send(&mut w, &[1, 0, 0, 0, 9], &mut 0, None), Err(Failure::Closed)));
    }

    #[test]
    fn a_full_pipe_times_out_and_the_send_goes_on_later() {
        let (mut r, mut w) = pipe();
        nonblocking(&w);
        let mut frame = Vec::new();
        begin(&mut frame, 7);
        put_values(&mut frame, &vec![0.25; 1 << 16]); // 512 KiB: more than a pipe holds
        finish(&mut frame);
        let mut sent = 0;
        let err = send(&mut w, &frame, &mut sent, Some(Instant::now() + Duration::from_millis(20))).unwrap_err();
        assert!(matches!(err, Failure::TimedOut), "{err:?}");
        assert!(sent > 0 && sent < frame.len(), "{sent}");
        let reader = std::thread::spawn(move || {
            let mut inbox = Inbox::default();
            inbox.receive(&mut r, None).unwrap();
            inbox.frame().to_vec()
        });
        send(&mut w, &frame, &mut sent, Some(Instant::now() + Duration::from_secs(60))).unwrap();
        assert_eq!(reader.join().unwrap(), &frame[4..]);
    }

    #[test]
    fn garbage_is_malformed() {
        let (mut r, mut w) = pipe();
        w.write_all(&[0, 0, 0, 0]).unwrap();
        assert!(matches!(Inbox::default().receive(&mut r, None), Err(Failure::Malformed(_))));
        let (mut r, mut w) = pipe();
        w.write_all(&[1, 0, 0, 0, 5, 6]).unwrap();
        assert!(matches!(Inbox::default().receive(&mut r, None), Err(Failure::Malformed(_))));
    }
}
