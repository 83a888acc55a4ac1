//! Discrete transfer functions with an explicit integer delay: frequency
//! response, poles and zeros.
//!
//! A [`DiscreteTf`] is `H(z) = z^-d · N(z^-1) / D(z^-1)` with sample time
//! `ts`, coefficients in ascending powers of z^-1 exactly as in
//! [`Filter`](crate::Filter). The delay is kept separate (rather than folded
//! into N as leading zeros) because delays of dozens of samples are normal for
//! the process plants this crate targets (see thesis Table 5.1) and because
//! the analysis code treats the delay term `e^{-jωTd}` analytically.

use std::f64::consts::PI;

use nalgebra::Complex;

use crate::error::ControlError;
use crate::filter::Filter;
use crate::poly;

/// Discrete transfer function `z^-d · N(z^-1)/D(z^-1)` with sample time `ts`.
///
/// Invariants (checked by [`DiscreteTf::new`]): `num` and `den` non-empty and
/// finite, `den[0] == 1` (the constructor divides by the given `den[0]`),
/// `ts > 0` and finite.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteTf {
    num: Vec<f64>,
    den: Vec<f64>,
    delay: usize,
    ts: f64,
}

/// One point of a frequency response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreqPoint {
    /// Frequency in rad/s.
    pub omega: f64,
    /// The complex value `H(e^{jωT})`, delay included.
    pub response: Complex<f64>,
    /// `|H(e^{jωT})|`.
    pub magnitude: f64,
    /// `20·log10(magnitude)`.
    pub mag_db: f64,
    /// Phase in degrees, continuous along the requested grid (see
    /// [`DiscreteTf::freq_response`]).
    pub phase_deg: f64,
}

