//! The serial port: opening it with a line's settings, and reading one frame off it. Modbus
//! RTU has no length field or frame marker, so the caller says, from the bytes so far, how long
//! the frame is; reading stops there, at bytes that start no frame, or when time is up: a frame
//! must start by a deadline, and once started it gets the time a whole frame takes, so a frame
//! that begins just before the deadline is not cut in two.

use serialport::{ClearBuffer, DataBits, FlowControl, Parity, SerialPort, StopBits, TTYPort};
use std::io::{Read, Write};
use std::time::{Duration, Instant};

/// Allowed on top of a frame's wire time between its first and last byte.
pub const FRAME_LATENCY: Duration = Duration::from_millis(20);

/// How a serial line is set up.
#[derive(Debug, Clone, PartialEq)]
pub struct LineSettings {
    pub path: String,
    pub baud: u32,
    pub parity: Parity,
    pub data_bits: DataBits,
    pub stop_bits: StopBits,
}

impl LineSettings {
    /// Time one character takes on the wire (start bit, data, parity, stop bits).
    pub fn char_time(&self) -> Duration {
        let data = bits(self.data_bits);
        let parity = u32::from(self.parity != Parity::None);
        let stop = if self.stop_bits == StopBits::Two { 2 } else { 1 };
        Duration::from_secs_f64(f64::from(1 + data + parity + stop) / f64::from(self.baud.max(1)))
    }

    /// The longest a frame takes once it has started: 256 characters, plus the latency of a
    /// USB adapter or a pseudo-terminal delivering in bursts.
    pub fn frame_time(&self) -> Duration {
        self.frame_time_of(256)
    }

    /// The longest a frame of `chars` characters takes once it has started.
    pub fn frame_time_of(&self, chars: u32) -> Duration {
        self.char_time() * chars + FRAME_LATENCY
    }

    /// `8N1`-style summary, for logs.
    pub fn describe(&self) -> String {
        let parity = match self.parity {
            Parity::None => 'N',
            Parity::Even => 'E',
            Parity::Odd => 'O',
        };
        let data = bits(self.data_bits);
        let stop = if self.stop_bits == StopBits::Two { 2 } else { 1 };
        format!("{} at {} baud {data}{parity}{stop}", self.path, self.baud)
    }
}

fn bits(data_bits: DataBits) -> u32 {
    match data_bits {
        DataBits::Five => 5,
        DataBits::Six => 6,
        DataBits::Seven => 7,
        DataBits::Eight => 8,
    }
}

/// Parse "none", "even" or "odd".
pub fn parity(name: &str) -> Result<Parity, String> {
    match name {
        "none" => Ok(Parity::None),
        "even" => Ok(Parity::Even),
        "odd" => Ok(Parity::Odd),
        other => Err(format!("parity must be \"none\", \"even\" or \"odd\", not \"{other}\"")),
    }
}

pub fn stop_bits(n: i64) -> Result<StopBits, String> {
    match n {
        1 => Ok(StopBits::One),
        2 => Ok(StopBits::Two),
        other => Err(format!("stop_bits must be 1 or 2, not {other}")),
    }
}

pub fn data_bits(n: i64) -> Result<DataBits, String> {
    match n {
        7 => Ok(DataBits::Seven),
        8 => Ok(DataBits::Eight),
        other => Err(format!("data_bits must be 7 or 8, not {other}")),
    }
}

/// Open the port, raw, no flow control, and drop whatever was waiting in it.
pub fn open(line: &LineSettings) -> serialport::Result<TTYPort> {
    let port = serialport::new(&line.path, line.baud)
        .parity(line.parity)
        .data_bits(line.data_bits)
        .stop_bits(line.stop_bits)
        .flow_control(FlowControl::None)
        .open_native()?;
    port.clear(ClearBuffer::All)?;
    Ok(port)
}

/// Why no frame was read.
#[derive(Debug)]
pub enum ReadError<E> {
    /// The deadline passed; `received` holds the bytes that came (none: silence).
    TimedOut { received: Vec<u8> },
    /// The bytes so far start no frame (the caller's reason).
    Frame(E),
    /// The port failed: it hung up (the other end closed) or vanished.
    Io(std::io::Error),
}

