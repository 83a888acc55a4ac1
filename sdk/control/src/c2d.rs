//! Exact zero-order-hold discretization of continuous transfer functions
//! with a dead time that need not be a multiple of the sample time
//! (the *modified z-transform*).
//!
//! Process plants are identified as gain / time constant / dead time
//! (thesis Table 5.1: 8 s, 46 s, 78 s dead times with T = 8 or 10 s), so the
//! fractional part of the delay matters: truncating 46 s to 5·8 s would
//! misplace the response by 6 s, whereas the method here reproduces the
//! continuous step response exactly at the sampling instants.
//!
//! # Method
//!
//! With dead time `θ = d·T + τ'`, `0 ≤ τ' < T`, the plant input seen by the
//! (delay-free) state-space part `ẋ = Ax + Bv, y = Cx + Dv` is
//! `v(t) = u_zoh(t - θ)`, which over one period `[kT, (k+1)T)` equals
//! `u(k-d-1)` for the first `τ'` seconds and `u(k-d)` for the rest. Hence
//!
//! ```text
//! x(k+1) = Φ x(k) + Γ0 u(k-d) + Γ1 u(k-d-1)
//! Φ  = e^{AT}
//! Γ0 = ∫_0^{T-τ'} e^{As} ds B
//! Γ1 = e^{A(T-τ')} ∫_0^{τ'} e^{As} ds B
//! y(k) = C x(k) + D u(k-d-1)     (τ' > 0;  D u(k-d) when τ' = 0)
//! ```
//!
//! The integrals come from one matrix exponential each of the augmented
//! matrix `[[A, B], [0, 0]]·h`, whose top-right block is `∫_0^h e^{As} ds B`.
//! The realisation is the controllable canonical form of the monic
//! denominator. The transfer function follows from
//! `C (zI-Φ)^{-1} Γ = Σ_{k=0}^{n-1} z^{n-1-k} Σ_{i=0}^{k} α_i C Φ^{k-i} Γ / det(zI-Φ)`
//! (the adjugate written with the characteristic-polynomial coefficients
//! `α`), where `det(zI-Φ) = Π (z - e^{λ_i T})` over the continuous poles
//! `λ_i`.

/// The largest |a_i/a_0| × T a continuous model may have: exp(A T) beyond it is not finite.
const MAX_SCALED_NORM: f64 = 1e100;

use nalgebra::{DMatrix, DVector};

use crate::error::{ControlError, check_finite};
use crate::poly;
use crate::tf::DiscreteTf;

/// Fractional parts of the dead time within this fraction of `T` of 0 or
/// `T` are snapped to 0 so that e.g. θ = 0.3, T = 0.1 gives d = 3, τ' = 0
/// despite `0.3 / 0.1 = 2.9999999999999996` in floating point.
const SNAP: f64 = 1e-12;

/// The highest order of a continuous model [`ContinuousTf::new`] accepts. The exact ZOH costs
/// three matrix exponentials and a root-finding of that order (O(n³) each: a 200th-order model
/// took 16 s to discretize in a debug build, a 1000th-order one 32 s optimised), and the
/// controllable canonical form and the polynomial roots lose their accuracy long before; process
/// models are of order 1 to 5.
pub const MAX_CONTINUOUS_ORDER: usize = 20;

/// Continuous transfer function `num(s)/den(s)`, coefficients in
/// **descending** powers of s (as python-control / Matlab).
#[derive(Debug, Clone, PartialEq)]
pub struct ContinuousTf {
    num: Vec<f64>,
    den: Vec<f64>,
}

