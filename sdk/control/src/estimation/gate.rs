//! Cluett's regressor normalisation and the dead-zone with a lower and an upper bound (thesis
//! sections 3.2, 3.3 and 3.5.5; Cluett, Shah & Fisher 1988).
//!
//! ```text
//! n(t) = max(max_i |φ_i(t)|, c)                    eqs. 3.2.7, 3.5.22 (c > 0, nominally 1)
//! x(t) = φ(t)/n(t),   yⁿ(t) = y(t)/n(t)             eqs. 3.5.20-3.5.21
//! eⁿ(t) = yⁿ(t) − θ(t−1)ᵀx(t) = e(t)/n(t)           eq. 3.2.10: the normalised a-priori error
//! ```
//!
//! Estimation on (x, yⁿ) rather than (φ, y) has the same θ (the regression is homogeneous)
//! and bounds what one sample can do: |x_i| ≤ 1, so a large signal cannot make a large update.
//!
//! The dead-zone judges eⁿ: |eⁿ| ≤ `lower` is noise, nothing to learn (no update, P untouched);
//! |eⁿ| > `upper` is not credible as process behaviour (an outlier), see
//! [`crate::estimation::ArxEstimator`] for what happens to it.

use crate::error::ControlError;

/// n(t) of eq. 3.5.22.
pub fn normalization(phi: &[f64], c: f64) -> f64 {
    phi.iter().fold(c, |n, p| n.max(p.abs()))
}

/// Lower and upper bounds on |eⁿ| (the thesis's `db_l`, `db_h`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZone {
    /// At or below: no update.
    pub lower: f64,
    /// Above: an outlier (`f64::INFINITY`: none).
    pub upper: f64,
}

/// What the dead-zone makes of one normalised error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Between the bounds: learn from it.
    Update,
    /// Inside the lower bound.
    Hold,
    /// Past the upper bound.
    Outlier,
}

impl DeadZone {
    /// The thesis's parest (section 4.5.1): db_l = 0.1, db_h = 1000.
    pub const THESIS: DeadZone = DeadZone { lower: 0.1, upper: 1000.0 };

    /// 0 ≤ lower < upper (upper may be infinite).
    pub fn check(&self) -> Result<(), ControlError> {
        if !(self.lower >= 0.0 && self.lower.is_finite()) {
            return Err(ControlError::InvalidParameter {
                name: "db_l",
                value: self.lower,
                reason: "must be >= 0 and finite",
            });
        }
        if self.upper.is_nan() || self.upper <= self.lower {
            return Err(ControlError::InvalidParameter {
                name: "db_h",
                value: self.upper,
                reason: "must be above db_l",
            });
        }
        Ok(())
    }

    /// The verdict on `en`; with `outliers` false the upper bound is not applied.
    pub fn judge(&self, en: f64, outliers: bool) -> Verdict {
        let size = en.abs();
        if size <= self.lower {
            Verdict::Hold
        } else if outliers && size > self.upper {
            Verdict::Outlier
        } else {
            Verdict::Update
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_normalization_is_the_largest_regressor_magnitude_or_c() {
        assert_eq!(normalization(&[0.2, -0.5], 1.0), 1.0);
        assert_eq!(normalization(&[0.2, -5.0, 3.0], 1.0), 5.0);
        assert_eq!(normalization(&[], 0.5), 0.5);
    }

    #[test]
    fn the_dead_zone_holds_inside_and_rejects_beyond() {
        let dz = DeadZone { lower: 0.1, upper: 2.0 };
        assert_eq!(dz.judge(0.1, true), Verdict::Hold);
        assert_eq!(dz.judge(-0.1000001, true), Verdict::Update);
        assert_eq!(dz.judge(2.0, true), Verdict::Update);
        assert_eq!(dz.judge(-2.5, true), Verdict::Outlier);
        assert_eq!(dz.judge(-2.5, false), Verdict::Update);
        assert!(DeadZone { lower: 1.0, upper: 1.0 }.check().is_err());
        assert!(DeadZone { lower: -1.0, upper: 1.0 }.check().is_err());
        DeadZone::THESIS.check().unwrap();
    }
}
