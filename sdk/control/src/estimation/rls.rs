//! Recursive least squares with every protection of thesis sections 3.3, 3.5.5 and 4.3.3, for
//! any regression `y(t) = θᵀφ(t) + e(t)`:
//!
//! ```text
//! e(t)   = y(t) − θ(t−1)ᵀφ(t)                 a-priori error
//! n(t)   = max(max_i |φ_i|, c)  or 1          normalisation (gate.rs)
//! eⁿ     = e/n,  x = φ/n
//! gate   : |eⁿ| ≤ db_l: no update; |eⁿ| > db_h: outlier, no update (gate.rs)
//! λ(t)   = the forgetting policy's (forgetting.rs), raised to keep trace P(t) ≤ trace_max
//! θ(t)   = θ(t−1) + k(t) eⁿ,   k(t) = P x/(λ + xᵀPx),   P(t) = [P − P x xᵀ P/(λ + xᵀPx)]/λ
//! reset  : trace P(t) < trace_reset  →  P(t) = P0
//! fault  : non-finite data, P not positive definite, trace P > trace_fault, θ not finite
//! ```
//!
//! A fault freezes θ at its last good value and is latched until [`Rls::clear_fault`]; after a
//! fault of the covariance (or of θ) the estimator restarts from P0.

use super::covariance::{Covariance, CovarianceFault, Factorization};
use super::forgetting::{Forgetting, lambda_for_trace};
use super::gate::{DeadZone, Verdict, normalization};
use super::positive;
use crate::error::{ControlError, check_finite};

/// The knobs of an [`Rls`] estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RlsSettings {
    /// P0 = p0·I: the initial covariance and the one resets and covariance faults restart from.
    pub p0: f64,
    /// UDU (Bierman) or plain.
    pub factorization: Factorization,
    /// How past data are forgotten.
    pub forgetting: Forgetting,
    /// Upper bound on trace P: λ is raised (towards 1) so that an update never takes the trace
    /// above it. This is the anti-windup: without excitation and with λ < 1, P grows as λ^-t.
    pub trace_max: Option<f64>,
    /// Covariance resetting: trace P below this after an update → P = P0 (the "sleeping"
    /// estimator of section 4.3.3 woken up).
    pub trace_reset: Option<f64>,
    /// A trace above this is a fault (infinite: only a non-finite trace is).
    pub trace_fault: f64,
    /// Cluett's normalisation with constant c.
    pub normalization: Option<f64>,
    /// The dead-zone on the normalised prediction error; `None`: off.
    pub dead_zone: Option<DeadZone>,
}

/// Default trace bound: 10^4, a hundred times the thesis's P0 = 10 I for 10 parameters.
pub const DEFAULT_TRACE_MAX: f64 = 1e4;
/// Default fault bound on the trace: 10^10.
pub const DEFAULT_TRACE_FAULT: f64 = 1e10;

impl RlsSettings {
    /// The thesis's parest (section 4.5.1: P(0) = 10 I, Σ = 100, db_l = 0.1, db_h = 1000;
    /// section 4.3.3: normalisation with c = 1 (section 3.5.5), UDU), with the trace bounded.
    pub const THESIS: RlsSettings = RlsSettings {
        p0: 10.0,
        factorization: Factorization::Udu,
        forgetting: Forgetting::THESIS,
        trace_max: Some(DEFAULT_TRACE_MAX),
        trace_reset: None,
        trace_fault: DEFAULT_TRACE_FAULT,
        normalization: Some(1.0),
        dead_zone: Some(DeadZone::THESIS),
    };

    /// Refuse inconsistent settings for `n` parameters, naming the parameter:
    /// 0 < trace_reset < trace P0 = n p0 ≤ trace_max < trace_fault, a constant-trace target
    /// within the bound, and each knob in its own range.
    pub fn check(&self, n: usize) -> Result<(), ControlError> {
        positive("p0", self.p0)?;
        self.forgetting.check()?;
        let bad = |name, value, reason| Err(ControlError::InvalidParameter { name, value, reason });
        let trace0 = n as f64 * self.p0;
        if let Some(max) = self.trace_max {
            if !(max > 0.0 && max.is_finite()) {
                return bad("trace_max", max, "must be positive and finite (0: no bound)");
            }
            if trace0 > max {
                return bad("trace_max", max, "must not be below trace P0 = number of parameters x p0");
            }
            if let Forgetting::ConstantTrace { target, .. } = self.forgetting
                && target > max
            {
                return bad("trace_target", target, "must not be above trace_max");
            }
        }
        if let Some(reset) = self.trace_reset
            && !(reset > 0.0 && reset < trace0)
        {
            return bad("trace_reset", reset, "must be positive and below trace P0 = number of parameters x p0");
        }
        if self.trace_fault.is_nan() || self.trace_fault <= self.trace_max.unwrap_or(trace0).max(trace0) {
            return bad("trace_fault", self.trace_fault, "must be above trace_max and trace P0");
        }
        if let Some(c) = self.normalization {
            positive("norm_c", c)?;
        }
        if let Some(dz) = self.dead_zone {
            dz.check()?;
        }
        Ok(())
    }
}

