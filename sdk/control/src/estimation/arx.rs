//! The incremental (CARIMA) regression of the adaptive ACTs (docs/adaptive.md, thesis sections
//! 4.3.2–4.3.3), on data through the band-pass filter Δ/T(z^-1), estimated by [`Rls`]:
//!
//! ```text
//! A(z^-1) y(t) = z^-d B(z^-1) u(t) + z^-dv C(z^-1) v(t) + T(z^-1)/Δ e(t)      (u(t) = U(t−1))
//! x^f = Δ/T x  for x = y, u, v:      y^f(t) = θᵀφ(t) + e(t)
//! φ(t) = [−y^f(t−1) … −y^f(t−na),  u^f(t−d) … u^f(t−d−nb+1),  v^f(t−dv) … v^f(t−dv−nc+1)]
//! θ    = [a1 … a_na,  b1 … b_nb,  c1 … c_nc]
//! ```
//!
//! With T = 1 the a-priori error y^f(t) − θᵀφ(t) is exactly the one-step prediction error of y
//! itself (y(t) − y(t−1) − predicted Δy). The filter can be left out ([`DataFilter::None`]) when
//! y, u and v are already Δ/T-filtered (a `filter` instance's outputs).
//!
//! # Start and data faults
//!
//! The histories start at rest at the first sample (filtered values 0, the filter at the first
//! raw values), as after a non-finite sample, which latches a data fault and restarts them at
//! the next finite one. The estimator updates only once every element of φ(t) and y^f(t) comes
//! from data after the restart: [`ArxStructure::warm_up`] samples.
//!
//! # Outliers
//!
//! A sample the dead-zone's upper bound rejects ([`Outcome::Outlier`]) is not learnt from, and
//! does not enter later regressors either: y's history continues as if y had been the
//! prediction θᵀφ (its filtered value is the prediction, its raw value the one that filters to
//! it). After `outlier_limit` consecutive outliers the next one is taken for a real change of the
//! process: y's history is rebuilt from the measurements of the whole run, and the upper bound
//! is lifted until an error falls within it again, so the estimator can follow the change. Only
//! y is guarded (u is the controller's own, applied output). With [`DataFilter::None`] the
//! upstream filter has already spread a spike over later samples (Δ makes it a doublet, 1/T
//! a tail): those later samples are judged on their own.

use super::covariance::Factorization;
use super::rls::{Fault, Outcome, Rls, RlsSettings, Update};
use crate::error::{ControlError, check_finite};

/// Orders and delays of the model (fixed for an estimator's life).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArxStructure {
    /// Number of a coefficients, A = 1 + a1 z^-1 + … .
    pub na: usize,
    /// Number of b coefficients, B = b1 + b2 z^-1 + … .
    pub nb: usize,
    /// d: samples of dead time beyond the hold.
    pub delay: usize,
    /// Number of coefficients of the measured disturbance's C (0: no v).
    pub nc: usize,
    /// dv: the disturbance's delay.
    pub delay_v: usize,
}

impl ArxStructure {
    /// Parameters in θ.
    pub fn len(&self) -> usize {
        self.na + self.nb + self.nc
    }

    /// Whether the structure has no parameter at all.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Samples after a restart before φ(t) holds only data since: y^f back to t − na, u^f back
    /// to t − d − nb + 1, v^f to t − dv − nc + 1, each filtered value real from one sample after
    /// the restart.
    pub fn warm_up(&self) -> usize {
        let v = if self.nc > 0 { self.delay_v + self.nc } else { 0 };
        (self.na + 1).max(self.delay + self.nb).max(v)
    }

    /// a, b and c within θ.
    pub fn split<'a>(&self, theta: &'a [f64]) -> (&'a [f64], &'a [f64], &'a [f64]) {
        let (a, rest) = theta.split_at(self.na);
        let (b, c) = rest.split_at(self.nb);
        (a, b, c)
    }
}

/// What is done to y, u and v before they enter the regression.
#[derive(Debug, Clone, PartialEq)]
pub enum DataFilter {
    /// Δ/T(z^-1), T in ascending powers of z^-1 (`[1.0]`: Δ only).
    BandPass(Vec<f64>),
    /// Nothing: the inputs are already filtered.
    None,
}

/// One signal's filter and its filtered history.
#[derive(Debug, Clone, PartialEq)]
struct Channel {
    /// T (empty when not filtering).
    t: Vec<f64>,
    /// The last raw value.
    last: f64,
    /// Filtered values, newest first (before a commit, `hist[0]` is the previous sample's).
    hist: Vec<f64>,
}