/// Read one frame that starts by `deadline` and then takes at most `frame_time`. `frame_len`
/// sees the bytes so far and gives the frame's length once it can tell (`Ok(None)`: more bytes
/// needed); no byte past the frame is read.
pub fn read_frame<E>(
    port: &mut TTYPort,
    deadline: Instant,
    frame_time: Duration,
    mut frame_len: impl FnMut(&[u8]) -> Result<Option<usize>, E>,
) -> Result<Vec<u8>, ReadError<E>> {
    let mut deadline = deadline;
    let mut frame = Vec::with_capacity(256);
    // Enough to tell the length of any Modbus frame but a write-multiple request (7 bytes).
    let mut wanted: usize = 2;
    let mut buf = [0u8; 256];
    loop {
        let now = Instant::now();
        if now >= deadline {
            return Err(ReadError::TimedOut { received: frame });
        }
        port.set_timeout(deadline - now).map_err(|e| ReadError::Io(e.into()))?;
        let take = wanted.saturating_sub(frame.len()).clamp(1, buf.len());
        match port.read(&mut buf[..take]) {
            Ok(0) => return Err(ReadError::Io(std::io::ErrorKind::UnexpectedEof.into())),
            Ok(n) => {
                if frame.is_empty() {
                    deadline = deadline.max(Instant::now() + frame_time);
                }
                frame.extend_from_slice(&buf[..n]);
            }
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(ReadError::Io(e)),
        }
        match frame_len(&frame).map_err(ReadError::Frame)? {
            Some(len) if frame.len() >= len => return Ok(frame),
            Some(len) => wanted = len,
            None => wanted = frame.len() + 1,
        }
    }
}

/// Read and drop bytes until the line has been quiet for `quiet` (or `limit` passes), so the
/// rest of a bad frame does not open the next transaction.
pub fn drain(port: &mut TTYPort, quiet: Duration, limit: Instant) -> std::io::Result<usize> {
    let mut dropped = 0;
    let mut buf = [0u8; 256];
    while Instant::now() < limit {
        port.set_timeout(quiet)?;
        match port.read(&mut buf) {
            Ok(0) => return Err(std::io::ErrorKind::UnexpectedEof.into()),
            Ok(n) => dropped += n,
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => return Ok(dropped),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        }
    }
    Ok(dropped)
}

/// Send a whole frame.
pub fn send(port: &mut TTYPort, frame: &[u8], timeout: Duration) -> std::io::Result<()> {
    port.set_timeout(timeout)?;
    port.write_all(frame)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_character_takes_eleven_bits_at_8e1_and_ten_at_8n1() {
        let mut line = LineSettings {
            path: "/dev/null".into(),
            baud: 115_200,
            parity: Parity::Even,
            data_bits: DataBits::Eight,
            stop_bits: StopBits::One,
        };
        // Durations are whole nanoseconds.
        assert!((line.char_time().as_secs_f64() - 11.0 / 115_200.0).abs() < 1e-9);
        line.parity = Parity::None;
        assert!((line.char_time().as_secs_f64() - 10.0 / 115_200.0).abs() < 1e-9);
        assert_eq!(line.describe(), "/dev/null at 115200 baud 8N1");
    }

    #[test]
    fn frames_are_read_to_their_length_and_no_further_on_a_pseudo_terminal() {
        let (mut master, mut slave) = TTYPort::pair().expect("a pseudo-terminal pair");
        master.write_all(&[3, 1, 2, 3, 9, 9]).unwrap();
        // A length-prefixed toy frame: the first byte counts the bytes after it.
        let len = |b: &[u8]| Ok::<_, ()>(b.first().map(|&n| usize::from(n) + 1));
        let deadline = Instant::now() + Duration::from_secs(2);
        let frame_time = Duration::from_millis(300);
        assert_eq!(read_frame(&mut slave, deadline, frame_time, len).unwrap(), [3, 1, 2, 3]);
        let short = Instant::now() + Duration::from_millis(50);
        match read_frame(&mut slave, short, frame_time, len) {
            Err(ReadError::TimedOut { received }) => assert_eq!(received, [9, 9], "a frame of 10 cut after 2 bytes"),
            other => panic!("expected a time-out, got {other:?}"),
        }
        master.write_all(&[0xff]).unwrap();
        let refuse = |_: &[u8]| Err::<Option<usize>, _>("noise");
        assert!(matches!(read_frame(&mut slave, deadline, frame_time, refuse), Err(ReadError::Frame("noise"))));
        // A frame that starts at the deadline gets the time a frame takes.
        master.write_all(&[2, 7]).unwrap();
        let writer = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(30));
            master.write_all(&[8]).unwrap();
            master
        });
        let soon = Instant::now() + Duration::from_millis(10);
        assert_eq!(read_frame(&mut slave, soon, frame_time, len).unwrap(), [2, 7, 8]);
        drop(writer.join().unwrap());
        let hung_up = read_frame(&mut slave, Instant::now() + Duration::from_secs(2), frame_time, len);
        assert!(matches!(hung_up, Err(ReadError::Io(_))), "the other end closed: {hung_up:?}");
    }
}
