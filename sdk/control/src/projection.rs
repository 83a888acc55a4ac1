//! The normalised projection estimator with a dead-zone of the Robust Adaptive Controller
//! (thesis section 3.3, after Cluett, Shah and Fisher 1988), for the model `ψ = θᵀ φ + Δ`.
//!
//! The caller normalises the data by `n(t) ≥ max(|positional data|, c)` (eqs. 3.2.7, 3.5.22), so
//! that the estimator sees `ψⁿ = ψ/n` and `x = φ/n` and the disturbance `Δ/n` is bounded. Then,
//! with the a-priori error `eⁿ = ψⁿ − θ(t−1)ᵀ x` and `s = ζ² xᵀx`:
//!
//! ```text
//! θ(t)      = θ(t−1) + ζ² eⁿ x / (1 + ζ² xᵀx)                                  eq. 3.3.2
//! Δb'(ζ)    = (2 + 2 ζ² xᵀx)/(2 + ζ² xᵀx) · Δb      (from Δb at ζ = 0 to 2Δb)   eq. 3.3.4
//! ζ² = 0                       if |eⁿ| ≤ Δb'(ζ_l)           (inside the dead-zone)
//! ζ² = ζ_u²                    if |eⁿ| > Δb'(ζ_u)
//! ζ² = ζ_b² = 2(|eⁿ| − Δb) / ((2Δb − |eⁿ|) xᵀx)   otherwise: the ζ with Δb'(ζ_b) = |eⁿ|  eq. 3.3.8
//! ```
//!
//! The thesis prints eq. 3.3.1 with |eⁿ| on the left of a signed difference, and the dead-zone
//! condition 3.3.3 as `|eⁿ| ≥ Δb' < 2Δb`; the reading above (no update while |eⁿ| ≤ Δb'(ζ_l)) is
//! the one its own summary gives after eq. 3.3.9 (docs/thesis-notes.md).
//!
//! The thesis lets ζ² be anything in (ζ_l², ζ_b²], "to ensure nonsingularity of the leading
//! coefficient associated with U(t)": a controller divides by one coefficient of θ (RAC's g0).
//! Along the update that coefficient moves monotonically with ζ², so with a [`Guard`] the
//! estimator takes the largest ζ² in the interval that keeps it at least `min_abs` from zero on
//! the side it was on, and makes no update if there is none.

use crate::error::ControlError;

/// The dead-zone and the bounds on the update weighting ζ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZone {
    /// Δb, the bound on the normalised disturbance (0: no dead-zone).
    pub delta_b: f64,
    /// ζ_l ≥ 0: no update while |eⁿ| ≤ Δb'(ζ_l).
    pub zeta_lower: f64,
    /// ζ_u > ζ_l: the largest weighting, taken when |eⁿ| > Δb'(ζ_u).
    pub zeta_upper: f64,
}

impl DeadZone {
    /// Check the bounds: Δb ≥ 0 and 0 ≤ ζ_l < ζ_u, all finite.
    pub fn check(&self) -> Result<(), ControlError> {
        let bad = |name, value, reason| Err(ControlError::InvalidParameter { name, value, reason });
        if !(self.delta_b.is_finite() && self.delta_b >= 0.0) {
            return bad("dead_zone", self.delta_b, "the dead-zone Δb must be finite and >= 0");
        }
        if !(self.zeta_lower.is_finite() && self.zeta_lower >= 0.0) {
            return bad("zeta_lower", self.zeta_lower, "ζ_l must be finite and >= 0");
        }
        if !(self.zeta_upper.is_finite() && self.zeta_upper > self.zeta_lower) {
            return bad("zeta_upper", self.zeta_upper, "ζ_u must be finite and larger than ζ_l");
        }
        Ok(())
    }

    /// Δb'(ζ) of eq. 3.3.4 for `zeta2` = ζ² and `xx` = xᵀx.
    pub fn bound(&self, zeta2: f64, xx: f64) -> f64 {
        let s = zeta2 * xx;
        (2.0 + 2.0 * s) / (2.0 + s) * self.delta_b
    }

    /// The weighting ζ² the dead-zone rule gives for an a-priori error `e` and `xx` = xᵀx
    /// (0 inside the dead-zone), before any guard.
    pub fn weighting(&self, e: f64, xx: f64) -> f64 {
        let (zl2, zu2) = (self.zeta_lower * self.zeta_lower, self.zeta_upper * self.zeta_upper);
        let ae = e.abs();
        if xx <= 0.0 || ae <= self.bound(zl2, xx) {
            0.0
        } else if ae > self.bound(zu2, xx) {
            zu2
        } else {
            // Δb'(ζ_l) < |e| <= Δb'(ζ_u) < 2Δb, so both factors are positive.
            (2.0 * (ae - self.delta_b) / ((2.0 * self.delta_b - ae) * xx)).clamp(zl2, zu2)
        }
    }
}