impl Channel {
    fn new(filter: &DataFilter, history: usize) -> Channel {
        let t = match filter {
            DataFilter::BandPass(t) => t.clone(),
            DataFilter::None => Vec::new(),
        };
        let len = history.max(t.len().saturating_sub(1));
        Channel { t, last: 0.0, hist: vec![0.0; len] }
    }

    /// The filtered value of raw `x` at this sample: T x^f = Δx.
    fn peek(&self, x: f64) -> f64 {
        let Some((&t0, rest)) = self.t.split_first() else { return x };
        let mut acc = x - self.last;
        for (ti, h) in rest.iter().zip(&self.hist) {
            acc -= ti * h;
        }
        acc / t0
    }

    /// The raw value whose filtered value at this sample is `xf` (the inverse of `peek`).
    fn raw_for(&self, xf: f64) -> f64 {
        let Some((&t0, rest)) = self.t.split_first() else { return xf };
        let mut dx = t0 * xf;
        for (ti, h) in rest.iter().zip(&self.hist) {
            dx += ti * h;
        }
        self.last + dx
    }

    fn commit(&mut self, x: f64, xf: f64) {
        self.last = x;
        let n = self.hist.len();
        if n > 0 {
            self.hist.copy_within(0..n - 1, 1);
            self.hist[0] = xf;
        }
    }

    /// At rest at `x`.
    fn restart(&mut self, x: f64) {
        self.last = x;
        self.hist.fill(0.0);
    }

    fn copy_from(&mut self, other: &Channel) {
        self.last = other.last;
        self.hist.copy_from_slice(&other.hist);
    }

    fn state_len(&self) -> usize {
        1 + self.hist.len()
    }

    fn state(&self, out: &mut Vec<f64>) {
        out.push(self.last);
        out.extend_from_slice(&self.hist);
    }

    fn set_state(&mut self, s: &[f64]) {
        self.last = s[0];
        self.hist.copy_from_slice(&s[1..]);
    }
}

/// The run of consecutive outliers and what to do at its end.
#[derive(Debug, Clone)]
struct Outliers {
    limit: usize,
    /// The raw y of each outlier of the current run (capacity limit + 1).
    pending: Vec<f64>,
    /// y's channel before the run's first outlier.
    before: Channel,
    /// A change was accepted: the upper bound is lifted until an error is within it again.
    accepting: bool,
}

/// Version of [`ArxEstimator::state`]'s layout.
const STATE_VERSION: f64 = 1.0;

/// The CARIMA estimator: data filters, regressor, outlier guard and [`Rls`]. See the module
/// docs. [`ArxEstimator::step`] does not allocate.
#[derive(Debug, Clone)]
pub struct ArxEstimator {
    structure: ArxStructure,
    rls: Rls,
    y: Channel,
    u: Channel,
    v: Channel,
    phi: Vec<f64>,
    /// Finite samples since the histories restarted (0 at the restart sample).
    since_restart: usize,
    /// Restart the histories at the next finite sample.
    restart: bool,
    outliers: Outliers,
}

impl ArxEstimator {
    /// An estimator of `structure` from θ0 = `theta0` (a, b, c; length `structure.len()`).
    pub fn new(
        structure: ArxStructure,
        filter: DataFilter,
        theta0: &[f64],
        settings: RlsSettings,
        outlier_limit: usize,
    ) -> Result<ArxEstimator, ControlError> {
        if structure.is_empty() {
            return Err(ControlError::InvalidParameter {
                name: "nb",
                value: 0.0,
                reason: "the model has no parameters",
            });
        }
        if theta0.len() != structure.len() {
            return Err(ControlError::StateLength { expected: structure.len(), got: theta0.len() });
        }
        if let DataFilter::BandPass(t) = &filter {
            if t.is_empty() {
                return Err(ControlError::EmptyCoefficients { what: "T filter" });
            }
            check_finite("t_filter", t)?;
            if t[0] == 0.0 {
                return Err(ControlError::ZeroLeadingDenominator);
            }
        }
        let y = Channel::new(&filter, structure.na);
        let outliers = Outliers {
            limit: outlier_limit,
            pending: Vec::with_capacity(outlier_limit + 1),
            before: y.clone(),
            accepting: false,
        };
        Ok(ArxEstimator {
            rls: Rls::new(theta0, settings)?,
            u: Channel::new(&filter, structure.delay + structure.nb),
            v: Channel::new(&filter, structure.delay_v + structure.nc),
            y,
            phi: vec![0.0; structure.len()],
            since_restart: 0,
            restart: true,
            outliers,
            structure,
        })
    }

