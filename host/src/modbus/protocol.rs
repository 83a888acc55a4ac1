//! Modbus RTU on the master's side: the frame of one request and the meaning of its reply, as
//! `rmodbus` builds and checks them (CRC, unit, function, exception). No I/O here.

use rmodbus::client::ModbusRequest;
use rmodbus::{ErrorKind, ModbusProto};

/// The register table a point lives in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Table {
    /// Read-only measurements (function 4).
    Input,
    /// Read-write registers (function 3 to read, 6 and 16 to write).
    Holding,
}

impl Table {
    pub const fn name(self) -> &'static str {
        match self {
            Table::Input => "input",
            Table::Holding => "holding",
        }
    }
}

/// Why a transaction failed. Each has a code, shown in the device's `<name>.fault` variable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Fault {
    /// No reply within the time-out.
    Timeout,
    /// A reply whose CRC does not match its bytes.
    Crc,
    /// Bytes that are no reply to the request: line noise, another unit's frame, a cut frame.
    Malformed(String),
    /// The device refused the request with this Modbus exception code.
    Exception(u8),
    /// The port could not be opened, or failed (the device went away).
    PortLost(String),
}

impl Fault {
    /// The alarm code: 1 time-out, 2 CRC error, 3 malformed reply, 4 exception, 5 port lost.
    pub const fn code(&self) -> f64 {
        match self {
            Fault::Timeout => 1.0,
            Fault::Crc => 2.0,
            Fault::Malformed(_) => 3.0,
            Fault::Exception(_) => 4.0,
            Fault::PortLost(_) => 5.0,
        }
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::Timeout => write!(f, "no reply within the time-out"),
            Fault::Crc => write!(f, "reply with a bad CRC"),
            Fault::Malformed(why) => write!(f, "malformed reply: {why}"),
            Fault::Exception(code) => write!(f, "exception response, code {code}"),
            Fault::PortLost(why) => write!(f, "port lost: {why}"),
        }
    }
}

/// Bytes of a reply to a read of `count` registers: unit, function, byte count, data, CRC.
pub const fn read_reply_len(count: u16) -> usize {
    5 + 2 * count as usize
}

/// Bytes of a reply to a write (function 6 or 16): unit, function, address, value or count, CRC.
pub const WRITE_REPLY_LEN: usize = 8;

/// One request on the wire and what its reply must look like.
pub struct Transaction {
    request: ModbusRequest,
    frame: Vec<u8>,
    unit: u8,
    function: u8,
    /// Registers read (0 for writes).
    count: u16,
}

impl Transaction {
    /// Read `count` registers of `table` from `start`.
    pub fn read(unit: u8, table: Table, start: u16, count: u16) -> Transaction {
        let mut request = ModbusRequest::new(unit, ModbusProto::Rtu);
        let mut frame = Vec::new();
        let built = match table {
            Table::Input => request.generate_get_inputs(start, count, &mut frame),
            Table::Holding => request.generate_get_holdings(start, count, &mut frame),
        };
        built.expect("a read of at most 125 registers always frames");
        let function = request.func.byte();
        Transaction { request, frame, unit, function, count }
    }

    /// Write holding registers from `start`: one (function 6) or several (function 16).
    pub fn write(unit: u8, start: u16, values: &[u16]) -> Transaction {
        let mut request = ModbusRequest::new(unit, ModbusProto::Rtu);
        let mut frame = Vec::new();
        let built = match values {
            [one] => request.generate_set_holding(start, *one, &mut frame),
            many => request.generate_set_holdings_bulk(start, many, &mut frame),
        };
        built.expect("a write of at most 123 registers always frames");
        let function = request.func.byte();
        Transaction { request, frame, unit, function, count: 0 }
    }

    /// The longest reply this request can get: the registers read, or the echo of a write
    /// (an exception reply is shorter).
    pub const fn reply_max_len(&self) -> usize {
        if self.count > 0 { read_reply_len(self.count) } else { WRITE_REPLY_LEN }
    }

    /// The request's bytes, CRC included.
    pub fn frame(&self) -> &[u8] {
        &self.frame
    }

    /// The reply's length once its first bytes are in; `Ok(None)` while more are needed. Bytes
    /// that cannot start this request's reply are refused at once, without waiting for more.
    pub fn reply_len(&self, received: &[u8]) -> Result<Option<usize>, Fault> {
        if let Some(&unit) = received.first()
            && unit != self.unit
        {
            return Err(Fault::Malformed(format!("starts with unit {unit}, expected {}", self.unit)));
        }
        if let Some(&function) = received.get(1)
            && function & 0x7f != self.function
        {
            return Err(Fault::Malformed(format!(
                "function {function:#04x} answers no function {:#04x}",
                self.function
            )));
        }
        match rmodbus::guess_response_frame_len(received, ModbusProto::Rtu) {
            Ok(len) => Ok(Some(usize::from(len))),
            Err(ErrorKind::OOB) => Ok(None),
            Err(e) => Err(Fault::Malformed(e.to_string())),
        }
    }

    /// The registers a complete read reply carries.
    pub fn parse_read(&self, reply: &[u8]) -> Result<Vec<u16>, Fault> {
        let mut values = Vec::with_capacity(usize::from(self.count));
        self.request.parse_u16(reply, &mut values).map_err(classify)?;
        let announced = reply.get(2).copied().map(usize::from);
        if values.len() != usize::from(self.count) || announced != Some(2 * usize::from(self.count)) {
            return Err(Fault::Malformed(format!("{} registers where {} were asked for", values.len(), self.count)));
        }
        Ok(values)
    }

