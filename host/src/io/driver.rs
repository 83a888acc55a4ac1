//! The serial I/O [`Driver`]: each device is read before and written after every tick of the
//! loops it serves, and its faults are handled here.
//!
//! A failed transaction (time-out, CRC error, malformed reply, exception, lost port):
//! - the device's inputs are marked [`Quality::Bad`], keeping their last values, so the
//!   engine holds the tasks that read them;
//! - the loops it serves that were in auto go to manual (every task is told);
//! - `<device>.alarm` goes to 1 and `<device>.fault` to the fault's code;
//! - outputs are written with their `safe` value, or else held at the last value written
//!   while the device was healthy;
//! - a lost port is closed and reopened with back-off, at tick boundaries and while the
//!   engine waits for the next tick.
//!
//! The device is healthy again after `resume_after` good read cycles in a row: the alarm
//! clears, and with `resume = "auto"` the loops it put in manual return to auto (with
//! `resume = "operator"` they wait for the operator). Good readings are marked good at once,
//! so the tasks follow the process while the loops wait.

use super::backoff::Backoff;
use super::client::Client;
use crate::engine::{Driver, Engine};
use crate::modbus::plan::{ReadSpan, WriteSpan};
use crate::modbus::protocol::Fault;
use crate::pool::Quality;
use crate::settings::serial::{DeviceSettings, Resume};
use multicon_sdk::Mode;
use std::time::Instant;

pub struct SerialDriver {
    devices: Vec<Device>,
}

impl SerialDriver {
    /// Devices are opened at the first tick (a missing one starts faulted and is retried).
    pub fn new(settings: Vec<DeviceSettings>) -> SerialDriver {
        SerialDriver { devices: settings.into_iter().map(Device::new).collect() }
    }

    pub fn is_empty(&self) -> bool {
        self.devices.is_empty()
    }
}

impl Driver for SerialDriver {
    fn before_tick(&mut self, engine: &mut Engine, loop_index: usize, _time: f64) {
        for d in self.devices.iter_mut().filter(|d| d.settings.loops.contains(&loop_index)) {
            d.reconnect_if_due(engine);
            d.read(engine);
        }
    }

    fn after_tick(&mut self, engine: &mut Engine, loop_index: usize, _time: f64) {
        for d in self.devices.iter_mut().filter(|d| d.settings.loops.contains(&loop_index)) {
            d.write(engine);
        }
    }

    fn idle(&mut self, engine: &mut Engine) {
        for d in &mut self.devices {
            d.reconnect_if_due(engine);
        }
    }
}

struct Device {
    settings: DeviceSettings,
    reads: Vec<ReadSpan>,
    writes: Vec<WriteSpan>,
    client: Option<Client>,
    backoff: Backoff,
    /// The fault that made the device unhealthy, while it is.
    alarm: Option<Fault>,
    /// Good read cycles in a row since the last failure.
    good_cycles: u32,
    /// Loops this device's fault put in manual, to return to auto when it is healthy.
    parked: Vec<usize>,
    /// Per output: the last value written while healthy, in engineering units.
    last_good: Vec<f64>,
    /// Scratch: raw registers of the outputs.
    raw_out: Vec<u16>,
    /// Whether the port was ever opened (the first failure to open is worth a warning).
    opened_once: bool,
}

impl Device {
    fn new(settings: DeviceSettings) -> Device {
        Device {
            reads: settings.read_spans(),
            writes: settings.write_spans(),
            client: None,
            backoff: Backoff::new(settings.reconnect, settings.reconnect_max),
            alarm: None,
            good_cycles: 0,
            parked: Vec::new(),
            last_good: vec![f64::NAN; settings.outputs.len()],
            raw_out: vec![0; settings.outputs.len()],
            opened_once: false,
            settings,
        }
    }

    fn reconnect_if_due(&mut self, engine: &mut Engine) {
        let now = Instant::now();
        if self.client.is_some() || !self.backoff.due(now) {
            return;
        }
        let s = &self.settings;
        match Client::open(&s.line, s.unit, s.timeout) {
            Ok(client) => {
                tracing::info!("serial device '{}': opened {}", s.name, s.line.describe());
                self.client = Some(client);
                self.backoff.reset();
                self.opened_once = true;
            }
            Err(fault) => {
                let wait = self.backoff.failed(now);
                if self.alarm.is_none() && !self.opened_once {
                    tracing::warn!("serial device '{}': {fault}; retrying in {wait:?}", s.name);
                } else {
                    tracing::debug!("serial device '{}': {fault}; retrying in {wait:?}", s.name);
                }
                self.fail(engine, fault);
            }
        }
    }

