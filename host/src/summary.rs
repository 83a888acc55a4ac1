//! `[[summary]]`: what a run's report says about its signals, beside the loops' timing. Each
//! entry is computed on the control thread as its loop ticks, in buffers sized before the run
//! (no allocation per tick), and printed at the end of `multicon run`:
//!
//! ```toml
//! [[summary]]
//! label = "setpoint tracking"
//! difference = ["y", "sp"]       # a − b: RMS, mean |·| and max |·| from `from` on, final value
//! from = "400s"                  # optional: statistics from this time on (default: all the run)
//!
//! [[summary]]
//! label = "prediction error"
//! difference = ["y", "kfp.y_pred"]
//! lag = 2                        # a(t) − b(t − 2 ticks): a prediction made 2 samples earlier
//!
//! [[summary]]
//! label = "innovation"
//! signal = "kfp.innovation"      # a scalar itself: the same statistics as a difference
//!
//! [[summary]]
//! label = "estimated A"
//! value = "rls.a"                # first value, value at `from`, last value, and how far it
//!                                # still moved after `from` (a transfer function: its DC gain)
//! ```
//!
//! `loop` names the loop whose ticks sample the entry (default: the first loop).

use crate::bytes::{ByteReader, ByteWriter};
use crate::pool::{Pool, VarId};
use multicon_sdk::Kind;
use std::fmt;

/// One entry as wired: what to compute, from which loop's ticks.
#[derive(Debug, Clone)]
pub struct SummaryPlan {
    pub label: String,
    pub loop_index: usize,
    /// Statistics from this time (s) on.
    pub from: f64,
    pub quantity: Quantity,
}

/// What an entry follows.
#[derive(Debug, Clone)]
pub enum Quantity {
    /// a(t) − b(t − lag), scalars; a alone without b.
    Difference { a: VarId, b: Option<VarId>, lag: usize },
    /// A variable's values (a transfer function's DC gain).
    Value { var: VarId },
}

/// The statistics of one entry at the end of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryReport {
    pub label: String,
    /// What was followed, e.g. `y - sp` or `rls.a`.
    pub what: String,
    pub from: f64,
    pub stats: Stats,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Stats {
    Difference {
        /// Samples from `from` on.
        samples: u64,
        rms: f64,
        mean_abs: f64,
        max_abs: f64,
        /// The last sample's difference.
        last: f64,
    },
    Value {
        first: Vec<f64>,
        /// The value at the first sample at or after `from`.
        at_from: Vec<f64>,
        last: Vec<f64>,
        /// The largest range (max − min) of any element from `from` on: how far it still moved.
        spread: f64,
    },
}

/// The running statistics of one entry.
pub struct Summary {
    pub plan: SummaryPlan,
    what: String,
    /// Difference: b's last lag + 1 values (newest at `head`), and how many were seen.
    past_b: Vec<f64>,
    head: usize,
    seen: usize,
    samples: u64,
    sum_abs: f64,
    sum_squares: f64,
    max_abs: f64,
    last_difference: f64,
    /// Value: first, at `from`, last, min and max per element.
    first: Vec<f64>,
    at_from: Vec<f64>,
    last: Vec<f64>,
    min: Vec<f64>,
    max: Vec<f64>,
    started: bool,
    in_window: bool,
}

/// The number(s) a value entry follows: the data, or a transfer function's DC gain.
fn values_of(pool: &Pool, var: VarId, out: &mut [f64]) {
    let (shape, data) = (pool.get(var).shape, pool.data(var));
    if shape.kind == Kind::TransferFunction {
        let (n, d) = (shape.dim0 as usize, shape.dim1 as usize);
        let num: f64 = data[..n].iter().sum();
        let den: f64 = data[n..n + d].iter().sum();
        out[0] = num / den;
    } else {
        out.copy_from_slice(data);
    }
}

impl Summary {
    pub fn new(plan: SummaryPlan, pool: &Pool) -> Summary {
        let (what, width, lag) = match plan.quantity {
            Quantity::Difference { a, b: Some(b), lag } => {
                let shift = if lag > 0 { format!("(t-{lag})") } else { String::new() };
                (format!("{} - {}{shift}", pool.get(a).name, pool.get(b).name), 0, lag)
            }
            Quantity::Difference { a, b: None, .. } => (pool.get(a).name.clone(), 0, 0),
            Quantity::Value { var } => {
                let v = pool.get(var);
                let width = if v.shape.kind == Kind::TransferFunction { 1 } else { pool.data(var).len() };
                let what = if width == 1 && v.shape.kind == Kind::TransferFunction {
                    format!("{} (DC gain)", v.name)
                } else {
                    v.name.clone()
                };
                (what, width, 0)
            }
        };
        Summary {
            plan,
            what,
            past_b: vec![0.0; lag + 1],
            head: 0,
            seen: 0,
            samples: 0,
            sum_abs: 0.0,
            sum_squares: 0.0,
            max_abs: 0.0,
            last_difference: f64::NAN,
            first: vec![f64::NAN; width],
            at_from: vec![f64::NAN; width],
            last: vec![f64::NAN; width],
            min: vec![f64::INFINITY; width],
            max: vec![f64::NEG_INFINITY; width],
            started: false,
            in_window: false,
        }
    }

