//! Safe views of the ABI's values: shapes, kinds and borrowed `f64` data.

use crate::abi;
use std::fmt;

/// What a value is. Mirrors the `MC_KIND_*` constants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    /// One number.
    Scalar,
    /// One number, 0.0 for false and 1.0 for true.
    Flag,
    /// `dim0` numbers.
    Vector,
    /// `dim0` rows by `dim1` columns, row-major.
    Matrix,
    /// A transfer function in powers of z^-1: `dim0` numerator and `dim1` denominator
    /// coefficients, then the sample time.
    TransferFunction,
}

impl Kind {
    /// The ABI's `MC_KIND_*` constant.
    pub const fn to_raw(self) -> u32 {
        match self {
            Kind::Scalar => abi::MC_KIND_SCALAR,
            Kind::Flag => abi::MC_KIND_FLAG,
            Kind::Vector => abi::MC_KIND_VECTOR,
            Kind::Matrix => abi::MC_KIND_MATRIX,
            Kind::TransferFunction => abi::MC_KIND_TRANSFER_FUNCTION,
        }
    }

    /// The kind of an `MC_KIND_*` constant; `None` for an unknown one.
    pub const fn from_raw(raw: u32) -> Option<Kind> {
        match raw {
            abi::MC_KIND_SCALAR => Some(Kind::Scalar),
            abi::MC_KIND_FLAG => Some(Kind::Flag),
            abi::MC_KIND_VECTOR => Some(Kind::Vector),
            abi::MC_KIND_MATRIX => Some(Kind::Matrix),
            abi::MC_KIND_TRANSFER_FUNCTION => Some(Kind::TransferFunction),
            _ => None,
        }
    }

    /// The kind's name for messages ("scalar", "transfer function", ...).
    pub const fn name(self) -> &'static str {
        match self {
            Kind::Scalar => "scalar",
            Kind::Flag => "flag",
            Kind::Vector => "vector",
            Kind::Matrix => "matrix",
            Kind::TransferFunction => "transfer function",
        }
    }
}

/// Kind plus dimensions. A zero dimension in a port specification means "set per instance".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Shape {
    /// What the value is.
    pub kind: Kind,
    /// Vector length, matrix rows, or numerator length (1 for scalars and flags).
    pub dim0: u32,
    /// Matrix columns, or denominator length (1 for scalars, flags and vectors).
    pub dim1: u32,
}

impl Shape {
    /// One number.
    pub const fn scalar() -> Shape {
        Shape { kind: Kind::Scalar, dim0: 1, dim1: 1 }
    }
    /// One number read as true (non-zero) or false.
    pub const fn flag() -> Shape {
        Shape { kind: Kind::Flag, dim0: 1, dim1: 1 }
    }
    /// A vector of `len` elements; `len = 0` means the instance decides.
    pub const fn vector(len: u32) -> Shape {
        Shape { kind: Kind::Vector, dim0: len, dim1: 1 }
    }
    /// A `rows` by `cols` matrix, row-major; a zero dimension means the instance decides.
    pub const fn matrix(rows: u32, cols: u32) -> Shape {
        Shape { kind: Kind::Matrix, dim0: rows, dim1: cols }
    }
    /// A transfer function with `num` numerator and `den` denominator coefficients.
    pub const fn transfer_function(num: u32, den: u32) -> Shape {
        Shape { kind: Kind::TransferFunction, dim0: num, dim1: den }
    }

    /// True when every dimension is known.
    pub const fn is_concrete(&self) -> bool {
        self.dim0 > 0 && self.dim1 > 0
    }

    /// Number of `f64`s a value of this shape occupies.
    pub const fn len(&self) -> usize {
        let (a, b) = (self.dim0 as usize, self.dim1 as usize);
        match self.kind {
            Kind::Scalar | Kind::Flag => 1,
            Kind::Vector => a,
            Kind::Matrix => a * b,
            Kind::TransferFunction => a + b + 1,
        }
    }

    /// True when a value of this shape holds no numbers.
    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The ABI's form.
    pub const fn to_raw(self) -> abi::McShape {
        abi::McShape { kind: self.kind.to_raw(), dim0: self.dim0, dim1: self.dim1 }
    }

    /// The shape of an ABI value; `None` for an unknown kind.
    pub const fn from_raw(raw: abi::McShape) -> Option<Shape> {
        match Kind::from_raw(raw.kind) {
            Some(kind) => Some(Shape { kind, dim0: raw.dim0, dim1: raw.dim1 }),
            None => None,
        }
    }
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let dim = |d: u32| {
            if d == 0 { "n".to_string() } else { d.to_string() }
        };
        match self.kind {
            Kind::Scalar | Kind::Flag => write!(f, "{}", self.kind.name()),
            Kind::Vector => write!(f, "vector[{}]", dim(self.dim0)),
            Kind::Matrix => write!(f, "matrix[{}x{}]", dim(self.dim0), dim(self.dim1)),
            Kind::TransferFunction => {
                write!(f, "transfer function[{}/{}]", dim(self.dim0), dim(self.dim1))
            }
        }
    }
}

/// A borrowed value: data laid out as the shape says.
#[derive(Debug, Clone, Copy)]
pub struct ValueRef<'a> {
    /// Kind and dimensions.
    pub shape: Shape,
    /// The numbers: `shape.len()` of them.
    pub data: &'a [f64],
}