/// A coefficient of θ a controller divides by (RAC's g0), kept at least `min_abs` from zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Guard {
    /// The index of the guarded coefficient in θ.
    pub index: usize,
    /// The least |θ[index]| an update may leave.
    pub min_abs: f64,
}

/// What one update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Update {
    /// The a-priori normalised error eⁿ.
    pub error: f64,
    /// The weighting ζ² used (0: no update).
    pub zeta2: f64,
    /// The error was inside the dead-zone (or there was no excitation, xᵀx = 0).
    pub in_dead_zone: bool,
    /// The guard lowered ζ² or cancelled the update to keep the guarded coefficient from zero.
    pub guarded: bool,
}

/// θ and the rules that update it.
#[derive(Debug, Clone, PartialEq)]
pub struct ProjectionEstimator {
    theta: Vec<f64>,
    /// The dead-zone of eqs. 3.3.3–3.3.9.
    pub dead_zone: DeadZone,
    /// The coefficient kept away from zero, if any.
    pub guard: Option<Guard>,
}

impl ProjectionEstimator {
    /// Start from `theta0` (finite).
    pub fn new(theta0: &[f64], dead_zone: DeadZone, guard: Option<Guard>) -> Result<Self, ControlError> {
        crate::error::check_finite("θ(0)", theta0)?;
        dead_zone.check()?;
        if let Some(g) = guard
            && (g.index >= theta0.len() || !(g.min_abs.is_finite() && g.min_abs >= 0.0))
        {
            return Err(ControlError::InvalidParameter {
                name: "guard",
                value: g.index as f64,
                reason: "the guarded coefficient must be in θ and its bound finite and >= 0",
            });
        }
        Ok(ProjectionEstimator { theta: theta0.to_vec(), dead_zone, guard })
    }

    /// The parameter estimate θ.
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }

    /// Replace θ (same length, finite).
    pub fn set_theta(&mut self, theta: &[f64]) -> Result<(), ControlError> {
        if theta.len() != self.theta.len() {
            return Err(ControlError::StateLength { expected: self.theta.len(), got: theta.len() });
        }
        crate::error::check_finite("θ", theta)?;
        self.theta.copy_from_slice(theta);
        Ok(())
    }

    /// The prediction θᵀ x.
    pub fn predict(&self, x: &[f64]) -> f64 {
        self.theta.iter().zip(x).map(|(t, x)| t * x).sum()
    }

    /// One update from the normalised output `psi_n` and regressor `x` (of θ's length). Does not
    /// allocate. Errors (θ unchanged): non-finite data, or an update that would leave θ
    /// non-finite.
    pub fn update(&mut self, psi_n: f64, x: &[f64]) -> Result<Update, ControlError> {
        debug_assert_eq!(x.len(), self.theta.len());
        if !psi_n.is_finite() {
            return Err(ControlError::NonFinite { what: "normalised output ψ/n", index: 0, value: psi_n });
        }
        crate::error::check_finite("normalised regressor φ/n", x)?;
        let error = psi_n - self.predict(x);
        let xx: f64 = x.iter().map(|v| v * v).sum();
        let mut zeta2 = self.dead_zone.weighting(error, xx);
        let in_dead_zone = zeta2 == 0.0;
        let mut guarded = false;
        if !in_dead_zone && let Some(g) = self.guard {
            let limited = self.guarded_weighting(g, error, x[g.index], xx, zeta2);
            guarded = limited != zeta2;
            zeta2 = limited;
        }
        if zeta2 > 0.0 {
            let gain = zeta2 * error / (1.0 + zeta2 * xx);
            if !(gain.is_finite() && x.iter().all(|v| (gain * v).is_finite())) {
                return Err(ControlError::Numerical("the projection update is not finite"));
            }
            let before = self.guard.map(|g| self.theta[g.index]);
            for (t, v) in self.theta.iter_mut().zip(x) {
                *t += gain * v;
            }
            // A guarded update aims at the bound itself; rounding may land a few ulps short of it.
            if let (Some(g), Some(before)) = (self.guard, before)
                && guarded
                && self.theta[g.index].abs() < g.min_abs
            {
                self.theta[g.index] = before.signum() * g.min_abs;
            }
        }
        Ok(Update { error, zeta2, in_dead_zone, guarded })
    }

    /// The largest ζ² ≤ `zeta2` (and above ζ_l²) that keeps θ[g.index] at least g.min_abs from
    /// zero on its present side; 0 when none does.
    fn guarded_weighting(&self, g: Guard, error: f64, xi: f64, xx: f64, zeta2: f64) -> f64 {
        let old = self.theta[g.index];
        let at = |z2: f64| old + z2 * error * xi / (1.0 + z2 * xx);
        if at(zeta2).abs() >= g.min_abs && at(zeta2).signum() == old.signum() {
            return zeta2;
        }
        if old.abs() < g.min_abs {
            return 0.0;
        }
        // θ_i(z2) is monotone in z2: solve θ_i(z2) = target, target on old's side.
        let target = old.signum() * g.min_abs;
        let v = error * xi;
        let z2 = (target - old) / (v - (target - old) * xx);
        let zl2 = self.dead_zone.zeta_lower * self.dead_zone.zeta_lower;
        if z2.is_finite() && z2 > zl2 && z2 < zeta2 { z2 } else { 0.0 }
    }
}