impl DiscreteTf {
    /// Build and normalise by `den[0]`.
    ///
    /// Errors: empty or non-finite coefficients, `den[0] == 0`, `ts` not a
    /// positive finite number.
    pub fn new(num: &[f64], den: &[f64], delay: usize, ts: f64) -> Result<Self, ControlError> {
        if !(ts.is_finite() && ts > 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "ts",
                value: ts,
                reason: "sample time must be positive and finite",
            });
        }
        // Reuse the filter's validation so both types accept the same models.
        let f = Filter::new(num, den, delay)?;
        Ok(DiscreteTf { num: f.num().to_vec(), den: f.den().to_vec(), delay, ts })
    }

    /// Normalised numerator, ascending powers of z^-1.
    pub fn num(&self) -> &[f64] {
        &self.num
    }

    /// Normalised denominator (`den[0] == 1`), ascending powers of z^-1.
    pub fn den(&self) -> &[f64] {
        &self.den
    }

    /// Integer delay `d` in samples.
    /// The numerator of z^-d N/D as one polynomial in z^-1: `d` leading zeros, then N, as a
    /// transfer-function value carries it.
    pub fn folded_num(&self) -> Vec<f64> {
        let mut num = vec![0.0; self.delay()];
        num.extend_from_slice(self.num());
        num
    }

    /// The pure delay d in samples.
    pub fn delay(&self) -> usize {
        self.delay
    }

    /// Sample time in seconds.
    pub fn ts(&self) -> f64 {
        self.ts
    }

    /// A real-time [`Filter`] implementing this transfer function, with zero
    /// initial state.
    pub fn to_filter(&self) -> Filter {
        Filter::new(&self.num, &self.den, self.delay).expect("DiscreteTf invariants guarantee a valid filter")
    }

    /// Steady-state gain `N(1)/D(1)`, `None` for an integrating model.
    pub fn dc_gain(&self) -> Option<f64> {
        self.to_filter().dc_gain()
    }

    /// Series connection `self · other` (e.g. controller times plant to get
    /// the loop transfer function). Sample times must be identical.
    pub fn series(&self, other: &DiscreteTf) -> Result<DiscreteTf, ControlError> {
        if self.ts != other.ts {
            return Err(ControlError::InvalidParameter {
                name: "ts",
                value: other.ts,
                reason: "series connection needs equal sample times",
            });
        }
        DiscreteTf::new(
            &poly::mul(&self.num, &other.num),
            &poly::mul(&self.den, &other.den),
            self.delay + other.delay,
            self.ts,
        )
    }

    /// Evaluate `H(z)` at a complex point `z != 0`, delay included.
    pub fn eval(&self, z: Complex<f64>) -> Complex<f64> {
        let w = z.inv();
        let rational = poly::eval_ascending(&self.num, w) / poly::eval_ascending(&self.den, w);
        rational * w.powu(self.delay as u32)
    }

    /// `H(e^{jωT})` at one frequency (rad/s), delay included; the same
    /// complex value as [`FreqPoint::response`].
    pub fn response_at(&self, omega: f64) -> Complex<f64> {
        self.rational_at(omega) * Complex::from_polar(1.0, -(self.delay as f64) * omega * self.ts)
    }

    /// Rational part `N/D` at `z = e^{jωT}`, evaluated with `z^-1 = e^{-jωT}`
    /// formed directly (no complex division to get `z^-1`).
    fn rational_at(&self, omega: f64) -> Complex<f64> {
        let w = Complex::from_polar(1.0, -omega * self.ts);
        poly::eval_ascending(&self.num, w) / poly::eval_ascending(&self.den, w)
    }

    /// Frequency response at `z = e^{jωT}` for each `ω` in `omega_rad_s`.
    ///
    /// Magnitude is that of the rational part (the delay has unit
    /// magnitude). Phase: the principal argument of `N/D` is unwrapped point
    /// to point along the grid in the order given (each step taken as the
    /// representative in [-180°, 180°)), the delay phase `-d·ω·T` is added
    /// analytically (so even a coarse grid cannot mis-unwrap a long delay),
    /// and finally the whole curve is shifted by a multiple of 360° so that
    /// the first point lies in (-180°, 180°]. The rational part can still be
    /// mis-unwrapped if the grid is too coarse near a pole or zero close to
    /// the unit circle; that is inherent to sampling.
    pub fn freq_response(&self, omega_rad_s: &[f64]) -> Vec<FreqPoint> {
        let mut out = Vec::with_capacity(omega_rad_s.len());
        let mut prev_wrapped = 0.0;
        let mut unwrapped = 0.0;
        for (i, &omega) in omega_rad_s.iter().enumerate() {
            let r = self.rational_at(omega);
            let wrapped = r.arg().to_degrees();
            if i == 0 {
                unwrapped = wrapped;
            } else {
                unwrapped += wrap_deg(wrapped - prev_wrapped);
            }
            prev_wrapped = wrapped;
            let delay_deg = -(self.delay as f64) * (omega * self.ts).to_degrees();
            let magnitude = r.norm();
            out.push(FreqPoint {
                omega,
                response: self.response_at(omega),
                magnitude,
                mag_db: 20.0 * magnitude.log10(),
                phase_deg: unwrapped + delay_deg,
            });
        }
        if let Some(first) = out.first() {
            let p = first.phase_deg;
            let mut principal = p.rem_euclid(360.0);
            if principal > 180.0 {
                principal -= 360.0;
            }
            let turns = ((p - principal) / 360.0).round();
            if turns != 0.0 {
                for fp in &mut out {
                    fp.phase_deg -= 360.0 * turns;
                }
            }
        }
        out
    }

    /// Zeros in the z-plane.
    ///
    /// Convention: with `n = num.len()-1`, `m = den.len()-1` and
    /// `p = max(n, m)`, numerator and denominator are multiplied by
    /// `z^(p+d)`, giving polynomials in positive powers of z:
    /// zeros are the roots of `z^p · N(z^-1)`, poles the roots of
    /// `z^(p+d) · D(z^-1)`. Hence the delay appears as `d` **poles** at
    /// `z = 0`, a shorter numerator (`n < m`) gives zeros at `z = 0`,
    /// trailing zero coefficients of `num` give zeros at `z = 0`, and leading
    /// zero coefficients of `num` (an extra sample of lag such as ZOH models
    /// have, `num[0] == 0`) lower the degree, i.e. a zero at infinity, which
    /// is not listed. Exact zeros are reported as exactly `0 + 0j`. Common
    /// factors are not cancelled.
    pub fn zeros(&self) -> Result<Vec<Complex<f64>>, ControlError> {
        let p = self.degree_bound();
        poly::roots(&poly::to_positive_powers(&self.num, p))
    }

    /// Poles in the z-plane; convention as in [`DiscreteTf::zeros`].
    pub fn poles(&self) -> Result<Vec<Complex<f64>>, ControlError> {
        let p = self.degree_bound();
        poly::roots(&poly::to_positive_powers(&self.den, p + self.delay))
    }

    fn degree_bound(&self) -> usize {
        (self.num.len() - 1).max(self.den.len() - 1)
    }
}

