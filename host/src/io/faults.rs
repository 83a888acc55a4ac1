//! Faults the emulator injects on command, one line each on its standard input:
//!
//! ```text
//! timeout N     answer none of the next N requests (writes are still applied)
//! crc N         answer the next N with a corrupted CRC
//! garbage N     answer the next N with noise instead of a reply
//! noise N       send noise bytes before each of the next N (otherwise valid) replies
//! junk N        answer the next N with the reply's unit and function, then junk
//! cut N         send only the first half of each of the next N replies
//! exception N   refuse the next N with exception 4 (slave device failure), applying nothing
//! unplug S      close the port for S seconds, then open it again (a pseudo-terminal comes
//!               back at the same link, as a USB adapter comes back at the same udev name)
//! clear         cancel the faults still armed
//! ```

use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    Timeout,
    Crc,
    Garbage,
    Noise,
    Junk,
    Cut,
    Exception,
}

impl FaultKind {
    pub const fn name(self) -> &'static str {
        match self {
            FaultKind::Timeout => "timeout",
            FaultKind::Crc => "crc",
            FaultKind::Garbage => "garbage",
            FaultKind::Noise => "noise",
            FaultKind::Junk => "junk",
            FaultKind::Cut => "cut",
            FaultKind::Exception => "exception",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    Inject(FaultKind, u32),
    Unplug(Duration),
    Clear,
}

pub fn parse(line: &str) -> Result<Command, String> {
    let words: Vec<&str> = line.split_whitespace().collect();
    let count = |w: Option<&&str>| -> Result<u32, String> {
        w.ok_or("a count is missing")?.parse::<u32>().map_err(|e| format!("count: {e}"))
    };
    let kind = match words.first() {
        Some(&"timeout") => FaultKind::Timeout,
        Some(&"crc") => FaultKind::Crc,
        Some(&"garbage") => FaultKind::Garbage,
        Some(&"noise") => FaultKind::Noise,
        Some(&"junk") => FaultKind::Junk,
        Some(&"cut") => FaultKind::Cut,
        Some(&"exception") => FaultKind::Exception,
        Some(&"unplug") => {
            let seconds: f64 =
                words.get(1).ok_or("unplug needs seconds")?.parse().map_err(|e| format!("seconds: {e}"))?;
            return Duration::try_from_secs_f64(seconds).map(Command::Unplug).map_err(|e| format!("seconds: {e}"));
        }
        Some(&"clear") => return Ok(Command::Clear),
        _ => {
            return Err(format!(
                "unknown command '{line}' (timeout, crc, garbage, noise, junk, cut, exception N; unplug S; clear)"
            ));
        }
    };
    Ok(Command::Inject(kind, count(words.get(1))?))
}

/// The faults armed, used up one request at a time.
#[derive(Debug, Default)]
pub struct Injector {
    armed: Option<(FaultKind, u32)>,
}

impl Injector {
    pub fn arm(&mut self, kind: FaultKind, count: u32) {
        self.armed = (count > 0).then_some((kind, count));
    }

    pub fn clear(&mut self) {
        self.armed = None;
    }

    /// The fault for the next request, if one is armed; the second value is true when this
    /// one was the last.
    pub fn next_fault(&mut self) -> Option<(FaultKind, bool)> {
        let (kind, left) = self.armed.as_mut()?;
        let kind = *kind;
        *left -= 1;
        let last = *left == 0;
        if last {
            self.armed = None;
        }
        Some((kind, last))
    }
}

/// What goes on the line in place of an honest `reply`: `None` is silence.
pub fn mangle(fault: Option<FaultKind>, mut reply: Vec<u8>) -> Option<Vec<u8>> {
    match fault {
        None | Some(FaultKind::Exception) => Some(reply),
        Some(FaultKind::Timeout) => None,
        Some(FaultKind::Crc) => {
            if let Some(last) = reply.last_mut() {
                *last ^= 0x5a;
            }
            Some(reply)
        }
        // Noise of the reply's length that starts with no unit address the master expects.
        Some(FaultKind::Garbage) => Some(reply.iter().map(|b| b ^ 0xa5).collect()),
        // 0 (broadcast) and 248-255 are no slave's address, so the noise never looks like a
        // reply's start.
        Some(FaultKind::Noise) => Some(NOISE.iter().copied().chain(reply).collect()),
        // The header the master waits for, then the rest scrambled (the length byte included).
        Some(FaultKind::Junk) => {
            reply.iter_mut().skip(2).for_each(|b| *b ^= 0xa5);
            Some(reply)
        }
        Some(FaultKind::Cut) => {
            reply.truncate(reply.len() / 2);
            Some(reply)
        }
    }
}

/// What `noise` sends before a reply.
pub const NOISE: [u8; 3] = [0x00, 0xff, 0xfe];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_parse_and_nonsense_is_refused() {
        assert_eq!(parse("crc 3"), Ok(Command::Inject(FaultKind::Crc, 3)));
        assert_eq!(parse("  timeout 1 "), Ok(Command::Inject(FaultKind::Timeout, 1)));
        assert_eq!(parse("unplug 1.5"), Ok(Command::Unplug(Duration::from_millis(1500))));
        assert_eq!(parse("clear"), Ok(Command::Clear));
        assert_eq!(parse("noise 2"), Ok(Command::Inject(FaultKind::Noise, 2)));
        assert_eq!(parse("junk 1"), Ok(Command::Inject(FaultKind::Junk, 1)));
        assert_eq!(parse("cut 5"), Ok(Command::Inject(FaultKind::Cut, 5)));
        for bad in ["", "crc", "crc -1", "unplug", "unplug -2", "melt 3"] {
            assert!(parse(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn armed_faults_are_used_up_one_request_at_a_time() {
        let mut i = Injector::default();
        assert_eq!(i.next_fault(), None);
        i.arm(FaultKind::Garbage, 2);
        assert_eq!(i.next_fault(), Some((FaultKind::Garbage, false)));
        assert_eq!(i.next_fault(), Some((FaultKind::Garbage, true)));
        assert_eq!(i.next_fault(), None);
        i.arm(FaultKind::Crc, 5);
        i.clear();
        assert_eq!(i.next_fault(), None);
    }

    #[test]
    fn mangled_replies_differ_as_each_fault_says() {
        let reply = vec![1, 4, 2, 0, 7, 0x12, 0x34];
        assert_eq!(mangle(None, reply.clone()), Some(reply.clone()));
        assert_eq!(mangle(Some(FaultKind::Timeout), reply.clone()), None);
        let crc = mangle(Some(FaultKind::Crc), reply.clone()).unwrap();
        assert_eq!((&crc[..6], crc[6] != reply[6]), (&reply[..6], true));
        let noise = mangle(Some(FaultKind::Garbage), reply.clone()).unwrap();
        assert_ne!(noise[0], reply[0]);
        let prefixed = mangle(Some(FaultKind::Noise), reply.clone()).unwrap();
        assert_eq!((&prefixed[..3], &prefixed[3..]), (&NOISE[..], &reply[..]));
        let junk = mangle(Some(FaultKind::Junk), reply.clone()).unwrap();
        assert_eq!((&junk[..2], junk.len()), (&reply[..2], reply.len()));
        assert!(junk[2..].iter().zip(&reply[2..]).all(|(j, r)| j != r));
        assert_eq!(mangle(Some(FaultKind::Cut), reply.clone()).unwrap(), &reply[..3]);
    }
}
