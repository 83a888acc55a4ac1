//! The `[[serial]]` config sections, checked, with their variables in the pool.
//!
//! Building a system takes two steps here: [`declare_variables`] before instances' inputs are
//! bound (so a task can read a device input, and a second writer of it is refused), and
//! [`from_config`] once the loops are known (which loops a device serves follows from which
//! tasks read its inputs or write its outputs).

use crate::config::{SerialInputSection, SerialOutputSection, SerialSection};
use crate::diag::Reporter;
use crate::modbus::line::{self as serial, LineSettings};
use crate::modbus::plan;
use crate::modbus::protocol::Table;
use crate::modbus::scaling::{Limits, Scale};
use crate::plan::LoopPlan;
use crate::pool::{Pool, VarId, Variable, Writer};
use multicon_sdk::{Kind, Shape};
use std::collections::HashSet;
use std::time::Duration;
use toml::Spanned;

pub const DEFAULT_BAUD: u32 = 19_200;
pub const DEFAULT_TIMEOUT: Duration = Duration::from_millis(100);
pub const DEFAULT_RECONNECT: Duration = Duration::from_millis(100);
pub const DEFAULT_RECONNECT_MAX: Duration = Duration::from_secs(5);
pub const DEFAULT_RESUME_AFTER: u32 = 3;

/// What happens to the loops a fault put in manual once the device is healthy again.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resume {
    /// They stay in manual until the operator switches them (e.g. `multicon mode`).
    Operator,
    /// They return to auto (bumplessly: every task is told).
    Auto,
}

#[derive(Debug, Clone, PartialEq)]
pub struct InputPoint {
    pub var: VarId,
    pub table: Table,
    pub register: u16,
    pub scale: Scale,
}

