//! Values as a config writes them (and a schedule or an operator sends them): TOML numbers,
//! arrays, matrices and transfer functions made into port values of a shape, durations, and
//! variable names. The wiring, the schedule, the serial settings and operator commands share them.

use crate::diag::Reporter;
use crate::duration;
use crate::ffi::plugin::PortMeta;
use multicon_sdk::limits::MAX_PORT_VALUES;
use multicon_sdk::{Kind, Shape, transfer_function_data};
use std::time::Duration;
use toml::Spanned;

/// A duration written as seconds or as a string like "100ms", or an error at its place.
pub fn duration_value(value: &Spanned<toml::Value>, what: &str, r: &mut Reporter) -> Option<Duration> {
    duration(value.get_ref(), what).map_err(|e| r.error(value.span(), e)).ok()
}

/// A positive duration written as seconds (a number) or as a string like "100ms"; the error
/// starts with `what`.
pub fn duration(value: &toml::Value, what: &str) -> Result<Duration, String> {
    let parsed = match value {
        toml::Value::String(s) => duration::parse_duration(s),
        other => seconds(other).and_then(duration::seconds_to_duration),
    };
    parsed.map_err(|e| format!("{what}: {e}"))
}

/// The seconds a duration value says (a number, or a string like "100ms"), unchecked.
pub fn seconds(value: &toml::Value) -> Result<f64, String> {
    match value {
        toml::Value::Integer(i) => Ok(*i as f64),
        toml::Value::Float(f) => Ok(*f),
        toml::Value::String(s) => duration::parse_seconds(s),
        other => Err(format!("must be a number of seconds or a string like \"100ms\", not a {}", other.type_str())),
    }
}

/// Whether `name` may name a pool variable.
pub fn valid_variable_name(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('/')
        && !name.ends_with('/')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/'))
}

/// The default value of a port, shaped.
pub fn default_value(port: &PortMeta) -> (Shape, Vec<f64>) {
    let mut shape = port.shape;
    match shape.kind {
        Kind::Vector if shape.dim0 == 0 => shape.dim0 = port.default.len() as u32,
        Kind::Matrix if !shape.is_concrete() => {
            shape.dim0 = if port.default.is_empty() { 0 } else { 1 };
            shape.dim1 = port.default.len() as u32;
        }
        Kind::TransferFunction if !shape.is_concrete() => {
            // An open transfer function defaults to the identity, 1/1, with an unset sample time.
            return (Shape::transfer_function(1, 1), vec![1.0, 1.0, 0.0]);
        }
        _ => {}
    }
    let data = if port.default.len() == shape.len() { port.default.clone() } else { vec![0.0; shape.len()] };
    (shape, data)
}

/// Which numbers a value given in a config (or by a schedule, or an operator) may hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Numbers {
    /// Finite ones only: every variable, and every port that does not declare otherwise.
    Finite,
    /// NaN and ±infinity too (`inf`, `nan` in TOML): a port flagged `MC_PORT_NON_FINITE`.
    Any,
}

impl Numbers {
    /// What a port takes.
    pub fn of(port: &PortMeta) -> Numbers {
        if port.non_finite { Numbers::Any } else { Numbers::Finite }
    }
}

/// Convert a TOML value to a value of `shape` (a zero dimension takes the value's size),
/// holding only the `numbers` allowed and at most `MC_MAX_PORT_VALUES` of them.
pub fn value_for_port(value: &toml::Value, shape: Shape, numbers: Numbers) -> Result<(Shape, Vec<f64>), String> {
    let (got_shape, data) = match shape.kind {
        Kind::Scalar => (Shape::scalar(), vec![number(value, numbers)?]),
        Kind::Flag => (Shape::flag(), vec![flag(value)?]),
        Kind::Vector => {
            let v = number_array(value, numbers)?;
            (Shape::vector(v.len() as u32), v)
        }
        Kind::Matrix => matrix(value, numbers)?,
        Kind::TransferFunction => transfer_function(value, numbers)?,
    };
    let fits = |want: u32, got: u32| want == 0 || want == got;
    if !fits(shape.dim0, got_shape.dim0) || !fits(shape.dim1, got_shape.dim1) {
        return Err(format!("expected a {shape}, got a {got_shape}"));
    }
    Ok((got_shape, data))
}