impl ContinuousTf {
    /// Validate and store. Leading zero coefficients are removed (they do
    /// not change the degree); the model must be proper
    /// (`deg num <= deg den`). An all-zero numerator is allowed.
    ///
    /// Errors: empty or non-finite coefficients, all-zero denominator,
    /// improper model, an order above [`MAX_CONTINUOUS_ORDER`].
    pub fn new(num: &[f64], den: &[f64]) -> Result<Self, ControlError> {
        if num.is_empty() {
            return Err(ControlError::EmptyCoefficients { what: "numerator" });
        }
        if den.is_empty() {
            return Err(ControlError::EmptyCoefficients { what: "denominator" });
        }
        check_finite("num", num)?;
        check_finite("den", den)?;
        let den: Vec<f64> = match den.iter().position(|&c| c != 0.0) {
            Some(s) => den[s..].to_vec(),
            None => return Err(ControlError::ZeroLeadingDenominator),
        };
        let num: Vec<f64> = match num.iter().position(|&c| c != 0.0) {
            Some(s) => num[s..].to_vec(),
            None => vec![0.0],
        };
        if num.len() > den.len() {
            return Err(ControlError::Improper { num_degree: num.len() - 1, den_degree: den.len() - 1 });
        }
        if den.len() - 1 > MAX_CONTINUOUS_ORDER {
            return Err(ControlError::OrderTooHigh { order: den.len() - 1, max: MAX_CONTINUOUS_ORDER });
        }
        Ok(ContinuousTf { num, den })
    }

    /// Numerator, descending powers of s, leading zeros removed.
    pub fn num(&self) -> &[f64] {
        &self.num
    }

    /// Denominator, descending powers of s, leading zeros removed.
    pub fn den(&self) -> &[f64] {
        &self.den
    }

    /// Exact ZOH discretization of `num/den · e^{-θ s}` with sample time
    /// `ts` (see the module docs).
    ///
    /// The result has `delay = d = floor(θ/T)` and, ascending in z^-1, a
    /// numerator of length `n+2` when `τ' > 0` (`n+1` when `τ' = 0`) and a
    /// monic denominator of length `n+1`, `n = deg den`. For a strictly
    /// proper plant `num[0] == 0` (the one-sample lag of the hold).
    pub fn discretize_zoh(&self, dead_time: f64, ts: f64) -> Result<DiscreteTf, ControlError> {
        let (d, frac) = split_dead_time(dead_time, ts)?;
        let lead = self.den[0];
        let a: Vec<f64> = self.den.iter().map(|&c| c / lead).collect();
        let n = a.len() - 1;
        let mut b = vec![0.0; n + 1 - self.num.len()];
        b.extend(self.num.iter().map(|&c| c / lead));
        let feedthrough = b[0];

        if n == 0 {
            // Static gain: y(k) = D u(k-d) or D u(k-d-1).
            let num = if frac > 0.0 { vec![0.0, feedthrough] } else { vec![feedthrough] };
            return DiscreteTf::new(&num, &[1.0], d, ts);
        }

        // Controllable canonical form of b/a.
        let mut am = DMatrix::<f64>::zeros(n, n);
        for j in 0..n {
            am[(0, j)] = -a[j + 1];
        }
        for i in 1..n {
            am[(i, i - 1)] = 1.0;
        }
        let mut bv = DVector::<f64>::zeros(n);
        bv[0] = 1.0;
        let c: Vec<f64> = (1..=n).map(|i| b[i] - feedthrough * a[i]).collect();

        // exp(A T) of a matrix this large over- or underflows in f64, and nalgebra's scaling
        // loop never ends on an infinite norm: refuse the model first.
        let scaled = am.iter().fold(0.0f64, |m, x| m.max(x.abs())) * ts;
        if scaled.is_nan() || scaled > MAX_SCALED_NORM {
            return Err(ControlError::InvalidParameter {
                name: "den",
                value: scaled,
                reason: "the model's dynamics over one period are too fast to discretize (a coefficient of den, \
                         relative to the first, times the period exceeds 1e100): check den and the period",
            });
        }
        let phi = (&am * ts).exp();
        let h0 = ts - frac;
        let (phi_h0, gamma0) = zoh_blocks(&am, &bv, h0);
        let gamma1 = if frac > 0.0 {
            let (_, g) = zoh_blocks(&am, &bv, frac);
            Some(&phi_h0 * g)
        } else {
            None
        };

        // det(zI - Φ) from the continuous poles: Π (z - e^{λT}).
        let lambda = poly::roots(&a)?;
        let zpoles: Vec<_> = lambda.iter().map(|l| (l * ts).exp()).collect();
        let alpha = poly::from_roots(&zpoles); // descending in z = ascending in z^-1

        let adj_num = |gamma: &DVector<f64>| -> Vec<f64> {
            // Markov parameters v_j = C Φ^j Γ, j = 0..n-1.
            let mut v = Vec::with_capacity(n);
            let mut x = gamma.clone();
            for _ in 0..n {
                v.push(c.iter().zip(x.iter()).map(|(ci, xi)| ci * xi).sum::<f64>());
                x = &phi * x;
            }
            (0..n).map(|k| (0..=k).map(|i| alpha[i] * v[k - i]).sum()).collect()
        };

        let extra = usize::from(gamma1.is_some());
        let mut num = vec![0.0; n + 1 + extra];
        for (k, mk) in adj_num(&gamma0).into_iter().enumerate() {
            num[k + 1] += mk;
        }
        if let Some(g1) = &gamma1 {
            for (k, mk) in adj_num(g1).into_iter().enumerate() {
                num[k + 2] += mk;
            }
        }
        if feedthrough != 0.0 {
            for (j, &aj) in alpha.iter().enumerate() {
                num[j + extra] += feedthrough * aj;
            }
        }
        DiscreteTf::new(&num, &alpha, d, ts)
    }
}