    /// Read every input; mark them good with their new values, or bad with their old ones.
    fn read(&mut self, engine: &mut Engine) {
        let Some(client) = self.client.as_mut() else {
            // Closed and waiting to be reopened: the failure was reported when it was lost.
            self.mark_inputs(engine, Quality::Bad);
            return;
        };
        let mut values = vec![0.0; self.settings.inputs.len()];
        for span in &self.reads {
            match client.read(span.table, span.start, span.count) {
                Ok(raw) => {
                    for &(i, offset) in &span.points {
                        values[i] = self.settings.inputs[i].scale.to_eng(raw[offset]);
                    }
                }
                Err(fault) => {
                    self.fail(engine, fault);
                    return;
                }
            }
        }
        for (input, v) in self.settings.inputs.iter().zip(&values) {
            let _ = engine.write_variable(input.var, &[*v], Quality::Good);
        }
        self.succeed(engine);
    }

    /// Write every output, limited; while faulted, the safe or last good values.
    fn write(&mut self, engine: &mut Engine) {
        if self.client.is_none() {
            return;
        }
        for (k, o) in self.settings.outputs.iter().enumerate() {
            let value = match (&self.alarm, o.safe) {
                (Some(_), Some(safe)) => safe,
                (Some(_), None) if !self.last_good[k].is_nan() => self.last_good[k],
                // Healthy, or faulted before anything was written: the variable, limited.
                _ => {
                    let v = o.limits.apply(engine.pool.data(o.var)[0]);
                    if self.alarm.is_none() {
                        self.last_good[k] = v;
                    }
                    v
                }
            };
            self.raw_out[k] = o.scale.to_raw(value);
        }
        let client = self.client.as_mut().expect("checked above");
        for span in &self.writes {
            let values: Vec<u16> = span.points.iter().map(|&k| self.raw_out[k]).collect();
            if let Err(fault) = client.write(span.start, &values) {
                self.fail(engine, fault);
                return;
            }
        }
    }

    fn mark_inputs(&self, engine: &mut Engine, quality: Quality) {
        for input in &self.settings.inputs {
            let value = engine.pool.data(input.var)[0];
            let _ = engine.write_variable(input.var, &[value], quality);
        }
    }

    /// A transaction failed (or the port could not be opened).
    fn fail(&mut self, engine: &mut Engine, fault: Fault) {
        let s = &self.settings;
        self.mark_inputs(engine, Quality::Bad);
        self.good_cycles = 0;
        engine.pool.set_scalar(s.alarm_var, 1.0);
        engine.pool.set_scalar(s.fault_var, fault.code());
        if matches!(fault, Fault::PortLost(_)) && self.client.take().is_some() {
            let wait = self.backoff.failed(Instant::now());
            tracing::warn!("serial device '{}': {fault}; closed, reopening in {wait:?}", s.name);
        }
        if self.alarm.is_none() {
            let mut parked = Vec::new();
            for &li in &s.loops {
                if engine.loop_mode(li) == Mode::Auto {
                    engine.set_loop_mode(li, Mode::Manual).expect("manual is never refused");
                    parked.push(li);
                }
            }
            tracing::warn!(
                "serial device '{}': {fault}: inputs bad, outputs held, {} loop(s) to manual",
                s.name,
                parked.len()
            );
            self.parked = parked;
        } else if self.alarm.as_ref().map(Fault::code) != Some(fault.code()) {
            tracing::warn!("serial device '{}': {fault}", s.name);
        }
        self.alarm = Some(fault);
    }

    /// A read cycle succeeded.
    fn succeed(&mut self, engine: &mut Engine) {
        if self.alarm.is_none() {
            return;
        }
        self.good_cycles += 1;
        let s = &self.settings;
        if self.good_cycles < s.resume_after {
            return;
        }
        self.alarm = None;
        engine.pool.set_scalar(s.alarm_var, 0.0);
        engine.pool.set_scalar(s.fault_var, 0.0);
        let parked = std::mem::take(&mut self.parked);
        match s.resume {
            Resume::Auto => {
                // A loop the operator switched meanwhile is theirs: only manual ones resume.
                let mut resumed = 0;
                for li in parked {
                    if engine.loop_mode(li) != Mode::Manual {
                        continue;
                    }
                    // Refused while another source (a stale remote input) still holds the loop.
                    match engine.set_loop_mode(li, Mode::Auto) {
                        Ok(()) => resumed += 1,
                        Err(why) => tracing::warn!("serial device '{}': healthy again, but {why}", s.name),
                    }
                }
                tracing::info!("serial device '{}': healthy again; {resumed} loop(s) back to auto", s.name);
            }
            Resume::Operator => tracing::info!(
                "serial device '{}': healthy again; {} loop(s) stay in manual until the operator switches them",
                s.name,
                parked.len()
            ),
        }
    }
}