/// The shape a TOML value has on its own: for `[variables]` (finite numbers only).
pub fn value_of_own_shape(value: &toml::Value) -> Result<(Shape, Vec<f64>), String> {
    let finite = Numbers::Finite;
    match value {
        toml::Value::Integer(_) | toml::Value::Float(_) => Ok((Shape::scalar(), vec![number(value, finite)?])),
        toml::Value::Boolean(b) => Ok((Shape::flag(), vec![f64::from(u8::from(*b))])),
        toml::Value::Array(a) if a.first().is_some_and(|x| x.is_array()) => matrix(value, finite),
        toml::Value::Array(_) => number_array(value, finite).map(|v| (Shape::vector(v.len() as u32), v)),
        toml::Value::Table(_) => transfer_function(value, finite),
        other => Err(format!(
            "a {} is not a value (expected a number, boolean, array or {{ num, den, ts }})",
            other.type_str()
        )),
    }
}

fn number(value: &toml::Value, numbers: Numbers) -> Result<f64, String> {
    match value {
        toml::Value::Integer(i) => Ok(*i as f64),
        toml::Value::Float(f) if f.is_finite() || numbers == Numbers::Any => Ok(*f),
        toml::Value::Float(f) => Err(format!("expected a finite number, got {f}")),
        other => Err(format!("expected a number, got {}", a_type(other))),
    }
}

fn flag(value: &toml::Value) -> Result<f64, String> {
    match value {
        toml::Value::Boolean(b) => Ok(f64::from(u8::from(*b))),
        toml::Value::Integer(0) => Ok(0.0),
        toml::Value::Integer(1) => Ok(1.0),
        other => Err(format!("expected true or false, got {other}")),
    }
}

/// At most `MC_MAX_PORT_VALUES` numbers: what a port or variable may hold.
fn check_count(count: usize) -> Result<(), String> {
    if count > MAX_PORT_VALUES {
        return Err(format!("{count} numbers: a value holds at most {MAX_PORT_VALUES} (MC_MAX_PORT_VALUES)"));
    }
    Ok(())
}

fn number_array(value: &toml::Value, numbers: Numbers) -> Result<Vec<f64>, String> {
    match value {
        toml::Value::Array(a) => {
            check_count(a.len())?;
            a.iter().enumerate().map(|(i, x)| number(x, numbers).map_err(|e| format!("element {i}: {e}"))).collect()
        }
        other => Err(format!("expected an array of numbers, got {}", a_type(other))),
    }
}

fn matrix(value: &toml::Value, numbers: Numbers) -> Result<(Shape, Vec<f64>), String> {
    let toml::Value::Array(rows) = value else {
        return Err(format!("expected an array of rows, got {}", a_type(value)));
    };
    let mut data = Vec::new();
    let mut cols = None;
    for (i, row) in rows.iter().enumerate() {
        let row = number_array(row, numbers).map_err(|e| format!("row {i}: {e}"))?;
        if *cols.get_or_insert(row.len()) != row.len() {
            return Err(format!("row {i} has {} columns, row 0 has {}", row.len(), cols.unwrap_or(0)));
        }
        data.extend(row);
        check_count(data.len())?;
    }
    Ok((Shape::matrix(rows.len() as u32, cols.unwrap_or(0) as u32), data))
}

fn transfer_function(value: &toml::Value, numbers: Numbers) -> Result<(Shape, Vec<f64>), String> {
    let toml::Value::Table(t) = value else {
        return Err(format!("expected {{ num = [...], den = [...], ts = seconds }}, got {}", a_type(value)));
    };
    if let Some(k) = t.keys().find(|k| !matches!(k.as_str(), "num" | "den" | "ts")) {
        return Err(format!("unknown key '{k}' in a transfer function (expected num, den, ts)"));
    }
    let part = |key: &str| {
        let value = t.get(key).ok_or_else(|| format!("a transfer function needs {key}"))?;
        number_array(value, numbers).map_err(|e| format!("{key}: {e}"))
    };
    let (num, den) = (part("num")?, part("den")?);
    check_count(num.len() + den.len() + 1)?;
    if num.is_empty() || den.is_empty() || den[0] == 0.0 {
        return Err("num and den must not be empty and den[0] must not be 0".into());
    }
    let ts = t.get("ts").map(|ts| number(ts, Numbers::Finite)).transpose().map_err(|e| format!("ts: {e}"))?;
    let ts = ts.unwrap_or(0.0);
    Ok((Shape::transfer_function(num.len() as u32, den.len() as u32), transfer_function_data(&num, &den, ts)))
}

/// A TOML value's type with its article, for messages: "an array", "a string".
pub(crate) fn a_type(value: &toml::Value) -> String {
    let t = value.type_str();
    let article = if t.starts_with(['a', 'e', 'i', 'o', 'u']) { "an" } else { "a" };
    format!("{article} {t}")
}