    /// Check a complete write reply (an echo of the request's address and count).
    pub fn check_write(&self, reply: &[u8]) -> Result<(), Fault> {
        self.request.parse_ok(reply).map_err(classify)?;
        if reply.len() < 6 || reply[2..6] != self.frame[2..6] {
            return Err(Fault::Malformed("the write reply does not echo the request".into()));
        }
        Ok(())
    }
}

fn classify(e: ErrorKind) -> Fault {
    match e {
        ErrorKind::FrameCRCError => Fault::Crc,
        e if e.is_modbus_error() => Fault::Exception(e.to_modbus_error().map(|c| c.byte()).unwrap_or(0)),
        e => Fault::Malformed(e.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_read_reply_gives_its_registers_and_its_length_from_three_bytes() {
        let t = Transaction::read(1, Table::Input, 0, 2);
        // The Modbus specification's own example frames (unit 1, function 4, 2 registers from 0).
        assert_eq!(t.frame(), [0x01, 0x04, 0x00, 0x00, 0x00, 0x02, 0x71, 0xCB]);
        let reply = [0x01, 0x04, 0x04, 0x00, 0x06, 0x00, 0x05, 0xDB, 0x86];
        assert_eq!(t.reply_len(&reply[..2]), Ok(None));
        assert_eq!(t.reply_len(&reply[..3]), Ok(Some(reply.len())));
        assert_eq!(t.parse_read(&reply), Ok(vec![6, 5]));
        let mut corrupt = reply;
        corrupt[4] ^= 0x01;
        assert_eq!(t.parse_read(&corrupt), Err(Fault::Crc));
    }

    #[test]
    fn bytes_that_cannot_start_the_reply_are_refused_at_once() {
        let t = Transaction::read(1, Table::Holding, 10, 1);
        assert!(matches!(t.reply_len(&[0x07]), Err(Fault::Malformed(_))), "another unit");
        assert!(matches!(t.reply_len(&[0x01, 0x10]), Err(Fault::Malformed(_))), "another function");
        assert_eq!(t.reply_len(&[0x01, 0x83]), Ok(Some(5)), "an exception reply is 5 bytes");
        let codes: Vec<f64> = [
            Fault::Timeout,
            Fault::Crc,
            Fault::Malformed(String::new()),
            Fault::Exception(4),
            Fault::PortLost(String::new()),
        ]
        .iter()
        .map(Fault::code)
        .collect();
        assert_eq!(codes, [1.0, 2.0, 3.0, 4.0, 5.0]);
    }

    #[test]
    fn writes_use_function_6_for_one_register_and_16_for_several() {
        let one = Transaction::write(17, 1, &[3]);
        assert_eq!(one.frame(), [0x11, 0x06, 0x00, 0x01, 0x00, 0x03, 0x9A, 0x9B]);
        assert_eq!(one.check_write(one.frame()), Ok(()), "function 6 echoes the request");
        let many = Transaction::write(17, 1, &[0x000A, 0x0102]);
        assert_eq!(many.frame()[1], 0x10);
        assert_eq!(many.check_write(&[0x11, 0x10, 0x00, 0x01, 0x00, 0x02, 0x12, 0x98]), Ok(()));
    }

    /// CRC-16/MODBUS (reflected polynomial 0xA001, initial 0xFFFF), written here from the
    /// specification to make frames that pass the CRC check and reach the parser behind it.
    fn crc16(bytes: &[u8]) -> u16 {
        let mut crc = 0xFFFFu16;
        for &b in bytes {
            crc ^= u16::from(b);
            for _ in 0..8 {
                crc = if crc & 1 == 1 { (crc >> 1) ^ 0xA001 } else { crc >> 1 };
            }
        }
        crc
    }

    #[test]
    fn the_reference_crc_matches_the_specifications_example() {
        // Modbus over serial line, section 6: 01 04 00 00 00 02 has CRC bytes 71 CB.
        assert_eq!(crc16(&[0x01, 0x04, 0x00, 0x00, 0x00, 0x02]).to_le_bytes(), [0x71, 0xCB]);
    }

    #[test]
    fn any_reply_bytes_give_a_fault_or_exactly_what_was_asked_never_a_panic() {
        let read = Transaction::read(1, Table::Input, 0, 2);
        let write = Transaction::write(1, 0, &[7, 8]);
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut byte = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 24) as u8
        };
        for len in 0..40 {
            for round in 0..400 {
                let mut bytes: Vec<u8> = (0..len).map(|_| byte()).collect();
                // Most frames look like a reply of this unit with a correct CRC, so the parser
                // behind the CRC check sees them.
                if round % 4 != 0 && len >= 4 {
                    bytes[0] = 1;
                    bytes[1] = [0x04, 0x84, 0x10, 0x90][round % 4];
                    let crc = crc16(&bytes[..len - 2]).to_le_bytes();
                    bytes[len - 2..].copy_from_slice(&crc);
                }
                let _ = read.reply_len(&bytes);
                let _ = write.reply_len(&bytes);
                if let Ok(registers) = read.parse_read(&bytes) {
                    assert_eq!((registers.len(), bytes.len(), bytes[2]), (2, 9, 4), "{bytes:02x?}");
                }
                if write.check_write(&bytes).is_ok() {
                    assert_eq!(&bytes[..6], &write.frame()[..6], "{bytes:02x?}");
                }
            }
        }
    }
}
