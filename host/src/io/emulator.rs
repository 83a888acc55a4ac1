//! `multicon emulate csth`: a Modbus RTU slave on a serial port (or a pseudo-terminal it makes)
//! whose registers are the stirred tank heater's, run in real time or faster.
//!
//! Register map (every analog register is 0-4000 counts):
//!
//! | table   | reg | what                                             | range           |
//! |---------|-----|--------------------------------------------------|-----------------|
//! | input   | 0   | exit temperature at the selected thermocouple    | 0-100 °C        |
//! | input   | 1   | measured inlet water flow                        | 0-200 cm³/s     |
//! | input   | 2   | steam valve held since the last request          | 0-100 %         |
//! | holding | 0   | steam valve command (starts at 50 %)             | 0-100 %         |
//! | holding | 1   | inlet water flow, the disturbance (starts at 50) | 0-200 cm³/s     |
//! | holding | 2   | thermocouple read, 1-3 (raw, starts at 1)        | 1, 2, 3         |
//!
//! The model advances at every request, holding what the holding registers held since the
//! last one, to model time = wall time × speed; so a read sees the process as it is at that
//! instant, and a write takes effect from that instant.

use super::faults::{self, Command, FaultKind, Injector};
use super::plant::{self, CsthPlant, Held};
use super::pty::PtyLink;
use super::slave::{Slave, Unanswered};
use crate::modbus::line::{self as serial, LineSettings, ReadError};
use serialport::TTYPort;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

/// How long one wait for a request lasts, so commands and stop requests are served promptly.
const POLL: Duration = Duration::from_millis(20);
/// Quiet time that ends a bad request's leftovers.
const SILENCE: Duration = Duration::from_millis(5);
/// Wait before reopening a port that failed.
const REOPEN_WAIT: Duration = Duration::from_millis(200);

/// Where the device listens.
#[derive(Debug, Clone)]
pub enum Endpoint {
    /// A pseudo-terminal pair made here, its far end linked at this path.
    Pty(PathBuf),
    /// An existing serial port (hardware, or one end of a `socat` pair).
    Port(LineSettings),
}

#[derive(Debug, Clone)]
pub struct EmulatorOptions {
    pub endpoint: Endpoint,
    pub unit: u8,
    /// Model seconds per wall second.
    pub speed: f64,
    /// csth parameters (name, TOML value) over the plugin's defaults.
    pub params: Vec<(String, toml::Value)>,
    pub plugin_path: Vec<PathBuf>,
}

/// The open line.
enum Line {
    Pty(PtyLink),
    Port(TTYPort, String),
}

impl Line {
    fn open(endpoint: &Endpoint) -> Result<Line, String> {
        match endpoint {
            Endpoint::Pty(link) => PtyLink::create(link)
                .map(Line::Pty)
                .map_err(|e| format!("cannot make a pseudo-terminal at {}: {e}", link.display())),
            Endpoint::Port(line) => serial::open(line)
                .map(|p| Line::Port(p, line.describe()))
                .map_err(|e| format!("cannot open {}: {e}", line.describe())),
        }
    }

    fn port(&mut self) -> &mut TTYPort {
        match self {
            Line::Pty(p) => &mut p.master,
            Line::Port(p, _) => p,
        }
    }

    fn describe(&self) -> String {
        match self {
            Line::Pty(p) => format!("{} -> {}", p.link().display(), p.device.display()),
            Line::Port(_, line) => line.clone(),
        }
    }
}

/// Serve until `stop` is set. `commands` brings fault commands (see [`faults`]); `events`
/// gets one line per event (`ready`, `armed`, `spent`, `unplugged`), for whoever drives it.
pub fn run(
    options: &EmulatorOptions,
    commands: &Receiver<String>,
    stop: &AtomicBool,
    events: &mut dyn Write,
) -> Result<(), String> {
    if !(options.speed.is_finite() && options.speed > 0.0) {
        return Err(format!("speed must be positive, got {}", options.speed));
    }
    let mut device = Device::new(options)?;
    let mut line = Line::open(&options.endpoint)?;
    say(events, &format!("ready unit {} on {} at speed {}", options.unit, line.describe(), options.speed));
    while !stop.load(Ordering::Relaxed) {
        while let Ok(text) = commands.try_recv() {
            match faults::parse(&text) {
                Ok(Command::Inject(kind, n)) => {
                    device.injector.arm(kind, n);
                    say(events, &format!("armed {} {n}", kind.name()));
                }
                Ok(Command::Clear) => {
                    device.injector.clear();
                    say(events, "cleared");
                }
                Ok(Command::Unplug(pause)) => {
                    drop(line);
                    say(events, &format!("unplugged for {pause:?}"));
                    sleep_unless_stopped(pause, stop);
                    line = Line::open(&options.endpoint)?;
                    say(events, &format!("ready unit {} on {}", options.unit, line.describe()));
                }
                Err(e) => say(events, &format!("error: {e}")),
            }
        }
        let frame_time = match &options.endpoint {
            Endpoint::Pty(_) => serial::FRAME_LATENCY * 2,
            Endpoint::Port(settings) => settings.frame_time(),
        };
        match serial::read_frame(line.port(), Instant::now() + POLL, frame_time, Slave::request_len) {
            Ok(request) => {
                if let Err(e) = device.serve(&request, line.port(), events) {
                    tracing::warn!("emulator: cannot send a reply: {e}; reopening the port");
                    line = reopen(line, &options.endpoint, stop)?;
                }
            }
            Err(ReadError::TimedOut { received }) if received.is_empty() => {}
            Err(ReadError::TimedOut { received }) => {
                tracing::debug!("emulator: dropped an incomplete request of {} bytes", received.len());
            }
            Err(ReadError::Frame(e)) => {
                tracing::debug!("emulator: dropped bytes that start no request: {e}");
                let _ = serial::drain(line.port(), SILENCE, Instant::now() + POLL);
            }
            Err(ReadError::Io(e)) => {
                tracing::warn!("emulator: the port failed: {e}; reopening it");
                line = reopen(line, &options.endpoint, stop)?;
            }
        }
    }
    Ok(())
}