/// `(e^{Ah}, ∫_0^h e^{As} ds B)` from the exponential of `[[A, B],[0, 0]]·h`.
fn zoh_blocks(a: &DMatrix<f64>, b: &DVector<f64>, h: f64) -> (DMatrix<f64>, DVector<f64>) {
    let n = a.nrows();
    let mut m = DMatrix::<f64>::zeros(n + 1, n + 1);
    m.view_mut((0, 0), (n, n)).copy_from(&(a * h));
    m.view_mut((0, n), (n, 1)).copy_from(&(b * h));
    let e = m.exp();
    (e.view((0, 0), (n, n)).into_owned(), e.view((0, n), (n, 1)).column(0).into_owned())
}

/// Split a dead time `θ ≥ 0` into `(d, τ')` with `θ = d·T + τ'`,
/// `0 ≤ τ' < T`, snapping `τ'` within `1e-12·T` of 0 or `T` to 0.
pub fn split_dead_time(dead_time: f64, ts: f64) -> Result<(usize, f64), ControlError> {
    if !(ts.is_finite() && ts > 0.0) {
        return Err(ControlError::InvalidParameter {
            name: "ts",
            value: ts,
            reason: "sample time must be positive and finite",
        });
    }
    if !(dead_time.is_finite() && dead_time >= 0.0) {
        return Err(ControlError::InvalidParameter {
            name: "dead_time",
            value: dead_time,
            reason: "dead time must be non-negative and finite",
        });
    }
    let ratio = dead_time / ts;
    // A delay line of that many samples could not be allocated: say so in the plant's terms.
    let samples = ratio.ceil() as usize; // saturating
    multicon_sdk::limits::check_values(
        &format!("a dead time of {dead_time} s at a period of {ts} s ({samples} samples)"),
        samples,
    )
    .map_err(ControlError::TooLarge)?;
    let mut d = ratio.floor();
    let mut frac = dead_time - d * ts;
    if frac >= ts * (1.0 - SNAP) {
        d += 1.0;
        frac = 0.0;
    } else if frac <= ts * SNAP {
        frac = 0.0;
    }
    Ok((d as usize, frac))
}

/// First order plus dead time `K e^{-θs} / (τ s + 1)` discretized exactly
/// (ZOH) with sample time `ts`. `τ = 0` gives a pure delayed gain.
pub fn fopdt(gain: f64, time_constant: f64, dead_time: f64, ts: f64) -> Result<DiscreteTf, ControlError> {
    check_nonneg("time_constant", time_constant)?;
    ContinuousTf::new(&[gain], &[time_constant, 1.0])?.discretize_zoh(dead_time, ts)
}

/// Second order plus dead time `K e^{-θs} / ((τ1 s + 1)(τ2 s + 1))`
/// discretized exactly (ZOH) with sample time `ts`.
pub fn sopdt(gain: f64, tau1: f64, tau2: f64, dead_time: f64, ts: f64) -> Result<DiscreteTf, ControlError> {
    check_nonneg("tau1", tau1)?;
    check_nonneg("tau2", tau2)?;
    ContinuousTf::new(&[gain], &[tau1 * tau2, tau1 + tau2, 1.0])?.discretize_zoh(dead_time, ts)
}

