//! Round trip of one I/O cycle over Modbus RTU at 115200 baud 8N1 on a pseudo-terminal pair:
//! read the emulated heater's 3 input registers (function 4), then write the valve (function 6),
//! as the serial driver does around each tick. The emulator (`multicon emulate csth`) serves in
//! a thread of this process, on a pair it makes; the client opens the far end by its path.
//!
//! A pseudo-terminal moves bytes at memory speed whatever the baud rate, so this measures the
//! software path (framing, CRC, syscalls, the model's step, thread wake-ups). On a real line at
//! 115200 baud 8N1 the cycle's 35 bytes (8 + 11 for the read, 8 + 8 for the write) add 3.04 ms of
//! wire time, plus the device's own turnaround.
//!
//! `cargo bench -p multicon --bench serial_roundtrip`

use criterion::{Criterion, criterion_group, criterion_main};
use multicon::io::client::Client;
use multicon::io::emulator::{self, EmulatorOptions, Endpoint};
use multicon::modbus::line::LineSettings;
use multicon::modbus::protocol::Table;
use serialport::{DataBits, Parity, StopBits};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn roundtrip(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("csth.tty");
    let stop = Arc::new(AtomicBool::new(false));
    let options = EmulatorOptions {
        endpoint: Endpoint::Pty(link.clone()),
        unit: 1,
        speed: 1.0,
        params: Vec::new(),
        plugin_path: Vec::new(),
    };
    let emulator = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let (_keep, commands) = std::sync::mpsc::channel::<String>();
            emulator::run(&options, &commands, &stop, &mut std::io::sink())
        })
    };
    let start = Instant::now();
    while link.symlink_metadata().is_err() {
        assert!(start.elapsed() < Duration::from_secs(10), "the emulator did not start");
        std::thread::sleep(Duration::from_millis(10));
    }
    let line = LineSettings {
        path: link.to_str().unwrap().into(),
        baud: 115_200,
        parity: Parity::None,
        data_bits: DataBits::Eight,
        stop_bits: StopBits::One,
    };
    let mut client = Client::open(&line, 1, Duration::from_secs(1)).expect("open the pseudo-terminal");

    let mut group = c.benchmark_group("serial_roundtrip_115200_pty");
    group.bench_function("read_3_inputs", |b| b.iter(|| client.read(Table::Input, 0, 3).unwrap()));
    group.bench_function("write_valve", |b| b.iter(|| client.write(0, &[2000]).unwrap()));
    group.bench_function("cycle_read_then_write", |b| {
        b.iter(|| {
            let registers = client.read(Table::Input, 0, 3).unwrap();
            client.write(0, &[2000]).unwrap();
            registers
        })
    });
    group.finish();

    stop.store(true, Ordering::Relaxed);
    emulator.join().unwrap().expect("the emulator ran");
}

criterion_group!(benches, roundtrip);
criterion_main!(benches);