/// The emulated device: model, registers and armed faults.
struct Device {
    plant: CsthPlant,
    slave: Slave,
    injector: Injector,
    start: Instant,
    speed: f64,
    held: Held,
}

impl Device {
    fn new(options: &EmulatorOptions) -> Result<Device, String> {
        let plant = CsthPlant::load(&options.plugin_path, &options.params)?;
        let mut slave = Slave::new(options.unit);
        let at_rest = plant.readings();
        slave.registers.holdings[plant::HOLD_VALVE] = plant::valve_scale().to_raw(at_rest.valve_applied);
        slave.registers.holdings[plant::HOLD_FLOW] = plant::flow_scale().to_raw(at_rest.flow);
        slave.registers.holdings[plant::HOLD_THERMOCOUPLE] = 1;
        let held = held(&slave);
        let mut device =
            Device { plant, slave, injector: Injector::default(), start: Instant::now(), speed: options.speed, held };
        device.publish(at_rest);
        Ok(device)
    }

    /// Bring the model to now, apply the request, and send the reply (or the armed fault).
    fn serve(&mut self, request: &[u8], port: &mut TTYPort, events: &mut dyn Write) -> std::io::Result<()> {
        let now = self.start.elapsed().as_secs_f64() * self.speed;
        match self.plant.advance(now, self.held) {
            Ok(readings) => self.publish(readings),
            Err(e) => tracing::error!("emulator: the csth model failed: {e}"),
        }
        let fault = self.injector.next_fault();
        let kind = fault.map(|(k, _)| k);
        let reply = match kind {
            Some(FaultKind::Exception) => self.slave.refuse(request, rmodbus::ErrorKind::SlaveDeviceFailure),
            _ => self.slave.answer(request),
        };
        // What the host wrote holds from this instant on.
        self.held = held(&self.slave);
        let reply = match reply {
            Ok(reply) => reply,
            Err(Unanswered::NotForUs) => return Ok(()),
            Err(Unanswered::Broken(e)) => {
                tracing::debug!("emulator: no reply to a broken request: {e}");
                return Ok(());
            }
        };
        if let Some((kind, true)) = fault {
            say(events, &format!("spent {}", kind.name()));
        }
        match faults::mangle(kind, reply) {
            Some(bytes) => serial::send(port, &bytes, Duration::from_secs(1)),
            None => Ok(()),
        }
    }

    fn publish(&mut self, r: plant::Readings) {
        let inputs = &mut self.slave.registers.inputs;
        inputs[plant::IN_TEMPERATURE] = plant::temperature_scale().to_raw(r.temperature);
        inputs[plant::IN_FLOW] = plant::flow_scale().to_raw(r.flow);
        inputs[plant::IN_VALVE_APPLIED] = plant::valve_scale().to_raw(r.valve_applied);
    }
}

/// The holding registers in engineering units; a thermocouple outside 1-3 reads #1.
fn held(slave: &Slave) -> Held {
    let h = &slave.registers.holdings;
    let thermocouple = h[plant::HOLD_THERMOCOUPLE];
    Held {
        valve: plant::valve_scale().to_eng(h[plant::HOLD_VALVE]),
        flow: plant::flow_scale().to_eng(h[plant::HOLD_FLOW]),
        thermocouple: if (1..=3).contains(&thermocouple) { f64::from(thermocouple) } else { 1.0 },
    }
}

/// Close the line and open it again, waiting between attempts until it opens or `stop`.
fn reopen(line: Line, endpoint: &Endpoint, stop: &AtomicBool) -> Result<Line, String> {
    drop(line);
    loop {
        sleep_unless_stopped(REOPEN_WAIT, stop);
        match Line::open(endpoint) {
            Ok(line) => return Ok(line),
            Err(e) if stop.load(Ordering::Relaxed) => return Err(e),
            Err(e) => tracing::debug!("emulator: {e}"),
        }
    }
}

fn sleep_unless_stopped(pause: Duration, stop: &AtomicBool) {
    let until = Instant::now() + pause;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        if now >= until {
            break;
        }
        std::thread::sleep((until - now).min(POLL));
    }
}

fn say(events: &mut dyn Write, line: &str) {
    let _ = writeln!(events, "{line}");
    let _ = events.flush();
}