#[derive(Debug, Clone, PartialEq)]
pub struct OutputPoint {
    pub var: VarId,
    pub register: u16,
    pub scale: Scale,
    pub limits: Limits,
    pub safe: Option<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct DeviceSettings {
    pub name: String,
    pub line: LineSettings,
    pub unit: u8,
    pub timeout: Duration,
    pub reconnect: Duration,
    pub reconnect_max: Duration,
    pub resume: Resume,
    pub resume_after: u32,
    pub inputs: Vec<InputPoint>,
    pub outputs: Vec<OutputPoint>,
    /// `<name>.alarm`: 1 while the device is faulted.
    pub alarm_var: VarId,
    /// `<name>.fault`: the fault's code while faulted (see `modbus::Fault::code`), else 0.
    pub fault_var: VarId,
    /// Loops it serves: read before and written after each of their ticks.
    pub loops: Vec<usize>,
}

/// Add every device's status variables and inputs to the pool.
pub fn declare_variables(sections: &[SerialSection], pool: &mut Pool, r: &mut Reporter) {
    let mut names = HashSet::new();
    for s in sections {
        let device = s.name.get_ref();
        let valid = !device.is_empty() && device.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !valid {
            r.error(s.name.span(), format!("serial device name '{device}' must be letters, digits, '_' or '-'"));
            continue;
        }
        if !names.insert(device.clone()) {
            r.error(s.name.span(), format!("duplicate serial device '{device}'"));
            continue;
        }
        let status = [
            ("alarm", Shape::flag(), "1 while the device is faulted (inputs bad, loops in manual)"),
            ("fault", Shape::scalar(), "fault code: 1 time-out, 2 CRC, 3 malformed, 4 exception, 5 port lost; 0 none"),
        ];
        for (suffix, shape, description) in status {
            add(pool, r, &s.name, format!("{device}.{suffix}"), shape, 0.0, "", description, Writer::Host);
        }
        for input in &s.inputs {
            let name = input.var.get_ref();
            if !crate::values::valid_variable_name(name) {
                r.error(input.var.span(), format!("'{name}' is not a valid variable name"));
                continue;
            }
            let initial = match &input.initial {
                Some(v) if !v.get_ref().is_finite() => {
                    r.error(
                        v.span(),
                        format!("serial input '{name}': initial must be a finite number, got {}", v.get_ref()),
                    );
                    0.0
                }
                Some(v) => *v.get_ref(),
                None => 0.0,
            };
            let unit = input.unit.as_ref().map(|u| u.get_ref().as_str()).unwrap_or("");
            let description = format!("register {} of serial device {device}", input.register.get_ref());
            let writer = Writer::Driver { device: device.clone() };
            add(pool, r, &input.var, name.clone(), Shape::scalar(), initial, unit, &description, writer);
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn add(
    pool: &mut Pool,
    r: &mut Reporter,
    at: &Spanned<String>,
    name: String,
    shape: Shape,
    value: f64,
    unit: &str,
    description: &str,
    writer: Writer,
) {
    let var = Variable {
        name: name.clone(),
        shape,
        unit: unit.into(),
        description: description.into(),
        writer: writer.clone(),
    };
    if let Err(existing) = pool.add(var, &[value]) {
        let other = pool.get(existing).writer.describe();
        r.error(at.span(), format!("variable '{name}' has two writers: {other} and {}", writer.describe()));
    }
}

/// Check every section; devices with errors are left out (the errors are reported).
pub fn from_config(
    sections: &[SerialSection],
    pool: &Pool,
    loops: &[LoopPlan],
    r: &mut Reporter,
) -> Vec<DeviceSettings> {
    let devices: Vec<(&SerialSection, DeviceSettings)> =
        sections.iter().filter_map(|s| device(s, pool, loops, r).map(|d| (s, d))).collect();
    for (li, l) in loops.iter().enumerate() {
        check_fault_time(l, devices.iter().filter(|(_, d)| d.loops.contains(&li)), r);
    }
    devices.into_iter().map(|(_, d)| d).collect()
}

/// Above this share of a loop's period, its devices' worst-case faulty cycle leaves too
/// little time for the tasks and the scheduling jitter: a warning.
pub const FAULT_TIME_WARNING: f64 = 0.75;

impl DeviceSettings {
    /// The read requests of one cycle.
    pub fn read_spans(&self) -> Vec<plan::ReadSpan> {
        let points: Vec<_> = self.inputs.iter().map(|i| (i.table, i.register)).collect();
        plan::reads(&points)
    }

    /// The write requests of one cycle.
    pub fn write_spans(&self) -> Vec<plan::WriteSpan> {
        let registers: Vec<u16> = self.outputs.iter().map(|o| o.register).collect();
        plan::writes(&registers)
    }

    /// The longest one faulty read-and-write cycle takes (see [`crate::modbus::timing`]).
    pub fn worst_case_cycle(&self) -> Duration {
        crate::modbus::timing::worst_case_cycle(&self.line, self.timeout, &self.read_spans(), &self.write_spans())
    }
}

/// A loop's devices are read and written one after another at every tick, so their faulty
/// cycles add up: a sum not under the period would skip ticks (and lose historian rows) for
/// as long as the fault lasts, an error; one above [`FAULT_TIME_WARNING`] of it a warning.
fn check_fault_time<'a>(
    l: &LoopPlan,
    devices: impl Iterator<Item = &'a (&'a SerialSection, DeviceSettings)>,
    r: &mut Reporter,
) {
    let devices: Vec<_> = devices.collect();
    let Some((last, _)) = devices.last() else { return };
    let worst: Duration = devices.iter().map(|(_, d)| d.worst_case_cycle()).sum();
    let names: Vec<String> = devices.iter().map(|(_, d)| format!("'{}'", d.name)).collect();
    let share = worst.as_secs_f64() / l.period.as_secs_f64();
    let what = format!(
        "a faulty read-write cycle of serial device {} can take {:.0} ms (time-outs, replies and drains, \
         see docs/serial.md), {:.0} % of loop '{}''s period of {:?}",
        names.join(", "),
        worst.as_secs_f64() * 1e3,
        share * 100.0,
        l.name,
        l.period
    );
    if share >= 1.0 {
        r.error(
            last.name.span(),
            format!("{what}: during a fault ticks would be skipped and historian rows lost; shorten the time-out or lengthen the period"),
        );
    } else if share > FAULT_TIME_WARNING {
        tracing::warn!("{what}: little is left for the tasks and scheduling jitter during a fault");
    }
}

fn device(s: &SerialSection, pool: &Pool, loops: &[LoopPlan], r: &mut Reporter) -> Option<DeviceSettings> {
    let name = s.name.get_ref().clone();
    let errors_before = r.found.len();
    let line = LineSettings {
        path: s.port.get_ref().clone(),
        baud: int(&s.baud, "baud", 1..=4_000_000, r).map_or(DEFAULT_BAUD, |b| b as u32),
        parity: s
            .parity
            .as_ref()
            .and_then(|p| checked(p, serial::parity(p.get_ref()), r).ok())
            .unwrap_or(serialport::Parity::Even),
        data_bits: s
            .data_bits
            .as_ref()
            .and_then(|b| checked(b, serial::data_bits(*b.get_ref()), r).ok())
            .unwrap_or(serialport::DataBits::Eight),
        stop_bits: s
            .stop_bits
            .as_ref()
            .and_then(|b| checked(b, serial::stop_bits(*b.get_ref()), r).ok())
            .unwrap_or(serialport::StopBits::One),
    };
    let unit = int(&s.slave, "slave", 1..=247, r).unwrap_or(1) as u8;
    let timeout = duration(&s.timeout, "timeout", r).unwrap_or(DEFAULT_TIMEOUT);
    let reconnect = duration(&s.reconnect, "reconnect", r).unwrap_or(DEFAULT_RECONNECT);
    let reconnect_max = duration(&s.reconnect_max, "reconnect_max", r).unwrap_or(DEFAULT_RECONNECT_MAX);
    let resume = match s.resume.as_ref().map(|v| (v, v.get_ref().as_str())) {
        None | Some((_, "operator")) => Resume::Operator,
        Some((_, "auto")) => Resume::Auto,
        Some((v, other)) => {
            r.error(v.span(), format!("resume must be \"operator\" or \"auto\", not \"{other}\""));
            Resume::Operator
        }
    };
    let resume_after =
        int(&s.resume_after, "resume_after", 1..=1_000_000, r).map_or(DEFAULT_RESUME_AFTER, |n| n as u32);
    if s.inputs.is_empty() && s.outputs.is_empty() {
        r.error(s.name.span(), format!("serial device '{name}' has no [[serial.input]] or [[serial.output]]"));
    }
    let inputs: Vec<InputPoint> = s.inputs.iter().filter_map(|i| input(i, pool, r)).collect();
    let outputs: Vec<OutputPoint> = s.outputs.iter().filter_map(|o| output(o, pool, r)).collect();
    let mut written = HashSet::new();
    for (o, section) in outputs.iter().zip(&s.outputs) {
        if !written.insert(o.register) {
            r.error(section.register.span(), format!("two outputs of '{name}' write holding register {}", o.register));
        }
    }
    let served: Vec<usize> = loops
        .iter()
        .enumerate()
        .filter(|(_, l)| {
            l.tasks.iter().any(|t| {
                t.inputs.iter().any(|b| inputs.iter().any(|i| i.var == b.var))
                    || t.outputs.iter().any(|v| outputs.iter().any(|o| o.var == *v))
            })
        })
        .map(|(li, _)| li)
        .collect();
    if served.is_empty() && !(s.inputs.is_empty() && s.outputs.is_empty()) {
        r.error(
            s.name.span(),
            format!("no loop uses serial device '{name}': no task reads its inputs or writes its outputs"),
        );
    }
    let (alarm_var, fault_var) = (pool.id(&format!("{name}.alarm"))?, pool.id(&format!("{name}.fault"))?);
    if r.found.len() > errors_before {
        return None;
    }
    Some(DeviceSettings {
        name,
        line,
        unit,
        timeout,
        reconnect,
        reconnect_max,
        resume,
        resume_after,
        inputs,
        outputs,
        alarm_var,
        fault_var,
        loops: served,
    })
}

fn input(s: &SerialInputSection, pool: &Pool, r: &mut Reporter) -> Option<InputPoint> {
    // Declared by `declare_variables`; missing if its name was refused there.
    let var = pool.id(s.var.get_ref())?;
    let table = match s.table.as_ref().map(|t| (t, t.get_ref().as_str())) {
        None | Some((_, "input")) => Table::Input,
        Some((_, "holding")) => Table::Holding,
        Some((t, other)) => {
            r.error(t.span(), format!("table must be \"input\" or \"holding\", not \"{other}\""));
            return None;
        }
    };
    let register = register(&s.register, r)?;
    let scale = scale(&s.raw, &s.eng, r)?;
    Some(InputPoint { var, table, register, scale })
}

fn output(s: &SerialOutputSection, pool: &Pool, r: &mut Reporter) -> Option<OutputPoint> {
    let name = s.var.get_ref();
    let Some(var) = pool.id(name) else {
        r.error(s.var.span(), format!("serial output '{name}': no such variable (nothing writes it)"));
        return None;
    };
    if !matches!(pool.get(var).shape.kind, Kind::Scalar | Kind::Flag) {
        r.error(
            s.var.span(),
            format!("serial output '{name}' is a {}: only scalars go to a register", pool.get(var).shape),
        );
        return None;
    }
    let register = register(&s.register, r)?;
    let scale = scale(&s.raw, &s.eng, r)?;
    let limits = match &s.limits {
        Some(l) => pair(l, "limits", r).and_then(|(lo, hi)| checked(l, Limits::new(lo, hi), r).ok())?,
        None => Limits { lo: scale.eng.0.min(scale.eng.1), hi: scale.eng.0.max(scale.eng.1) },
    };
    let safe = match &s.safe {
        // NaN is in no range: refused here with the limits.
        Some(v) if !(limits.lo..=limits.hi).contains(v.get_ref()) => {
            r.error(
                v.span(),
                format!("safe value {} is outside the limits [{}, {}]", v.get_ref(), limits.lo, limits.hi),
            );
            return None;
        }
        v => v.as_ref().map(|v| *v.get_ref()),
    };
    Some(OutputPoint { var, register, scale, limits, safe })
}

fn register(value: &Spanned<i64>, r: &mut Reporter) -> Option<u16> {
    let v = *value.get_ref();
    u16::try_from(v).map_err(|_| r.error(value.span(), format!("register must be 0-65535, got {v}"))).ok()
}

fn scale(raw: &Spanned<Vec<f64>>, eng: &Spanned<Vec<f64>>, r: &mut Reporter) -> Option<Scale> {
    let (raw_range, eng_range) = (pair(raw, "raw", r)?, pair(eng, "eng", r)?);
    checked(raw, Scale::new(raw_range, eng_range), r).ok()
}

fn pair(value: &Spanned<Vec<f64>>, what: &str, r: &mut Reporter) -> Option<(f64, f64)> {
    match value.get_ref().as_slice() {
        &[lo, hi] => Some((lo, hi)),
        other => {
            r.error(value.span(), format!("{what} must be [lo, hi], got {} numbers", other.len()));
            None
        }
    }
}

fn int(
    value: &Option<Spanned<i64>>,
    what: &str,
    range: std::ops::RangeInclusive<i64>,
    r: &mut Reporter,
) -> Option<i64> {
    let v = value.as_ref()?;
    if range.contains(v.get_ref()) {
        Some(*v.get_ref())
    } else {
        r.error(v.span(), format!("{what} must be {}-{}, got {}", range.start(), range.end(), v.get_ref()));
        None
    }
}

fn duration(value: &Option<Spanned<toml::Value>>, what: &str, r: &mut Reporter) -> Option<Duration> {
    crate::values::duration_value(value.as_ref()?, what, r)
}

/// Report an error at `at`'s place; `Err(())` then.
fn checked<T, V>(at: &Spanned<V>, result: Result<T, String>, r: &mut Reporter) -> Result<T, ()> {
    result.map_err(|e| r.error(at.span(), e))
}