/// Why the estimate is frozen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// A non-finite measurement or regressor.
    Data,
    /// The covariance is no longer positive definite, or its trace is not finite.
    Covariance(CovarianceFault),
    /// trace P passed `trace_fault`.
    Trace(f64),
    /// The update would make θ non-finite.
    Estimate,
}

impl Fault {
    /// Whether clearing the fault restarts the covariance from P0.
    pub fn restarts_covariance(&self) -> bool {
        !matches!(self, Fault::Data)
    }

    fn code(&self) -> f64 {
        match self {
            Fault::Data => 1.0,
            Fault::Covariance(_) => 2.0,
            Fault::Trace(_) => 3.0,
            Fault::Estimate => 4.0,
        }
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::Data => write!(f, "a measurement or the regressor is not finite"),
            Fault::Covariance(c) => c.fmt(f),
            Fault::Trace(t) => write!(f, "the covariance's trace {t:e} passed trace_fault"),
            Fault::Estimate => write!(f, "the update would make the estimate non-finite"),
        }
    }
}

/// What one sample did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// θ and P updated.
    Updated,
    /// Updated, then the covariance was reset to P0 (trace below `trace_reset`).
    Reset,
    /// Inside the dead-zone's lower bound: θ and P untouched.
    DeadZone,
    /// Past the dead-zone's upper bound: θ and P untouched.
    Outlier,
    /// Prediction only (estimation off, or the caller's warm-up).
    Idle,
    /// A fault is latched (perhaps by this sample): θ frozen.
    Faulted,
}

/// One sample's figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Update {
    /// θ(t−1)ᵀφ(t): the prediction of y.
    pub prediction: f64,
    /// y − prediction, in y's units (NaN if the data were not finite).
    pub error: f64,
    /// eⁿ = error/n.
    pub normalized_error: f64,
    /// The forgetting factor applied to P this sample (1 when P was not updated).
    pub lambda: f64,
    /// What the step did with θ and P.
    pub outcome: Outcome,
}

/// A recursive least-squares estimator; see the module docs.
#[derive(Debug, Clone)]
pub struct Rls {
    theta: Vec<f64>,
    next: Vec<f64>,
    x: Vec<f64>,
    gain: Vec<f64>,
    cov: Covariance,
    settings: RlsSettings,
    fault: Option<Fault>,
    trace: f64,
}

impl Rls {
    /// An estimator starting at `theta0` with P = P0.
    pub fn new(theta0: &[f64], settings: RlsSettings) -> Result<Rls, ControlError> {
        let n = theta0.len();
        settings.check(n)?;
        check_finite("theta0", theta0)?;
        let cov = Covariance::new(settings.factorization, n, settings.p0)?;
        Ok(Rls {
            theta: theta0.to_vec(),
            next: vec![0.0; n],
            x: vec![0.0; n],
            gain: vec![0.0; n],
            trace: cov.trace(),
            cov,
            settings,
            fault: None,
        })
    }