impl<'a> ValueRef<'a> {
    /// The first element: the value of a scalar.
    pub fn scalar(&self) -> f64 {
        self.data.first().copied().unwrap_or(0.0)
    }
    /// A flag's value: any non-zero reads as true.
    pub fn flag(&self) -> bool {
        self.scalar() != 0.0
    }
    /// The numbers.
    pub fn as_slice(&self) -> &'a [f64] {
        self.data
    }
    /// A matrix's element at `row`, `col` (row-major).
    pub fn at(&self, row: usize, col: usize) -> f64 {
        self.data[row * self.shape.dim1 as usize + col]
    }
    /// A transfer function's numerator, denominator and sample time.
    pub fn transfer_function(&self) -> Option<TfRef<'a>> {
        if self.shape.kind != Kind::TransferFunction || self.data.len() != self.shape.len() {
            return None;
        }
        let n = self.shape.dim0 as usize;
        let d = self.shape.dim1 as usize;
        Some(TfRef { num: &self.data[..n], den: &self.data[n..n + d], sample_time: self.data[n + d] })
    }
}

/// A transfer function in powers of z^-1, borrowed from a value.
#[derive(Debug, Clone, Copy)]
pub struct TfRef<'a> {
    /// Numerator coefficients, ascending powers of z^-1.
    pub num: &'a [f64],
    /// Denominator coefficients, ascending powers of z^-1.
    pub den: &'a [f64],
    /// Sample time in seconds.
    pub sample_time: f64,
}

/// Lay out a transfer function as a value's data: numerator, denominator, sample time.
pub fn transfer_function_data(num: &[f64], den: &[f64], sample_time: f64) -> Vec<f64> {
    let mut data = Vec::with_capacity(num.len() + den.len() + 1);
    data.extend_from_slice(num);
    data.extend_from_slice(den);
    data.push(sample_time);
    data
}

/// A transfer-function output that depends only on the plugin's model and the sample time: the
/// value is rebuilt when the sample time changes or the model is [invalidated](Self::invalidate),
/// and only copied out otherwise, so a step does not allocate.
#[derive(Debug, Clone, Default)]
pub struct ModelOutput {
    value: Vec<f64>,
    sample_time: Option<f64>,
}

impl ModelOutput {
    /// The model changed: the next [`ModelOutput::get`] rebuilds the value.
    pub fn invalidate(&mut self) {
        self.sample_time = None;
    }

    /// The value at `sample_time`; `model` gives (num, den) when it must be rebuilt.
    pub fn get(&mut self, sample_time: f64, model: impl FnOnce() -> (Vec<f64>, Vec<f64>)) -> &[f64] {
        if self.sample_time != Some(sample_time) {
            let (num, den) = model();
            self.value = transfer_function_data(&num, &den, sample_time);
            self.sample_time = Some(sample_time);
        }
        &self.value
    }
}

/// Operating mode of a loop as a plugin sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// The operator (or a fault) holds the outputs; controllers track them.
    Manual,
    /// Controllers compute their outputs.
    Auto,
}

impl Mode {
    /// The ABI's `MC_MODE_*` constant.
    pub const fn to_raw(self) -> u32 {
        match self {
            Mode::Manual => abi::MC_MODE_MANUAL,
            Mode::Auto => abi::MC_MODE_AUTO,
        }
    }
    /// Unknown values read as manual: the safe side.
    pub const fn from_raw(raw: u32) -> Mode {
        if raw == abi::MC_MODE_AUTO { Mode::Auto } else { Mode::Manual }
    }
    /// "manual" or "auto".
    pub const fn name(self) -> &'static str {
        match self {
            Mode::Manual => "manual",
            Mode::Auto => "auto",
        }
    }
}

/// A plugin's numeric state as bytes for `save_state`: little-endian f64s.
pub fn state_to_bytes(state: &[f64]) -> Vec<u8> {
    state.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The inverse of [`state_to_bytes`]; `what` names the plugin in the error.
pub fn state_from_bytes(bytes: &[u8], what: &str) -> Result<Vec<f64>, String> {
    if !bytes.len().is_multiple_of(8) {
        return Err(format!("{what} state is a whole number of f64s, got {} bytes", bytes.len()));
    }
    Ok(bytes.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_model_output_is_rebuilt_only_for_a_new_sample_time_or_model() {
        let mut out = ModelOutput::default();
        let mut builds = 0;
        let mut get = |out: &mut ModelOutput, ts: f64, gain: f64| {
            out.get(ts, || {
                builds += 1;
                (vec![gain], vec![1.0, -0.5])
            })
            .to_vec()
        };
        assert_eq!(get(&mut out, 8.0, 2.0), [2.0, 1.0, -0.5, 8.0]);
        assert_eq!(get(&mut out, 8.0, 3.0), [2.0, 1.0, -0.5, 8.0], "same sample time: the built value");
        assert_eq!(get(&mut out, 4.0, 3.0), [3.0, 1.0, -0.5, 4.0], "another sample time: rebuilt");
        out.invalidate();
        assert_eq!(get(&mut out, 4.0, 5.0), [5.0, 1.0, -0.5, 4.0], "invalidated: rebuilt");
        assert_eq!(builds, 3);
    }
}
