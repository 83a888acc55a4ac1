//! The pool: every named variable of a run, with its shape, data and who writes it.
//!
//! Thesis section 6.2, recommendation 1: values of any size (scalars, vectors, matrices,
//! transfer functions), not 100 floats. Storage is fixed once the system is built, so a control
//! step never allocates.

use multicon_sdk::{Kind, Shape};
use std::collections::HashMap;

pub type VarId = usize;

/// Who may write a variable. Exactly one writer per variable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Writer {
    /// Output port `port` of instance `instance`.
    Output { instance: String, port: String },
    /// Parameter `port` of instance `instance`: changed by the operator, applied by the plugin.
    Parameter { instance: String, port: String },
    /// Declared in `[variables]`: set by the operator (or from outside, later).
    Declared,
    /// Kept by the host (a loop's mode, its overrun count, a device's alarm).
    Host,
    /// Read from process I/O device `device` (`[[serial]]`), with a quality.
    Driver { device: String },
    /// An input nothing writes: it keeps the port's default.
    Default { instance: String, port: String },
}

impl Writer {
    pub fn describe(&self) -> String {
        match self {
            Writer::Output { instance, port } => format!("output {instance}.{port}"),
            Writer::Parameter { instance, port } => format!("parameter {instance}.{port}"),
            Writer::Declared => "[variables]".into(),
            Writer::Host => "the host".into(),
            Writer::Driver { device } => format!("I/O device {device}"),
            Writer::Default { instance, port } => format!("the default of {instance}.{port}"),
        }
    }
}

/// A variable's description; its value is in the pool ([`Pool::data`]).
#[derive(Debug, Clone)]
pub struct Variable {
    pub name: String,
    pub shape: Shape,
    pub unit: String,
    pub description: String,
    pub writer: Writer,
}

/// How far a variable's value can be trusted. Values that come from outside the host (the
/// network, process I/O) can go stale or bad; a task with such an input is not stepped.
/// Ordered from best to worst, so `max` is the worse of two.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default)]
pub enum Quality {
    #[default]
    Good,
    /// Not refreshed within its allowed age.
    Stale,
    /// The source reported an error (a failed read, a malformed value).
    Bad,
}

impl Quality {
    /// The quality as a number, as the historian's columns, the wire format and snapshots
    /// write it: 0 good, 1 stale, 2 bad.
    pub const fn code(self) -> u8 {
        match self {
            Quality::Good => 0,
            Quality::Stale => 1,
            Quality::Bad => 2,
        }
    }

    /// The quality [`Quality::code`] gave `code`, if any.
    pub const fn from_code(code: u8) -> Option<Quality> {
        match code {
            0 => Some(Quality::Good),
            1 => Some(Quality::Stale),
            2 => Some(Quality::Bad),
            _ => None,
        }
    }

    pub const fn name(self) -> &'static str {
        match self {
            Quality::Good => "good",
            Quality::Stale => "stale",
            Quality::Bad => "bad",
        }
    }
}

#[derive(Debug, Default)]
pub struct Pool {
    vars: Vec<Variable>,
    /// Every variable's value, one after the other in the order they were added, so a tick's
    /// reads and writes (and a recorder's or historian's copy of the loop's values) go through
    /// a few adjacent cache lines instead of one allocation per variable.
    values: Vec<f64>,
    /// Per variable: where its value is in `values`.
    spans: Vec<Span>,
    quality: Vec<Quality>,
    /// Per variable: the worst untrusted input of the task that holds it this tick (Good while
    /// its writer runs). Reported outside the host only, see [`Pool::reported_quality`].
    held_by: Vec<Quality>,
    /// Per variable: false for one declared `hold_readers = false`, whose readers run on it
    /// whatever its quality (a plant model or an actuator reading a valve position).
    holds: Vec<bool>,
    /// How many variables hold their readers now: when none does, a tick need not look at
    /// each task's inputs.
    holding: usize,
    by_name: HashMap<String, VarId>,
}

/// Where a variable's value is in the pool's `values` ([`Pool::span`]): what the engine looks
/// up once for the steps that read or write it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Span {
    pub start: usize,
    pub end: usize,
}

impl Pool {
    /// Add a variable with its initial value (its length is fixed from now on); `Err` with the
    /// existing one's id when the name is taken.
    pub fn add(&mut self, var: Variable, data: &[f64]) -> Result<VarId, VarId> {
        if let Some(&id) = self.by_name.get(&var.name) {
            return Err(id);
        }
        let id = self.vars.len();
        self.by_name.insert(var.name.clone(), id);
        self.vars.push(var);
        let start = self.values.len();
        self.values.extend_from_slice(data);
        self.spans.push(Span { start, end: self.values.len() });
        self.quality.push(Quality::Good);
        self.held_by.push(Quality::Good);
        self.holds.push(true);
        Ok(id)
    }

    pub fn id(&self, name: &str) -> Option<VarId> {
        self.by_name.get(name).copied()
    }

    pub fn get(&self, id: VarId) -> &Variable {
        &self.vars[id]
    }

    /// Where a variable's value is in [`Pool::values`]: variables added one after the other
    /// are next to each other there.
    pub fn range(&self, id: VarId) -> std::ops::Range<usize> {
        let Span { start, end } = self.spans[id];
        start..end
    }

    /// [`Pool::range`] as a [`Span`] (a copyable pair).
    pub fn span(&self, id: VarId) -> Span {
        self.spans[id]
    }

