//! How long a device's transactions take at worst: what the `[[serial]]` settings check against
//! a loop's period and what the client bounds its waits by.

use super::line::LineSettings;
use super::plan::{ReadSpan, WriteSpan};
use super::protocol::{WRITE_REPLY_LEN, read_reply_len};
use std::time::Duration;

/// The longest the drain after a bad reply waits: the rest of a bad frame takes at most one
/// whole frame's time; bytes after that are noise the next request's clearing drops.
pub fn drain_limit(line: &LineSettings, timeout: Duration) -> Duration {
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
    use crate::modbus::line as serial;
    use crate::modbus::plan;
    use crate::modbus::protocol::Table;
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