/// Map an angle difference in degrees into [-180, 180).
fn wrap_deg(x: f64) -> f64 {
    (x + 180.0).rem_euclid(360.0) - 180.0
}

/// `n_points` frequencies (rad/s), logarithmically spaced over `decades`
/// decades and ending exactly at the Nyquist frequency `π/ts`.
///
/// `ω_i = (π/ts) · 10^(-decades · (1 - i/(n-1)))`, with the last point set to
/// `π/ts` exactly. One point gives `[π/ts]`, zero points an empty grid.
pub fn log_frequency_grid(ts: f64, n_points: usize, decades: f64) -> Result<Vec<f64>, ControlError> {
    if !(ts.is_finite() && ts > 0.0) {
        return Err(ControlError::InvalidParameter {
            name: "ts",
            value: ts,
            reason: "sample time must be positive and finite",
        });
    }
    if !(decades.is_finite() && decades > 0.0) {
        return Err(ControlError::InvalidParameter {
            name: "decades",
            value: decades,
            reason: "must be positive and finite",
        });
    }
    let nyq = PI / ts;
    Ok(match n_points {
        0 => Vec::new(),
        1 => vec![nyq],
        n => {
            let last = (n - 1) as f64;
            let mut g: Vec<f64> = (0..n).map(|i| nyq * 10f64.powf(-decades * (1.0 - i as f64 / last))).collect();
            g[n - 1] = nyq;
            g
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn construct_and_normalise() {
        let g = DiscreteTf::new(&[0.0, 2.0], &[2.0, -1.0], 3, 0.5).unwrap();
        assert_eq!(g.num(), &[0.0, 1.0]);
        assert_eq!(g.den(), &[1.0, -0.5]);
        assert_eq!(g.delay(), 3);
        assert_eq!(g.ts(), 0.5);
        assert_eq!(g.dc_gain(), Some(2.0));
        assert!(DiscreteTf::new(&[1.0], &[1.0], 0, 0.0).is_err());
        assert!(DiscreteTf::new(&[1.0], &[1.0], 0, f64::NAN).is_err());
        assert!(DiscreteTf::new(&[1.0], &[0.0], 0, 1.0).is_err());
    }

    #[test]
    fn grid_ends_at_nyquist() {
        let g = log_frequency_grid(0.1, 5, 2.0).unwrap();
        assert_eq!(g.len(), 5);
        assert_eq!(g[4], PI / 0.1);
        assert!((g[0] - PI / 0.1 / 100.0).abs() < 1e-12);
        assert!(g.windows(2).all(|w| w[1] > w[0]));
        assert!((g[1] / g[0] - 10f64.sqrt()).abs() < 1e-12);
        assert_eq!(log_frequency_grid(1.0, 1, 3.0).unwrap(), vec![PI]);
        assert!(log_frequency_grid(1.0, 0, 3.0).unwrap().is_empty());
        assert!(log_frequency_grid(-1.0, 3, 3.0).is_err());
        assert!(log_frequency_grid(1.0, 3, 0.0).is_err());
    }

    #[test]
    fn pure_delay_phase_is_linear_and_unwrapped() {
        // z^-7: phase must be exactly -7ωT in degrees even on a coarse grid.
        let g = DiscreteTf::new(&[1.0], &[1.0], 7, 1.0).unwrap();
        let w = [0.1, 1.0, 2.0, 3.0];
        for p in g.freq_response(&w) {
            assert!((p.magnitude - 1.0).abs() < 1e-15);
            assert!((p.phase_deg + 7.0 * p.omega.to_degrees()).abs() < 1e-9);
        }
    }

    #[test]
    fn first_phase_is_principal() {
        // -1 · z^-0: phase of the first point must be +180, not -180.
        let g = DiscreteTf::new(&[-1.0], &[1.0], 0, 1.0).unwrap();
        let r = g.freq_response(&[0.0, 0.5]);
        assert_eq!(r[0].phase_deg, 180.0);
        // Large delay: first point is shifted into (-180, 180].
        let g = DiscreteTf::new(&[1.0], &[1.0], 10, 1.0).unwrap();
        let r = g.freq_response(&[3.0, 3.1]);
        assert!(r[0].phase_deg > -180.0 && r[0].phase_deg <= 180.0);
        let expect = (-30.0f64).to_degrees().rem_euclid(360.0);
        let expect = if expect > 180.0 { expect - 360.0 } else { expect };
        assert!((r[0].phase_deg - expect).abs() < 1e-9, "{} vs {expect}", r[0].phase_deg);
        assert!((r[1].phase_deg - r[0].phase_deg + 1.0f64.to_degrees()).abs() < 1e-9);
    }

    #[test]
    fn eval_matches_freq_response() {
        let g = DiscreteTf::new(&[0.2, 0.1], &[1.0, -0.7], 2, 0.5).unwrap();
        let p = g.freq_response(&[1.3])[0];
        let z = Complex::from_polar(1.0, 1.3 * 0.5);
        assert!((g.eval(z) - p.response).norm() < 1e-14);
    }

    #[test]
    fn poles_and_zeros_convention() {
        // z^-2 (0 + 1 z^-1) / (1 - 0.5 z^-1): n = m = 1, p = 1, d = 2.
        // zeros: roots of 0 z + 1 -> none; poles: roots of z^3 - 0.5 z^2.
        let g = DiscreteTf::new(&[0.0, 1.0], &[1.0, -0.5], 2, 1.0).unwrap();
        assert!(g.zeros().unwrap().is_empty());
        let mut p = g.poles().unwrap();
        p.sort_by(|a, b| a.re.total_cmp(&b.re));
        assert_eq!(p.len(), 3);
        assert_eq!(p[0], Complex::new(0.0, 0.0));
        assert_eq!(p[1], Complex::new(0.0, 0.0));
        assert!((p[2] - Complex::new(0.5, 0.0)).norm() < 1e-15);
        // Short numerator: 1 / (1 - 0.5 z^-1) = z / (z - 0.5): zero at origin.
        let g = DiscreteTf::new(&[1.0], &[1.0, -0.5], 0, 1.0).unwrap();
        assert_eq!(g.zeros().unwrap(), vec![Complex::new(0.0, 0.0)]);
    }

    #[test]
    fn series_multiplies() {
        let a = DiscreteTf::new(&[1.0], &[1.0, -0.5], 1, 1.0).unwrap();
        let b = DiscreteTf::new(&[2.0, 1.0], &[1.0], 2, 1.0).unwrap();
        let c = a.series(&b).unwrap();
        assert_eq!(c.num(), &[2.0, 1.0]);
        assert_eq!(c.den(), &[1.0, -0.5]);
        assert_eq!(c.delay(), 3);
        let z = Complex::new(0.3, 0.8);
        assert!((c.eval(z) - a.eval(z) * b.eval(z)).norm() < 1e-12);
        let other_ts = DiscreteTf::new(&[1.0], &[1.0], 0, 2.0).unwrap();
        assert!(a.series(&other_ts).is_err());
    }
}
