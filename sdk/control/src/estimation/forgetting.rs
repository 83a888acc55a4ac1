//! How much of the past an RLS estimator forgets each sample: the forgetting factor λ(t) of the
//! cost J = Σ_i w_i(t) (y(i) − φ(i)ᵀθ)², w_i(t) = Π_{k=i+1..t} λ(k) (eq. 4.3.4 writes the
//! weight λ(i)^(t−i), which is the product only for a constant λ).
//!
//! # The policies
//!
//! * **Constant** λ, 0 < λ ≤ 1: memory about 1/(1 − λ) samples.
//! * **Ydstie's variable forgetting** (Fortescue, Kershenbaum & Ydstie 1981; Ydstie 1985; the
//!   thesis's `Sigma` knob), λ(t) = 1 − ε²/(Σ (1 + φᵀPφ)), bounded below by λ_min. With
//!   ε = y − φᵀθ(t−1) the a-priori error, the minimum of the weighted cost obeys
//!   `V(t) = λ V(t−1) + ε² λ/(λ + φᵀPφ)` (the a-posteriori error is ε λ/(λ + φᵀPφ)). Keeping the
//!   information V constant at Σ gives λ² + (φᵀPφ + ε²/Σ − 1) λ − φᵀPφ = 0, whose root near 1 is,
//!   to first order in ε²/Σ, exactly the formula above (differentiate at ε = 0: dλ/d(ε²/Σ) =
//!   −1/(1 + φᵀPφ)). We implement that formula, as Ydstie and the thesis's sources did: it is
//!   explicit, and the two differ by O((ε²/Σ)²), inside the λ_min clamp's coarseness. With no
//!   error there is nothing to forget (λ = 1): a silent process cannot wind P up. Σ ≈ N σ²
//!   gives an asymptotic memory of N samples for an error variance σ².
//! * **Constant trace** (Sripada 1987, thesis section 4.3.3): λ(t) chosen so that trace P(t)
//!   equals its target, [`lambda_for_trace`], bounded to [λ_min, 1].
//!
//! The trace **upper bound** (see [`crate::estimation::RlsSettings::trace_max`]) uses the same
//! [`lambda_for_trace`]: λ is never smaller than what keeps trace P(t) at the bound.

use super::positive;
use crate::error::ControlError;

/// A forgetting policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Forgetting {
    /// λ fixed, 0 < λ ≤ 1.
    Constant {
        /// The forgetting factor.
        lambda: f64,
    },
    /// λ = max(λ_min, 1 − ε²/(Σ (1 + φᵀPφ))).
    Ydstie {
        /// Σ > 0: the weighted sum of squared errors kept constant.
        sigma: f64,
        /// Lower bound, 0 < λ_min ≤ 1.
        lambda_min: f64,
    },
    /// λ keeps trace P at `target`, within [λ_min, 1].
    ConstantTrace {
        /// The trace kept, > 0.
        target: f64,
        /// Lower bound, 0 < λ_min ≤ 1.
        lambda_min: f64,
    },
}

impl Forgetting {
    /// The thesis's parest (section 4.5.1): Ydstie's with Σ = 100.
    pub const THESIS: Forgetting = Forgetting::Ydstie { sigma: 100.0, lambda_min: DEFAULT_LAMBDA_MIN };

    /// Refuse values outside the ranges above, naming the parameter.
    pub fn check(&self) -> Result<(), ControlError> {
        let unit = |name: &'static str, v: f64| {
            if v > 0.0 && v <= 1.0 {
                Ok(())
            } else {
                Err(ControlError::InvalidParameter { name, value: v, reason: "must be in (0, 1]" })
            }
        };
        match *self {
            Forgetting::Constant { lambda } => unit("lambda", lambda),
            Forgetting::Ydstie { sigma, lambda_min } => positive("sigma", sigma).and(unit("lambda_min", lambda_min)),
            Forgetting::ConstantTrace { target, lambda_min } => {
                positive("trace_target", target).and(unit("lambda_min", lambda_min))
            }
        }
    }

    /// λ(t) for a-priori error `e`, `s` = φᵀPφ, the current `trace` P and `pphi2` = ‖Pφ‖²
    /// (called only by the constant-trace policy).
    pub fn lambda(&self, e: f64, s: f64, trace: f64, pphi2: impl FnOnce() -> f64) -> f64 {
        match *self {
            Forgetting::Constant { lambda } => lambda,
            Forgetting::Ydstie { sigma, lambda_min } => (1.0 - e * e / (sigma * (1.0 + s))).clamp(lambda_min, 1.0),
            Forgetting::ConstantTrace { target, lambda_min } => {
                lambda_for_trace(trace, s, pphi2(), target).clamp(lambda_min, 1.0)
            }
        }
    }
}

