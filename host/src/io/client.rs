//! A Modbus RTU master on one serial port: one request, one reply, within a time-out. Every
//! failure comes back as a [`Fault`]; the port is not retried here (the driver decides).
//!
//! How long a transaction takes at most: `timeout` for the reply to start, then the time the
//! longest reply to this request takes on the line; after a bad reply, the drain (the rest of
//! a bad frame, at most one whole frame's time and at most `timeout`).
//! [`crate::modbus::timing::worst_case_cycle`]
//! adds these up for a device's read and write cycle.

use crate::modbus::line::{self as serial, LineSettings, ReadError};
use crate::modbus::protocol::{Fault, Table, Transaction};
use crate::modbus::timing::drain_limit;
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