    /// One tick of the entry's loop at time `t`. Does not allocate.
    pub fn record(&mut self, t: f64, pool: &Pool) {
        let window = t >= self.plan.from - 1e-9;
        match self.plan.quantity {
            Quantity::Difference { a, b, lag } => {
                let n = self.past_b.len();
                self.head = (self.head + 1) % n;
                self.past_b[self.head] = b.map_or(0.0, |b| pool.data(b)[0]);
                self.seen += 1;
                if self.seen <= lag {
                    return;
                }
                let e = pool.data(a)[0] - self.past_b[(self.head + n - lag) % n];
                self.last_difference = e;
                if window && e.is_finite() {
                    self.samples += 1;
                    self.sum_abs += e.abs();
                    self.sum_squares += e * e;
                    self.max_abs = self.max_abs.max(e.abs());
                }
            }
            Quantity::Value { var } => {
                values_of(pool, var, &mut self.last);
                if !self.started {
                    self.first.copy_from_slice(&self.last);
                    self.started = true;
                }
                if window {
                    if !self.in_window {
                        self.at_from.copy_from_slice(&self.last);
                        self.in_window = true;
                    }
                    for ((x, lo), hi) in self.last.iter().zip(&mut self.min).zip(&mut self.max) {
                        *lo = lo.min(*x);
                        *hi = hi.max(*x);
                    }
                }
            }
        }
    }

    /// What the entry has seen so far, for a snapshot ([`Summary::load`] continues from it).
    pub fn save(&self, w: &mut ByteWriter) {
        w.f64s(&self.past_b);
        w.usize(self.head);
        w.usize(self.seen);
        w.u64(self.samples);
        for v in [self.sum_abs, self.sum_squares, self.max_abs, self.last_difference] {
            w.f64(v);
        }
        for v in [&self.first, &self.at_from, &self.last, &self.min, &self.max] {
            w.f64s(v);
        }
        w.bool(self.started);
        w.bool(self.in_window);
    }

    /// Continue from what [`Summary::save`] wrote for the same entry of the same config.
    pub fn load(&mut self, r: &mut ByteReader) -> Result<(), String> {
        let what = format!("summary '{}'", self.plan.label);
        let sized = |v: Vec<f64>, like: &[f64]| {
            if v.len() == like.len() {
                Ok(v)
            } else {
                Err(format!("{what}: {} numbers where the entry keeps {}", v.len(), like.len()))
            }
        };
        let past_b = sized(r.f64s(&what)?, &self.past_b)?;
        let (head, seen) = (r.u64(&what)? as usize, r.u64(&what)? as usize);
        if head >= past_b.len() {
            return Err(format!("{what}: position {head} outside its {} values", past_b.len()));
        }
        let samples = r.u64(&what)?;
        let sums = [r.f64(&what)?, r.f64(&what)?, r.f64(&what)?, r.f64(&what)?];
        let mut values = Vec::new();
        for like in [&self.first, &self.at_from, &self.last, &self.min, &self.max] {
            values.push(sized(r.f64s(&what)?, like)?);
        }
        let (started, in_window) = (r.bool(&what)?, r.bool(&what)?);
        (self.past_b, self.head, self.seen, self.samples) = (past_b, head, seen, samples);
        [self.sum_abs, self.sum_squares, self.max_abs, self.last_difference] = sums;
        let mut values = values.into_iter();
        for v in [&mut self.first, &mut self.at_from, &mut self.last, &mut self.min, &mut self.max] {
            *v = values.next().expect("five vectors");
        }
        (self.started, self.in_window) = (started, in_window);
        Ok(())
    }

    pub fn report(&self) -> SummaryReport {
        let stats = match self.plan.quantity {
            Quantity::Difference { .. } => {
                let n = self.samples.max(1) as f64;
                Stats::Difference {
                    samples: self.samples,
                    rms: (self.sum_squares / n).sqrt(),
                    mean_abs: self.sum_abs / n,
                    max_abs: self.max_abs,
                    last: self.last_difference,
                }
            }
            Quantity::Value { .. } => Stats::Value {
                first: self.first.clone(),
                at_from: self.at_from.clone(),
                last: self.last.clone(),
                spread: self.min.iter().zip(&self.max).map(|(lo, hi)| hi - lo).fold(0.0, f64::max),
            },
        };
        SummaryReport { label: self.plan.label.clone(), what: self.what.clone(), from: self.plan.from, stats }
    }
}

/// Numbers to 4 significant digits, vectors in brackets.
fn numbers(v: &[f64]) -> String {
    let one = |x: &f64| format!("{:.4}", x);
    match v {
        [x] => one(x),
        _ => format!("[{}]", v.iter().map(one).collect::<Vec<_>>().join(", ")),
    }
}

impl fmt::Display for SummaryReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let since = if self.from > 0.0 { format!(" from t = {} s", self.from) } else { String::new() };
        match &self.stats {
            Stats::Difference { samples, rms, mean_abs, max_abs, last } => write!(
                f,
                "{}: {}{since}: rms {rms:.4}, mean |.| {mean_abs:.4}, max |.| {max_abs:.4}, last {last:.4} ({samples} samples)",
                self.label, self.what
            ),
            Stats::Value { first, at_from, last, spread } => {
                let middle = if self.from > 0.0 {
                    format!(" -> {} at {} s", numbers(at_from), self.from)
                } else {
                    String::new()
                };
                write!(
                    f,
                    "{}: {}: {}{middle} -> {} at the end (moved by at most {spread:.2e}{since})",
                    self.label,
                    self.what,
                    numbers(first),
                    numbers(last)
                )
            }
        }
    }
}