    /// The parameter estimate θ.
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }

    /// The settings the estimator runs with.
    pub fn settings(&self) -> &RlsSettings {
        &self.settings
    }

    /// New settings (checked); the factorization cannot change.
    pub fn set_settings(&mut self, settings: RlsSettings) -> Result<(), ControlError> {
        settings.check(self.theta.len())?;
        if settings.factorization != self.settings.factorization {
            return Err(ControlError::InvalidParameter {
                name: "udu",
                value: f64::from(u8::from(settings.factorization == Factorization::Udu)),
                reason: "the factorization is fixed once created",
            });
        }
        self.settings = settings;
        Ok(())
    }

    /// The covariance P.
    pub fn covariance(&self) -> &Covariance {
        &self.cov
    }

    /// trace P, as of the last update.
    pub fn trace(&self) -> f64 {
        self.trace
    }

    /// The latched fault, if any: θ is frozen until it is cleared.
    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }

    /// Latch a data fault found by the caller (a non-finite measurement).
    pub fn fault_data(&mut self) {
        self.fault.get_or_insert(Fault::Data);
    }

    /// Clear a latched fault; after a fault of the covariance or of θ, P restarts from P0.
    pub fn clear_fault(&mut self) {
        if let Some(f) = self.fault.take()
            && f.restarts_covariance()
        {
            self.restart_covariance();
        }
    }

    /// P = P0.
    pub fn restart_covariance(&mut self) {
        self.cov.reset(self.settings.p0);
        self.trace = self.cov.trace();
    }

    /// The prediction and error only; latches a data fault on non-finite data.
    pub fn predict(&mut self, phi: &[f64], y: f64) -> Update {
        let prediction = dot(&self.theta, phi);
        let error = y - prediction;
        let n = self.norm(phi);
        let idle = Update { prediction, error, normalized_error: error / n, lambda: 1.0, outcome: Outcome::Idle };
        if !error.is_finite() || phi.iter().any(|p| !p.is_finite()) {
            self.fault_data();
        }
        if self.fault.is_some() { Update { outcome: Outcome::Faulted, ..idle } } else { idle }
    }

    /// One sample: see the module docs. `outliers`: apply the dead-zone's upper bound.
    /// Does not allocate.
    pub fn update(&mut self, phi: &[f64], y: f64, outliers: bool) -> Update {
        let predicted = self.predict(phi, y);
        if predicted.outcome == Outcome::Faulted {
            return predicted;
        }
        let en = predicted.normalized_error;
        if let Some(dz) = self.settings.dead_zone {
            match dz.judge(en, outliers) {
                Verdict::Hold => return Update { outcome: Outcome::DeadZone, ..predicted },
                Verdict::Outlier => return Update { outcome: Outcome::Outlier, ..predicted },
                Verdict::Update => {}
            }
        }
        let n = self.norm(phi);
        for (x, p) in self.x.iter_mut().zip(phi) {
            *x = p / n;
        }
        let lambda = self.lambda(en);
        self.cov.update(lambda, &mut self.gain);
        for ((next, theta), k) in self.next.iter_mut().zip(&self.theta).zip(&self.gain) {
            *next = theta + k * en;
        }
        self.trace = self.cov.trace();
        let fault = if let Err(c) = self.cov.check(self.trace) {
            Some(Fault::Covariance(c))
        } else if self.trace > self.settings.trace_fault {
            Some(Fault::Trace(self.trace))
        } else if self.next.iter().any(|v| !v.is_finite()) {
            Some(Fault::Estimate)
        } else {
            None
        };
        if fault.is_some() {
            self.fault = fault;
            return Update { lambda, outcome: Outcome::Faulted, ..predicted };
        }
        std::mem::swap(&mut self.theta, &mut self.next);
        let mut outcome = Outcome::Updated;
        if let Some(reset) = self.settings.trace_reset
            && self.trace < reset
        {
            self.restart_covariance();
            outcome = Outcome::Reset;
        }
        Update { lambda, outcome, ..predicted }
    }

    fn norm(&self, phi: &[f64]) -> f64 {
        self.settings.normalization.map_or(1.0, |c| normalization(phi, c))
    }

    /// λ for the prepared update: the policy's, raised so that trace P(t) ≤ trace_max.
    fn lambda(&mut self, en: f64) -> f64 {
        let s = self.cov.prepare(&self.x);
        let mut q = None;
        let cov = &mut self.cov;
        let mut pphi2 = || *q.get_or_insert_with(|| cov.pphi_norm_squared());
        let mut lambda = self.settings.forgetting.lambda(en, s, self.trace, &mut pphi2);
        if let Some(max) = self.settings.trace_max
            && lambda < 1.0
        {
            lambda = lambda.max(lambda_for_trace(self.trace, s, pphi2(), max).min(1.0));
        }
        lambda
    }

    /// Set θ (e.g. to a restored or operator-given estimate); P is kept.
    pub fn set_theta(&mut self, theta: &[f64]) -> Result<(), ControlError> {
        check_finite("theta", theta)?;
        if theta.len() != self.theta.len() {
            return Err(ControlError::StateLength { expected: self.theta.len(), got: theta.len() });
        }
        self.theta.copy_from_slice(theta);
        Ok(())
    }

    /// Numbers in [`Rls::state`]: θ, the covariance's state, the fault code.
    pub fn state_len(&self) -> usize {
        self.theta.len() + self.cov.state_len() + 1
    }

    /// θ, then the covariance ([`Covariance::state`]), then the fault (0 none, 1 data,
    /// 2 covariance, 3 trace, 4 estimate), appended to `out`.
    pub fn state(&self, out: &mut Vec<f64>) {
        out.extend_from_slice(&self.theta);
        self.cov.state(out);
        out.push(self.fault.map_or(0.0, |f| f.code()));
    }

    /// Restore what [`Rls::state`] wrote.
    pub fn set_state(&mut self, s: &[f64]) -> Result<(), ControlError> {
        if s.len() != self.state_len() {
            return Err(ControlError::StateLength { expected: self.state_len(), got: s.len() });
        }
        let n = self.theta.len();
        let fault = match s[s.len() - 1] {
            0.0 => None,
            1.0 => Some(Fault::Data),
            2.0 => Some(Fault::Covariance(CovarianceFault::TraceNotFinite)),
            3.0 => Some(Fault::Trace(f64::INFINITY)),
            4.0 => Some(Fault::Estimate),
            code => {
                return Err(ControlError::InvalidParameter {
                    name: "fault",
                    value: code,
                    reason: "unknown fault code",
                });
            }
        };
        check_finite("theta", &s[..n])?;
        self.cov.set_state(&s[n..s.len() - 1])?;
        self.theta.copy_from_slice(&s[..n]);
        self.trace = self.cov.trace();
        self.fault = fault;
        Ok(())
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