/// λ_min of the variable policies unless given: a memory of no less than 20 samples. The thesis
/// gives none; below it one surprising sample could discard most of what was learnt.
pub const DEFAULT_LAMBDA_MIN: f64 = 0.95;

/// The λ > 0 for which the update gives trace P(t) = `target`, from trace P = `trace`,
/// s = φᵀPφ and q = ‖Pφ‖².
///
/// trace P(t) = (trace − q/(λ + s))/λ decreases strictly in λ (q ≤ trace·s), so the root is
/// unique: `target λ² − (trace − target s) λ − (s trace − q) = 0`, the positive root, computed
/// without cancellation. With φ = 0 it is trace/target: P is only scaled.
pub fn lambda_for_trace(trace: f64, s: f64, q: f64, target: f64) -> f64 {
    let b = trace - target * s;
    // s·trace − q ≥ 0 in exact arithmetic; rounding may make it slightly negative.
    let c = (s * trace - q).max(0.0);
    let root = (b * b + 4.0 * target * c).sqrt();
    if b >= 0.0 { (b + root) / (2.0 * target) } else { 2.0 * c / (root - b) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lambda_for_trace_gives_the_target_trace() {
        // P = diag(4, 1, 0.5) (trace 5.5), φ = (1, 2, −1): s = 4 + 4 + 0.5, Pφ = (4, 2, −0.5).
        let (trace, s, q) = (5.5, 8.5, 16.0 + 4.0 + 0.25);
        for target in [2.0, 5.5, 9.0] {
            let l = lambda_for_trace(trace, s, q, target);
            let after = (trace - q / (l + s)) / l;
            assert!((after - target).abs() < 1e-13 * target, "target {target}: lambda {l} gives {after}");
        }
        // No excitation: only the scaling, λ = trace/target.
        assert_eq!(lambda_for_trace(5.5, 0.0, 0.0, 5.5), 1.0);
        assert_eq!(lambda_for_trace(5.5, 0.0, 0.0, 11.0), 0.5);
    }

    #[test]
    fn ydstie_forgets_nothing_without_error_and_is_the_first_order_constant_information_root() {
        let f = Forgetting::Ydstie { sigma: 100.0, lambda_min: 0.5 };
        assert_eq!(f.lambda(0.0, 3.0, 1.0, || unreachable!()), 1.0);
        // The exact root of λ² + (s + r − 1)λ − s = 0 (r = ε²/Σ) agrees to O(r²).
        let (e, s) = (0.5f64, 2.0f64);
        let r = e * e / 100.0;
        let b = s + r - 1.0;
        let exact = (-b + (b * b + 4.0 * s).sqrt()) / 2.0;
        let l = f.lambda(e, s, 1.0, || unreachable!());
        assert!((l - (1.0 - r / (1.0 + s))).abs() < 1e-15);
        assert!((l - exact).abs() < 2.0 * r * r, "{l} vs exact {exact}");
        // A huge error is clamped.
        assert_eq!(f.lambda(1e3, 0.0, 1.0, || unreachable!()), 0.5);
    }

    #[test]
    fn bad_knobs_are_refused_by_name() {
        let err = |f: Forgetting| f.check().unwrap_err().to_string();
        assert!(err(Forgetting::Constant { lambda: 1.5 }).contains("lambda"));
        assert!(err(Forgetting::Constant { lambda: 0.0 }).contains("lambda"));
        assert!(err(Forgetting::Ydstie { sigma: -1.0, lambda_min: 0.9 }).contains("sigma"));
        assert!(err(Forgetting::ConstantTrace { target: 1.0, lambda_min: f64::NAN }).contains("lambda_min"));
        Forgetting::THESIS.check().unwrap();
    }
}