/// The thesis's rule for the dead-zone (section 3.7.2): with the data normalised so that the
/// normalised output is at most 1, a prediction error of the fraction `err` (0..=1) of the
/// signals' size is let through when Δb = err/2 (the dead-zone's bound runs up to 2Δb).
pub fn dead_zone_for_fractional_error(err: f64) -> Result<f64, ControlError> {
    if !(0.0..=1.0).contains(&err) {
        return Err(ControlError::InvalidParameter {
            name: "fractional_error",
            value: err,
            reason: "the fractional prediction error must be in [0, 1]",
        });
    }
    Ok(err / 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MeasurementNoise;

    const DZ: DeadZone = DeadZone { delta_b: 0.05, zeta_lower: 0.0, zeta_upper: 10.0 };

    #[test]
    fn the_bound_runs_from_delta_b_to_twice_delta_b() {
        assert_eq!(DZ.bound(0.0, 0.3), 0.05);
        assert!((DZ.bound(1e12, 0.3) - 0.1).abs() < 1e-12);
        // s = ζ² xᵀx = 2: (2 + 4)/(2 + 2) Δb = 1.5 Δb.
        assert!((DZ.bound(4.0, 0.5) - 0.075).abs() < 1e-15);
    }

    #[test]
    fn inside_the_band_the_weighting_puts_the_error_on_the_bound() {
        // Eq. 3.3.8 solves Δb'(ζ_b) = |e|: check it by evaluating eq. 3.3.4 at the answer.
        let xx = 0.2;
        for e in [0.051, 0.06, 0.08, -0.07, 0.09] {
            let z2 = DZ.weighting(e, xx);
            assert!(z2 > 0.0 && z2 < 100.0, "e = {e}: ζ² = {z2}");
            assert!((DZ.bound(z2, xx) - e.abs()).abs() < 1e-12, "e = {e}");
        }
        assert_eq!(DZ.weighting(0.05, xx), 0.0, "on Δb'(ζ_l = 0) = Δb: no update");
        assert_eq!(DZ.weighting(0.2, xx), 100.0, "beyond Δb'(ζ_u): ζ_u²");
        assert_eq!(DZ.weighting(1.0, 0.0), 0.0, "no excitation: no update");
        // ζ_l > 0 widens the dead-zone to Δb'(ζ_l).
        let wide = DeadZone { zeta_lower: 2.0, ..DZ };
        assert_eq!(wide.weighting(0.06, xx), 0.0, "Δb'(2) = {}", wide.bound(4.0, xx));
    }

    #[test]
    fn the_update_is_eq_3_3_2() {
        let mut est = ProjectionEstimator::new(&[0.5, -0.2], DZ, None).unwrap();
        let x = [0.3, 0.4];
        let u = est.update(1.0, &x).unwrap();
        // eⁿ = 1 - (0.15 - 0.08) = 0.93 > 2Δb: ζ² = 100, xᵀx = 0.25.
        assert!((u.error - 0.93).abs() < 1e-15 && u.zeta2 == 100.0 && !u.in_dead_zone);
        let gain = 100.0 * 0.93 / (1.0 + 100.0 * 0.25);
        assert!((est.theta()[0] - (0.5 + gain * 0.3)).abs() < 1e-15);
        assert!((est.theta()[1] - (-0.2 + gain * 0.4)).abs() < 1e-15);
        // The a-posteriori error is eⁿ/(1 + ζ² xᵀx).
        assert!(((1.0 - est.predict(&x)) - 0.93 / 26.0).abs() < 1e-14);
    }

    /// Normalised data of y(t) = θᵀφ(t) + v(t) for a PRBS-excited first-order process, θ = [a, b]
    /// of y(t) = a y(t−1) + b u(t−1).
    fn process_data(n: usize, noise: f64, mut visit: impl FnMut(f64, [f64; 2])) {
        let (a, b) = (0.8, 0.5);
        let mut rng = MeasurementNoise::new(noise, 7, 0).unwrap();
        let mut lfsr: u32 = 0x5a;
        let (mut y, mut u) = (0.0, 1.0);
        for _ in 0..n {
            let y_next = a * y + b * u + rng.sample();
            let phi = [y, u];
            let norm = phi.iter().map(|v: &f64| v.abs()).fold(1.0, f64::max);
            visit(y_next / norm, [phi[0] / norm, phi[1] / norm]);
            y = y_next;
            let bit = ((lfsr >> 6) ^ (lfsr >> 5)) & 1;
            lfsr = ((lfsr << 1) | bit) & 0x7f;
            u = if lfsr & 1 == 1 { 1.0 } else { -1.0 };
        }
    }

    #[test]
    fn without_a_dead_zone_it_converges_to_the_true_parameters() {
        let dz = DeadZone { delta_b: 0.0, ..DZ };
        let mut est = ProjectionEstimator::new(&[1.0, 1.0], dz, None).unwrap();
        process_data(3000, 0.0, |psi, x| {
            est.update(psi, &x).unwrap();
        });
        // Noise-free data fit exactly: projection converges geometrically (error below 1e-12 after
        // a few hundred PRBS samples; 1e-9 leaves room).
        assert!((est.theta()[0] - 0.8).abs() < 1e-9 && (est.theta()[1] - 0.5).abs() < 1e-9, "{:?}", est.theta());
    }

    #[test]
    fn with_a_dead_zone_noise_within_the_bound_does_not_move_theta() {
        // Start at the true θ. The normaliser is >= 1, so |eⁿ| <= |noise|, and Δb = 0.05 is 6.25σ of
        // noise with σ = 0.008 (a chance of 4e-10 a sample): θ must not move at all over 10^5
        // samples (no drift).
        let mut est = ProjectionEstimator::new(&[0.8, 0.5], DZ, None).unwrap();
        let mut updates = 0;
        process_data(100_000, 0.008, |psi, x| {
            let u = est.update(psi, &x).unwrap();
            updates += usize::from(!u.in_dead_zone);
        });
        assert_eq!(updates, 0);
        assert_eq!(est.theta(), &[0.8, 0.5]);
    }

    #[test]
    fn the_guard_keeps_the_divisor_away_from_zero() {
        // θ = [g0], x = [1]: the unguarded update would take g0 from 0.1 towards psi = -1.
        let g = Guard { index: 0, min_abs: 0.05 };
        let mut est = ProjectionEstimator::new(&[0.1], DZ, Some(g)).unwrap();
        let u = est.update(-1.0, &[1.0]).unwrap();
        assert!(u.guarded && u.zeta2 > 0.0);
        assert!(est.theta()[0] >= 0.05 && est.theta()[0] - 0.05 < 1e-12, "stops on the bound: {}", est.theta()[0]);
        // Already on the bound and pushed further: no update (to rounding: θ sits on the bound
        // to 1e-12, so the ζ² that reaches it may come out as a few ulps rather than 0).
        let u = est.update(-1.0, &[1.0]).unwrap();
        assert!(u.guarded && u.zeta2 < 1e-9, "{u:?}");
        assert!((est.theta()[0] - 0.05).abs() < 1e-12);
        // Pushed away from zero: unguarded.
        let u = est.update(1.0, &[1.0]).unwrap();
        assert!(!u.guarded && est.theta()[0] > 0.5);
    }

    #[test]
    fn bad_data_is_refused_and_theta_kept() {
        let mut est = ProjectionEstimator::new(&[1.0, 2.0], DZ, None).unwrap();
        assert!(est.update(f64::NAN, &[1.0, 0.0]).is_err());
        assert!(est.update(1.0, &[f64::INFINITY, 0.0]).is_err());
        assert_eq!(est.theta(), &[1.0, 2.0]);
        assert!(ProjectionEstimator::new(&[f64::NAN], DZ, None).is_err());
        assert!(ProjectionEstimator::new(&[1.0], DeadZone { zeta_upper: 0.0, ..DZ }, None).is_err());
        assert!(ProjectionEstimator::new(&[1.0], DeadZone { delta_b: -1.0, ..DZ }, None).is_err());
        assert!(ProjectionEstimator::new(&[1.0], DZ, Some(Guard { index: 1, min_abs: 0.1 })).is_err());
        assert_eq!(dead_zone_for_fractional_error(0.1).unwrap(), 0.05);
        assert!(dead_zone_for_fractional_error(1.5).is_err());
    }
}
