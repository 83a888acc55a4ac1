//! Modbus RTU on the slave's side: a request framed and checked by `rmodbus`, applied to a
//! small register storage, and the reply (or exception) framed. No I/O here.

use rmodbus::server::ModbusFrame;
use rmodbus::server::storage::ModbusStorage;
use rmodbus::{ErrorKind, ModbusProto};

/// Input and holding registers the emulated device has (no coils, no discrete inputs).
pub const INPUT_REGISTERS: usize = 3;
pub const HOLDING_REGISTERS: usize = 3;

/// A request to an address past these tables is answered with exception 2 (illegal address).
pub type Registers = ModbusStorage<0, 0, INPUT_REGISTERS, HOLDING_REGISTERS>;

/// Why a request got no reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Unanswered {
    /// Addressed to another unit (or broadcast): the line stays quiet, as the protocol says.
    NotForUs,
    /// Bytes that are no valid request (bad CRC, cut frame): a slave stays quiet too.
    Broken(String),
}

pub struct Slave {
    pub unit: u8,
    pub registers: Registers,
}

impl Slave {
    pub fn new(unit: u8) -> Slave {
        Slave { unit, registers: Registers::new() }
    }

    /// The request's length once its first bytes are in; `Ok(None)` while more are needed.
    pub fn request_len(received: &[u8]) -> Result<Option<usize>, String> {
        match rmodbus::guess_request_frame_len(received, ModbusProto::Rtu) {
            Ok(len) => Ok(Some(usize::from(len))),
            Err(ErrorKind::OOB) => Ok(None),
            Err(e) => Err(e.to_string()),
        }
    }

    /// Apply a complete request and frame the reply: the registers read, the echo of a write,
    /// or an exception (unknown function, address past the tables).
    pub fn answer(&mut self, request: &[u8]) -> Result<Vec<u8>, Unanswered> {
        let mut reply = Vec::new();
        let mut frame = ModbusFrame::new(self.unit, request, ModbusProto::Rtu, &mut reply);
        frame.parse().map_err(|e| Unanswered::Broken(e.to_string()))?;
        if frame.processing_required {
            let applied = if frame.readonly {
                frame.process_read(&self.registers)
            } else {
                frame.process_write(&mut self.registers)
            };
            applied.map_err(|e| Unanswered::Broken(e.to_string()))?;
        }
        if !frame.response_required {
            return Err(Unanswered::NotForUs);
        }
        frame.finalize_response().map_err(|e| Unanswered::Broken(e.to_string()))?;
        Ok(reply)
    }

    /// Refuse a complete request with `exception` (e.g. 4, slave device failure), touching no
    /// register.
    pub fn refuse(&self, request: &[u8], exception: ErrorKind) -> Result<Vec<u8>, Unanswered> {
        let mut reply = Vec::new();
        let mut frame = ModbusFrame::new(self.unit, request, ModbusProto::Rtu, &mut reply);
        frame.parse().map_err(|e| Unanswered::Broken(e.to_string()))?;
        if !frame.response_required {
            return Err(Unanswered::NotForUs);
        }
        frame.set_modbus_error_if_unset(&exception).map_err(|e| Unanswered::Broken(e.to_string()))?;
        frame.finalize_response().map_err(|e| Unanswered::Broken(e.to_string()))?;
        Ok(reply)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::modbus::protocol::{Fault, Table, Transaction};

    #[test]
    fn reads_and_writes_round_trip_between_master_and_slave() {
        let mut slave = Slave::new(1);
        slave.registers.inputs = [100, 200, 300];
        let read = Transaction::read(1, Table::Input, 1, 2);
        assert_eq!(Slave::request_len(&read.frame()[..2]), Ok(Some(8)));
        let reply = slave.answer(read.frame()).unwrap();
        assert_eq!(read.reply_len(&reply[..3]), Ok(Some(reply.len())));
        assert_eq!(read.parse_read(&reply), Ok(vec![200, 300]));

        let write = Transaction::write(1, 0, &[4095, 2]);
        let reply = slave.answer(write.frame()).unwrap();
        assert_eq!(write.check_write(&reply), Ok(()));
        assert_eq!(slave.registers.holdings, [4095, 2, 0]);
    }

    #[test]
    fn bad_addresses_get_exceptions_and_other_units_get_silence() {
        let mut slave = Slave::new(1);
        let past_the_end = Transaction::read(1, Table::Input, 2, 2);
        let reply = slave.answer(past_the_end.frame()).unwrap();
        assert_eq!(past_the_end.parse_read(&reply), Err(Fault::Exception(2)));
        let refused = slave.refuse(Transaction::read(1, Table::Input, 0, 1).frame(), ErrorKind::SlaveDeviceFailure);
        assert_eq!(Transaction::read(1, Table::Input, 0, 1).parse_read(&refused.unwrap()), Err(Fault::Exception(4)));
        assert_eq!(slave.answer(Transaction::read(2, Table::Input, 0, 1).frame()), Err(Unanswered::NotForUs));
        let mut corrupt = Transaction::read(1, Table::Input, 0, 1).frame().to_vec();
        corrupt[7] ^= 0xff;
        assert!(matches!(slave.answer(&corrupt), Err(Unanswered::Broken(_))));
    }

    #[test]
    fn a_corrupted_reply_is_a_crc_error_for_the_master() {
        let mut slave = Slave::new(1);
        let read = Transaction::read(1, Table::Holding, 0, 3);
        let mut reply = slave.answer(read.frame()).unwrap();
        let last = reply.len() - 1;
        reply[last] ^= 0x5a;
        assert_eq!(read.parse_read(&reply), Err(Fault::Crc));
    }
}
