//! A Modbus RTU master on one serial port: one request, one reply, within a time-out. Every
//! failure comes back as a [`Fault`]; the port is not retried here (the driver decides).
//!
//! How long a transaction takes at most: `timeout` for the reply to start, then the time the
//! longest reply to this request takes on the line; after a bad reply, the drain (the rest of
//! a bad frame, at most one whole frame's time and at most `timeout`). [`worst_case_cycle`]
//! adds these up for a device's read and write cycle.

use super::modbus::{Fault, Table, Transaction, WRITE_REPLY_LEN, read_reply_len};
use super::plan::{ReadSpan, WriteSpan};
use super::serial::{self, LineSettings, ReadError};
use serialport::{ClearBuffer, SerialPort, TTYPort};
use std::time::{Duration, Instant};

/// Quiet time that ends a bad frame's leftovers. Modbus asks for 3.5 characters between
/// frames; a pseudo-terminal or a USB adapter delivers in bursts, so allow more.
const MIN_SILENCE: Duration = Duration::from_millis(5);

pub struct Client {
    port: TTYPort,
    unit: u8,
    timeout: Duration,
    silence: Duration,
    line: LineSettings,
}

impl Client {
    pub fn open(line: &LineSettings, unit: u8, timeout: Duration) -> Result<Client, Fault> {
        let port = serial::open(line).map_err(|e| Fault::PortLost(format!("cannot open {}: {e}", line.path)))?;
        let silence = (line.char_time() * 4).max(MIN_SILENCE);
        Ok(Client { port, unit, timeout, silence, line: line.clone() })
    }

    /// Read `count` registers from `start`.
    pub fn read(&mut self, table: Table, start: u16, count: u16) -> Result<Vec<u16>, Fault> {
        let t = Transaction::read(self.unit, table, start, count);
        let reply = self.transact(&t)?;
        t.parse_read(&reply).inspect_err(|_| self.discard_leftovers())
    }

    /// Write holding registers from `start`.
    pub fn write(&mut self, start: u16, values: &[u16]) -> Result<(), Fault> {
        let t = Transaction::write(self.unit, start, values);
        let reply = self.transact(&t)?;
        t.check_write(&reply).inspect_err(|_| self.discard_leftovers())
    }

    /// Send the request and read its reply's bytes (checked only for length here).
    fn transact(&mut self, t: &Transaction) -> Result<Vec<u8>, Fault> {
        // Late replies and noise since the last transaction would be read as this reply.
        self.port.clear(ClearBuffer::Input).map_err(|e| Fault::PortLost(e.to_string()))?;
        serial::send(&mut self.port, t.frame(), self.timeout).map_err(|e| Fault::PortLost(e.to_string()))?;
        let deadline = Instant::now() + self.timeout;
        let reply_time = self.line.frame_time_of(t.reply_max_len() as u32);
        let result = serial::read_frame(&mut self.port, deadline, reply_time, |bytes| t.reply_len(bytes));
        match result {
            Ok(reply) => Ok(reply),
            Err(ReadError::TimedOut { received }) if received.is_empty() => Err(Fault::Timeout),
            Err(ReadError::TimedOut { received }) => {
                Err(Fault::Malformed(format!("the reply stopped after {} bytes", received.len())))
            }
            Err(ReadError::Frame(fault)) => {
                self.discard_leftovers();
                Err(fault)
            }
            Err(ReadError::Io(e)) => Err(Fault::PortLost(e.to_string())),
        }
    }

    /// Wait for the line to go quiet after a bad reply (bounded: see [`drain_limit`]).
    fn discard_leftovers(&mut self) {
        let limit = Instant::now() + drain_limit(&self.line, self.timeout);
        let _ = serial::drain(&mut self.port, self.silence, limit);
    }
}

/// The longest the drain after a bad reply waits: the rest of a bad frame takes at most one
/// whole frame's time; bytes after that are noise the next request's clearing drops.
fn drain_limit(line: &LineSettings, timeout: Duration) -> Duration {
    line.frame_time().min(timeout)
}

/// The longest one read-and-write cycle of a faulty device takes: every transaction waits
/// `timeout` for its reply to start and then its longest reply's time; a failure ends its
/// half of the cycle, so at most one read and one write fail, each adding the drain.
pub fn worst_case_cycle(line: &LineSettings, timeout: Duration, reads: &[ReadSpan], writes: &[WriteSpan]) -> Duration {
    let reply = |len: usize| timeout + line.frame_time_of(len as u32);
    let read_time: Duration = reads.iter().map(|s| reply(read_reply_len(s.count))).sum();
    let write_time: Duration = writes.iter().map(|_| reply(WRITE_REPLY_LEN)).sum();
    let failures = u32::from(!reads.is_empty()) + u32::from(!writes.is_empty());
    read_time + write_time + drain_limit(line, timeout) * failures
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::plan;
    use serialport::{DataBits, Parity, StopBits};

    #[test]
    fn a_faulty_cycle_costs_its_time_outs_replies_and_two_drains() {
        let line = LineSettings {
            path: "/dev/null".into(),
            baud: 115_200,
            parity: Parity::None,
            data_bits: DataBits::Eight,
            stop_bits: StopBits::One,
        };
        let ms = Duration::from_millis;
        let reads = plan::reads(&[(Table::Input, 0), (Table::Input, 1), (Table::Input, 2)]);
        let writes = plan::writes(&[0]);
        // 8N1 at 115200 baud: 10 bits a character. A 3-register reply is 11 characters, a
        // write's echo 8, a whole frame 256; each with the 20 ms a burst may lag.
        let char = 10.0 / 115_200.0;
        let latency = serial::FRAME_LATENCY.as_secs_f64();
        let timeout = 0.1;
        let expected =
            (timeout + 11.0 * char + latency) + (timeout + 8.0 * char + latency) + 2.0 * (256.0 * char + latency);
        let worst = worst_case_cycle(&line, ms(100), &reads, &writes).as_secs_f64();
        assert!((worst - expected).abs() < 1e-6, "{worst} s, expected {expected} s");
        // A drain never waits longer than the time-out.
        let short = worst_case_cycle(&line, ms(10), &reads, &[]).as_secs_f64();
        assert!((short - (0.01 + 11.0 * char + latency + 0.01)).abs() < 1e-6, "{short}");
    }
}
