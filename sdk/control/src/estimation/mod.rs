//! Parameter estimation: recursive least squares with the robustness features of the thesis's
//! `parest` (sections 3.2–3.3, 3.5.5, 4.3), usable by any adaptive ACT.
//!
//! * [`Covariance`] — P as Bierman's U D Uᵀ factors or plain, its update with forgetting.
//! * [`Forgetting`] — constant λ, Ydstie's variable forgetting (Σ), constant trace.
//! * [`DeadZone`], [`normalization`] — Cluett's normalisation and the dead-zone with lower
//!   (noise) and upper (outlier) bounds.
//! * [`Rls`] — the estimator for any regression y = θᵀφ: gate, forgetting, trace bound,
//!   covariance resetting, faults.
//! * [`ArxEstimator`] — the CARIMA model of docs/adaptive.md on Δ/T-filtered data: regressor,
//!   warm-up, outliers kept out of later regressors, state for save/load.
//!
//! The user's view (every knob, what protects against what): docs/estimation.md.

mod arx;
mod covariance;
mod forgetting;
mod gate;
mod rls;
#[cfg(test)]
mod tests;

pub use arx::{ArxEstimator, ArxStructure, DataFilter};
pub use covariance::{Covariance, CovarianceFault, Factorization};
pub use forgetting::{DEFAULT_LAMBDA_MIN, Forgetting, lambda_for_trace};
pub use gate::{DeadZone, Verdict, normalization};
pub use rls::{DEFAULT_TRACE_FAULT, DEFAULT_TRACE_MAX, Fault, Outcome, Rls, RlsSettings, Update};

/// `value` must be positive and finite; the error names the parameter.
fn positive(name: &'static str, value: f64) -> Result<(), crate::ControlError> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(crate::ControlError::InvalidParameter { name, value, reason: "must be positive and finite" })
    }
}