    /// The model's structure: orders, delay, measured disturbances.
    pub fn structure(&self) -> &ArxStructure {
        &self.structure
    }

    /// θ = [a, b, c].
    pub fn theta(&self) -> &[f64] {
        self.rls.theta()
    }

    /// (a, b, c) of the current estimate.
    pub fn coefficients(&self) -> (&[f64], &[f64], &[f64]) {
        self.structure.split(self.rls.theta())
    }

    /// The regressor of the last sample.
    pub fn regressor(&self) -> &[f64] {
        &self.phi
    }

    /// The recursive least-squares estimator underneath.
    pub fn rls(&self) -> &Rls {
        &self.rls
    }

    /// New estimator settings (forgetting, dead-zone, bounds), checked first.
    pub fn set_settings(&mut self, settings: RlsSettings) -> Result<(), ControlError> {
        self.rls.set_settings(settings)
    }

    /// How many consecutive outliers are set aside before they count as a change of the process.
    pub fn outlier_limit(&self) -> usize {
        self.outliers.limit
    }

    /// A new limit on consecutive outliers (allocates; ends the current run as it stands).
    pub fn set_outlier_limit(&mut self, limit: usize) {
        self.outliers.limit = limit;
        self.outliers.pending = Vec::with_capacity(limit + 1);
    }

    /// The latched fault, if any: θ is frozen until it is cleared.
    pub fn fault(&self) -> Option<Fault> {
        self.rls.fault()
    }

    /// Clear a latched fault (P0 again after a covariance fault).
    pub fn clear_fault(&mut self) {
        self.rls.clear_fault();
    }

    /// Whether the upper bound is lifted after an accepted change.
    pub fn accepting_change(&self) -> bool {
        self.outliers.accepting
    }

    /// One sample: measurement `y`, input `u` = U(t−1), disturbance `v` (ignored when nc = 0,
    /// but it must be finite), learning from it when `estimate`. The [`Update`]'s prediction and
    /// error are of y^f; NaN when the inputs were not finite (a data fault).
    pub fn step(&mut self, y: f64, u: f64, v: f64, estimate: bool) -> Update {
        if !(y.is_finite() && u.is_finite() && v.is_finite()) {
            self.rls.fault_data();
            self.restart = true;
            let nan = f64::NAN;
            return Update {
                prediction: nan,
                error: nan,
                normalized_error: nan,
                lambda: 1.0,
                outcome: Outcome::Faulted,
            };
        }
        if self.restart {
            self.y.restart(y);
            self.u.restart(u);
            self.v.restart(v);
            self.since_restart = 0;
            self.restart = false;
            self.outliers.pending.clear();
            self.outliers.accepting = false;
        } else {
            self.since_restart = self.since_restart.saturating_add(1);
        }
        let uf = self.u.peek(u);
        self.u.commit(u, uf);
        let vf = self.v.peek(v);
        self.v.commit(v, vf);
        let yf = self.y.peek(y);
        self.fill_regressor();

        let ready = self.since_restart >= self.structure.warm_up();
        let update = if estimate && ready && self.rls.fault().is_none() {
            self.rls.update(&self.phi, yf, !self.outliers.accepting)
        } else {
            self.rls.predict(&self.phi, yf)
        };
        if !(yf.is_finite() && self.phi.iter().all(|p| p.is_finite())) {
            self.restart = true;
        }
        if update.outcome == Outcome::Outlier {
            self.reject(y, update.prediction);
        } else {
            self.end_outlier_run(&update);
            self.y.commit(y, yf);
        }
        update
    }

    fn fill_regressor(&mut self) {
        let ArxStructure { na, nb, delay, nc, delay_v } = self.structure;
        let (a, rest) = self.phi.split_at_mut(na);
        let (b, c) = rest.split_at_mut(nb);
        for (p, h) in a.iter_mut().zip(&self.y.hist) {
            *p = -h;
        }
        // u and v are committed already: hist[0] is this sample's.
        b.copy_from_slice(&self.u.hist[delay..delay + nb]);
        c.copy_from_slice(&self.v.hist[delay_v..delay_v + nc]);
    }

