//! The four weightings P, Q, R, T as rational functions of z^-1, checked together, and what the
//! controller derives from them: the filter polynomial T' = T Pn Qd (here Tn Pn Qd over Td).

use multicon_control::augmented::max_zero_modulus;
use multicon_control::{Coefficients, Polynomial, poly};

/// Which weighting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Which {
    P,
    Q,
    R,
    T,
}

impl Which {
    fn name(self) -> &'static str {
        match self {
            Which::P => "P",
            Which::Q => "Q",
            Which::R => "R",
            Which::T => "T",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Weightings {
    pub p: Coefficients,
    pub q: Coefficients,
    pub r: Coefficients,
    pub t: Coefficients,
}

/// What the controller uses of T: the signals are filtered by 1/T' = td/tn.
#[derive(Debug, Clone, PartialEq)]
pub struct Filtering {
    /// T'n = Tn Pn Qd.
    pub tn: Vec<f64>,
    /// T'd = Td.
    pub td: Vec<f64>,
    /// T'(1), the gain of the predictor's integrator term (eq. 3.5.17).
    pub t1: f64,
}

impl Weightings {
    pub fn get(&self, which: Which) -> &Coefficients {
        match which {
            Which::P => &self.p,
            Which::Q => &self.q,
            Which::R => &self.r,
            Which::T => &self.t,
        }
    }

    /// These weightings with one polynomial replaced.
    pub fn replacing(&self, which: Which, part: Polynomial, value: &[f64]) -> Weightings {
        let mut w = self.clone();
        let c = self.get(which).replacing(part, value);
        match which {
            Which::P => w.p = c,
            Which::Q => w.q = c,
            Which::R => w.r = c,
            Which::T => w.t = c,
        }
        w
    }

    /// Check that every filter the controller runs is causal and stable, and return the
    /// filtering they give. Allocates (create and on-line changes only).
    pub fn check(&self) -> Result<Filtering, String> {
        for which in [Which::P, Which::Q, Which::R, Which::T] {
            let c = self.get(which);
            let name = which.name();
            if c.num.is_empty() || c.den.is_empty() {
                return Err(format!("{name}: numerator and denominator need at least one coefficient"));
            }
            if c.num.iter().chain(&c.den).any(|x| !x.is_finite()) {
                return Err(format!("{name}: coefficients must be finite"));
            }
            stable(&format!("{name}'s denominator"), &c.den)?;
        }
        if poly::trim(&self.r.num).iter().all(|&x| x == 0.0) {
            return Err("R's numerator is zero: the setpoint would not reach the control law".into());
        }
        let tn = poly::mul(&poly::mul(&self.t.num, &self.p.num), &self.q.den);
        stable("T' = Tn Pn Qd (P's numerator must be minimum phase: the signals are filtered by 1/T')", &tn)?;
        let t1 = poly::at_one(&tn) / poly::at_one(&self.t.den);
        Ok(Filtering { tn, td: self.t.den.clone(), t1 })
    }

    /// P(1) and Q(1): the augmented output at rest is P(1) y + Q(1) u.
    pub fn gains_at_one(&self) -> (f64, f64) {
        let at = |c: &Coefficients| poly::at_one(&c.num) / poly::at_one(&c.den);
        (at(&self.p), at(&self.q))
    }
}

/// `c` as a denominator: a non-zero leading coefficient and every zero inside the unit circle.
fn stable(what: &str, c: &[f64]) -> Result<(), String> {
    if c[0] == 0.0 {
        return Err(format!("{what}: the leading coefficient is zero (not causal)"));
    }
    let m = max_zero_modulus(c).map_err(|e| format!("{what}: {e}"))?;
    if m >= 1.0 {
        return Err(format!(
            "{what}: {c:?} has a zero of modulus {m:.6}, on or outside the unit circle (unstable filter)"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plain() -> Weightings {
        let one = Coefficients::new(&[1.0], &[1.0]);
        Weightings { p: one.clone(), q: Coefficients::new(&[0.0], &[1.0]), r: one.clone(), t: one }
    }

    #[test]
    fn the_filter_is_t_times_pn_times_qd() {
        let w = plain()
            .replacing(Which::P, Polynomial::Num, &[5.0, -4.0])
            .replacing(Which::Q, Polynomial::Den, &[1.0, -0.7])
            .replacing(Which::T, Polynomial::Num, &[1.0, -0.8]);
        let f = w.check().unwrap();
        let want = poly::mul(&poly::mul(&[1.0, -0.8], &[5.0, -4.0]), &[1.0, -0.7]);
        assert_eq!(f.tn, want);
        assert!((f.t1 - 0.2 * 1.0 * 0.3).abs() < 1e-15);
    }

    #[test]
    fn unstable_filters_are_refused_with_the_reason() {
        let e = plain().replacing(Which::P, Polynomial::Num, &[1.0, -2.0]).check().unwrap_err();
        assert!(e.contains("minimum phase") && e.contains("2.0"), "{e}");
        let e = plain().replacing(Which::Q, Polynomial::Den, &[1.0, -1.0]).check().unwrap_err();
        assert!(e.contains("Q's denominator"), "{e}");
        let e = plain().replacing(Which::R, Polynomial::Den, &[0.0, 1.0]).check().unwrap_err();
        assert!(e.contains("not causal"), "{e}");
        assert!(plain().replacing(Which::R, Polynomial::Num, &[0.0]).check().is_err());
    }
}