    /// Every variable's value, one after the other in the order they were added.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Every variable's value, to write in place at the [`Pool::range`] of each (the engine's
    /// commit, which looks the ranges up once; lengths cannot change through a slice).
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.values
    }

    /// A variable's value.
    #[inline]
    pub fn data(&self, id: VarId) -> &[f64] {
        let Span { start, end } = self.spans[id];
        &self.values[start..end]
    }

    /// Overwrite a variable's value (same length: shapes are fixed).
    #[inline]
    pub fn set(&mut self, id: VarId, data: &[f64]) {
        let Span { start, end } = self.spans[id];
        copy_values(&mut self.values[start..end], data);
    }

    pub fn quality(&self, id: VarId) -> Quality {
        self.quality[id]
    }

    pub fn set_quality(&mut self, id: VarId, quality: Quality) {
        let before = self.holds_readers(id);
        self.quality[id] = quality;
        self.count_holding(id, before);
    }

    fn count_holding(&mut self, id: VarId, before: bool) {
        match (before, self.holds_readers(id)) {
            (false, true) => self.holding += 1,
            (true, false) => self.holding -= 1,
            _ => {}
        }
    }

    /// Whether any variable holds its readers now ([`Pool::holds_readers`]).
    pub fn any_holds_readers(&self) -> bool {
        self.holding > 0
    }

    /// Whether the tasks reading the variable are held now: it is stale or bad, and not declared
    /// `hold_readers = false`.
    pub fn holds_readers(&self, id: VarId) -> bool {
        self.quality[id] != Quality::Good && self.holds[id]
    }

    pub fn set_holds_readers(&mut self, id: VarId, holds: bool) {
        let before = self.holds_readers(id);
        self.holds[id] = holds;
        self.count_holding(id, before);
    }

    /// The quality told to readers outside the host (published, `get`, `ls`): the variable's
    /// own, or worse when its writer is held by an input that is stale or bad. Inside the host
    /// tasks go by the variable's own quality ([`Pool::holds_readers`]) and read a held value as
    /// they did before the hold.
    pub fn reported_quality(&self, id: VarId) -> Quality {
        self.quality[id].max(self.held_by[id])
    }

    /// Mark an output as held by an input of quality `cause` (Good: its writer runs again).
    pub fn set_held_by(&mut self, id: VarId, cause: Quality) {
        self.held_by[id] = cause;
    }

    /// Replace a variable's unit (the wiring's, [`crate::units::resolve`]).
    pub fn set_unit(&mut self, id: VarId, unit: String) {
        self.vars[id].unit = unit;
    }

    pub fn set_scalar(&mut self, id: VarId, value: f64) {
        self.values[self.spans[id].start] = value;
    }

    pub fn iter(&self) -> impl Iterator<Item = (VarId, &Variable)> {
        self.vars.iter().enumerate()
    }

    pub fn len(&self) -> usize {
        self.vars.len()
    }

    pub fn is_empty(&self) -> bool {
        self.vars.is_empty()
    }
}

/// Copy a variable's values (same length), many times a tick. Most values are scalars, and
/// many are a few numbers (a model's coefficients): copied by a call to memmove, as
/// `copy_from_slice` does for any length not known at compile time, a call costs more than the
/// copy. Up to 8 numbers are copied inline instead, as two fixed-size copies that overlap when
/// the length is not a power of two (LLVM turns a loop, or a match over each length, back into
/// that call; it keeps fixed-size copies inline).
#[inline]
pub fn copy_values(to: &mut [f64], from: &[f64]) {
    let n = from.len();
    assert_eq!(to.len(), n, "a value keeps its length");
    match n {
        1 => to[0] = from[0],
        2..=4 => {
            let tail = n - 2;
            to[..2].copy_from_slice(&from[..2]);
            to[tail..tail + 2].copy_from_slice(&from[tail..tail + 2]);
        }
        5..=8 => {
            let tail = n - 4;
            to[..4].copy_from_slice(&from[..4]);
            to[tail..tail + 4].copy_from_slice(&from[tail..tail + 4]);
        }
        _ => to.copy_from_slice(from),
    }
}

/// The historian's column names for a variable: `name`, or `name[i]` for vectors, `name[r][c]`
/// for matrices, `name.num[i]`, `name.den[j]`, `name.ts` for transfer functions.
pub fn column_names(name: &str, shape: Shape) -> Vec<String> {
    match shape.kind {
        Kind::Scalar | Kind::Flag => vec![name.to_string()],
        Kind::Vector => (0..shape.dim0).map(|i| format!("{name}[{i}]")).collect(),
        Kind::Matrix => {
            (0..shape.dim0).flat_map(|r| (0..shape.dim1).map(move |c| format!("{name}[{r}][{c}]"))).collect()
        }
        Kind::TransferFunction => (0..shape.dim0)
            .map(|i| format!("{name}.num[{i}]"))
            .chain((0..shape.dim1).map(|j| format!("{name}.den[{j}]")))
            .chain(std::iter::once(format!("{name}.ts")))
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_of_every_length_are_copied_whole() {
        for n in 0..20 {
            let from: Vec<f64> = (0..n).map(|i| i as f64 + 0.5).collect();
            let mut to = vec![f64::NAN; n];
            copy_values(&mut to, &from);
            assert_eq!(to, from, "{n} numbers");
        }
    }

    #[test]
    fn columns_follow_the_layout_of_the_data() {
        assert_eq!(column_names("y", Shape::scalar()), ["y"]);
        assert_eq!(column_names("th", Shape::vector(2)), ["th[0]", "th[1]"]);
        assert_eq!(column_names("P", Shape::matrix(2, 2)), ["P[0][0]", "P[0][1]", "P[1][0]", "P[1][1]"]);
        assert_eq!(column_names("g", Shape::transfer_function(1, 2)), ["g.num[0]", "g.den[0]", "g.den[1]", "g.ts"]);
        for shape in [Shape::vector(3), Shape::matrix(2, 3), Shape::transfer_function(2, 3)] {
            assert_eq!(column_names("v", shape).len(), shape.len());
        }
    }
}