    /// An outlier: y's history goes on from the prediction, or, at the end of the limit, from
    /// the real measurements.
    fn reject(&mut self, y: f64, prediction: f64) {
        let run = &mut self.outliers;
        if run.pending.is_empty() {
            run.before.copy_from(&self.y);
        }
        run.pending.push(y);
        if run.pending.len() > run.limit {
            self.y.copy_from(&run.before);
            for &raw in &run.pending {
                let f = self.y.peek(raw);
                self.y.commit(raw, f);
            }
            run.pending.clear();
            run.accepting = true;
        } else {
            let raw = self.y.raw_for(prediction);
            self.y.commit(raw, prediction);
        }
    }

    fn end_outlier_run(&mut self, update: &Update) {
        self.outliers.pending.clear();
        let judged = matches!(update.outcome, Outcome::Updated | Outcome::Reset | Outcome::DeadZone);
        if let Some(dz) = self.rls.settings().dead_zone
            && judged
            && update.normalized_error.abs() <= dz.upper
        {
            self.outliers.accepting = false;
        }
    }

    /// Numbers in [`ArxEstimator::state`].
    pub fn state_len(&self) -> usize {
        1 + self.rls.state_len()
            + 3
            + self.y.state_len()
            + self.u.state_len()
            + self.v.state_len()
            + self.outliers.before.state_len()
            + 1
            + self.outliers.limit
            + 1
    }

    /// Everything that evolves, as numbers: a version, the [`Rls`] state (θ, covariance,
    /// fault), the restart counter and flags, the three channels, the outlier run (y before it,
    /// its length, its raw values padded to limit + 1). Settings are not included: they are the
    /// parameters the estimator is created with.
    pub fn state(&self) -> Vec<f64> {
        let mut s = Vec::with_capacity(self.state_len());
        s.push(STATE_VERSION);
        self.rls.state(&mut s);
        s.push(self.since_restart as f64);
        s.push(f64::from(u8::from(self.restart)));
        s.push(f64::from(u8::from(self.outliers.accepting)));
        for c in [&self.y, &self.u, &self.v, &self.outliers.before] {
            c.state(&mut s);
        }
        s.push(self.outliers.pending.len() as f64);
        s.extend_from_slice(&self.outliers.pending);
        s.resize(self.state_len(), 0.0);
        s
    }

    /// Restore what [`ArxEstimator::state`] wrote, for an estimator created with the same
    /// structure, filter, factorization and outlier limit. On error nothing changes.
    pub fn set_state(&mut self, s: &[f64]) -> Result<(), ControlError> {
        if s.len() != self.state_len() {
            return Err(ControlError::StateLength { expected: self.state_len(), got: s.len() });
        }
        if s[0] != STATE_VERSION {
            return Err(ControlError::InvalidParameter {
                name: "state version",
                value: s[0],
                reason: "unknown layout",
            });
        }
        check_finite("estimator state", s)?;
        let mut rls = self.rls.clone();
        let mut at = 1;
        rls.set_state(&s[at..at + rls.state_len()])?;
        at += rls.state_len();
        let count = |v: f64, max: usize, name: &'static str| {
            if v >= 0.0 && v.fract() == 0.0 && v <= max as f64 {
                Ok(v as usize)
            } else {
                Err(ControlError::InvalidParameter { name, value: v, reason: "not a count in range" })
            }
        };
        let since_restart = count(s[at], usize::MAX, "since_restart")?;
        let (restart, accepting) = (s[at + 1] != 0.0, s[at + 2] != 0.0);
        at += 3;
        let mut channels = [self.y.clone(), self.u.clone(), self.v.clone(), self.outliers.before.clone()];
        for c in &mut channels {
            let len = c.state_len();
            c.set_state(&s[at..at + len]);
            at += len;
        }
        let pending = count(s[at], self.outliers.limit, "outlier run")?;
        let [y, u, v, before] = channels;
        (self.y, self.u, self.v, self.outliers.before) = (y, u, v, before);
        self.rls = rls;
        self.since_restart = since_restart;
        self.restart = restart;
        self.outliers.accepting = accepting;
        self.outliers.pending.clear();
        self.outliers.pending.extend_from_slice(&s[at + 1..at + 1 + pending]);
        Ok(())
    }

    /// The factorization the covariance is kept in.
    pub fn factorization(&self) -> Factorization {
        self.rls.covariance().factorization()
    }
}