fn check_nonneg(name: &'static str, v: f64) -> Result<(), ControlError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter { name, value: v, reason: "must be non-negative and finite" })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_snaps_rounding() {
        assert_eq!(split_dead_time(0.3, 0.1).unwrap(), (3, 0.0));
        assert_eq!(split_dead_time(0.0, 0.1).unwrap(), (0, 0.0));
        let (d, f) = split_dead_time(46.0, 8.0).unwrap();
        assert_eq!((d, f), (5, 6.0));
        assert!(split_dead_time(-1.0, 1.0).is_err());
        assert!(split_dead_time(1.0, 0.0).is_err());
        assert!(split_dead_time(f64::INFINITY, 1.0).is_err());
    }

    #[test]
    fn a_dead_time_of_more_samples_than_an_instance_may_hold_is_refused() {
        // 10^9 s at 0.3 s: 3.3e9 samples, 27 GB of delay line.
        let e = split_dead_time(1e9, 0.3).unwrap_err();
        assert!(matches!(e, ControlError::TooLarge(_)), "{e}");
        assert!(
            e.to_string().starts_with("a dead time of 1000000000 s at a period of 0.3 s (3333333334 samples)"),
            "{e}"
        );
        // 0.3 s at 1 ns: 3e8 samples, 2.4 GB.
        assert!(matches!(split_dead_time(0.3, 1e-9), Err(ControlError::TooLarge(_))));
        assert!(matches!(fopdt(1.0, 1.0, 1e9, 0.3), Err(ControlError::TooLarge(_))));
    }

    #[test]
    fn models_above_the_highest_order_are_refused_at_once() {
        // Refused by the constructor, before any of the discretization's O(n^3) work.
        let e = ContinuousTf::new(&[1.0], &vec![1.0; 1000]).unwrap_err();
        assert_eq!(e, ControlError::OrderTooHigh { order: 999, max: MAX_CONTINUOUS_ORDER });
        assert!(e.to_string().contains("den has 1000 coefficients"), "{e}");
        let highest = vec![1.0; MAX_CONTINUOUS_ORDER + 1];
        let g = ContinuousTf::new(&[1.0], &highest).unwrap();
        assert!(g.discretize_zoh(0.0, 0.1).is_ok(), "order {MAX_CONTINUOUS_ORDER} is discretized");
    }

    #[test]
    fn continuous_validation() {
        assert!(matches!(
            ContinuousTf::new(&[1.0, 0.0, 0.0], &[1.0, 1.0]),
            Err(ControlError::Improper { num_degree: 2, den_degree: 1 })
        ));
        assert!(ContinuousTf::new(&[1.0], &[0.0, 0.0]).is_err());
        let g = ContinuousTf::new(&[0.0, 0.0, 2.0], &[0.0, 1.0, 3.0]).unwrap();
        assert_eq!(g.num(), &[2.0]);
        assert_eq!(g.den(), &[1.0, 3.0]);
    }

    #[test]
    fn first_order_without_delay_is_textbook() {
        // K/(τs+1), T: num [0, K(1-e^{-T/τ})], den [1, -e^{-T/τ}].
        let g = fopdt(2.0, 5.0, 0.0, 1.0).unwrap();
        let p = (-1.0f64 / 5.0).exp();
        assert_eq!(g.delay(), 0);
        assert_eq!(g.num().len(), 2);
        assert_eq!(g.num()[0], 0.0);
        assert!((g.num()[1] - 2.0 * (1.0 - p)).abs() < 1e-14);
        assert!((g.den()[1] + p).abs() < 1e-15);
    }

    #[test]
    fn static_gain_with_fractional_delay() {
        let g = fopdt(3.0, 0.0, 2.5, 1.0).unwrap();
        assert_eq!(g.delay(), 2);
        assert_eq!(g.num(), &[0.0, 3.0]);
        assert_eq!(g.den(), &[1.0]);
        let g = fopdt(3.0, 0.0, 2.0, 1.0).unwrap();
        assert_eq!(g.num(), &[3.0]);
    }
}
