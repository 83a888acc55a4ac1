//! Discrete rational filter in difference-equation (direct) form.
//!
//! This is the workhorse of the `tf` ACT plugin: each control period it is
//! fed one input sample and returns one output sample. It therefore never
//! allocates in [`Filter::step`] and performs exactly the same floating-point
//! operations in exactly the same order every step, so that a run is
//! bit-for-bit reproducible and an independent re-implementation of the
//! difference equation (see the "Arithmetic" section) agrees to rounding.
//!
//! # Model
//!
//! ```text
//!            z^-d · N(z^-1)        N(z^-1) = n0 + n1 z^-1 + ... + n_{nb-1} z^-(nb-1)
//! y(t)  =  ----------------- u(t)
//!               D(z^-1)            D(z^-1) = d0 + d1 z^-1 + ... + d_na z^-na
//! ```
//!
//! i.e. `D(z^-1) y(t) = N(z^-1) u(t-d)`. At construction the coefficients are
//! normalised by `d0`: `b[i] = n[i] / d0`, `a[j] = d[j] / d0` (so `a[0] == 1`
//! exactly). The accessors [`Filter::num`] and [`Filter::den`] return these
//! normalised coefficients, because they are what the filter actually uses.
//!
//! # Arithmetic
//!
//! With `nb = num.len()`, `na = den.len() - 1`, each call to `step(u)`
//! computes, in IEEE double precision, without fused multiply-add:
//!
//! ```text
//! acc = 0.0
//! for i in 0..nb        { acc = acc + b[i] * u(t - d - i) }   // ascending i
//! for j in 1..=na       { acc = acc - a[j] * y(t - j)     }   // ascending j
//! y(t) = acc
//! ```
//!
//! where `u(t)` is the argument of this call and `u(t-k)`, `y(t-k)` are the
//! values from earlier calls (or from [`Filter::reset`] / [`Filter::set_state`]
//! before there were enough calls). The initial `0.0 +` is exact, so the
//! first term is simply `b[0] * u(t-d)` (the only observable difference is
//! that a `-0.0` result comes out as `+0.0`). An independent re-implementation
//! that uses the same normalised coefficients ([`Filter::num`],
//! [`Filter::den`]) and this order reproduces the output bit for bit; with
//! un-normalised coefficients and `den[0] != 1` expect differences of a few
//! ulps from the division.
//!
//! # State layout
//!
//! The histories are shifting arrays (newest first), both part of the state:
//!
//! * input history, length `d + nb`: `[u(t), u(t-1), ..., u(t-d-nb+1)]`
//!   where `t` is the most recent call;
//! * output history, length `na`: `[y(t), y(t-1), ..., y(t-na+1)]`.
//!
//! [`Filter::state`] returns the input history followed by the output history.

use crate::error::{ControlError, check_finite};

/// Discrete rational filter `y = z^-d N(z^-1)/D(z^-1) u` (see module docs for
/// the exact arithmetic).
#[derive(Debug, Clone, PartialEq)]
pub struct Filter {
    /// Normalised numerator `b[i] = num[i] / den[0]`.
    b: Vec<f64>,
    /// Normalised denominator `a[j] = den[j] / den[0]`, `a[0] == 1`.
    a: Vec<f64>,
    delay: usize,
    /// `[u(t), u(t-1), ..., u(t-d-nb+1)]`, newest first.
    u_hist: Vec<f64>,
    /// `[y(t), ..., y(t-na+1)]`, newest first.
    y_hist: Vec<f64>,
}

impl Filter {
    /// Build a filter from `num` and `den` in ascending powers of z^-1 and an
    /// integer input delay `delay` (samples). Histories start at zero.
    ///
    /// Errors: empty `num` or `den`, `den[0] == 0`, any non-finite coefficient.
    pub fn new(num: &[f64], den: &[f64], delay: usize) -> Result<Filter, ControlError> {
        if num.is_empty() {
            return Err(ControlError::EmptyCoefficients { what: "numerator" });
        }
        if den.is_empty() {
            return Err(ControlError::EmptyCoefficients { what: "denominator" });
        }
        check_finite("num", num)?;
        check_finite("den", den)?;
        let d0 = den[0];
        if d0 == 0.0 {
            return Err(ControlError::ZeroLeadingDenominator);
        }
        let b: Vec<f64> = num.iter().map(|&x| x / d0).collect();
        let mut a: Vec<f64> = den.iter().map(|&x| x / d0).collect();
        a[0] = 1.0;
        // Normalisation can overflow (e.g. tiny d0); refuse rather than run NaN.
        check_finite("num / den[0]", &b)?;
        check_finite("den / den[0]", &a)?;
        // The histories, the coefficients and a folded model copy: refuse a delay line the
        // process could not allocate rather than abort on it.
        let u_len = delay.saturating_add(b.len());
        multicon_sdk::limits::check_values(
            &format!("a delay of {delay} samples (with {} + {} coefficients)", b.len(), a.len()),
            u_len.saturating_add(a.len()).saturating_mul(2),
        )
        .map_err(ControlError::TooLarge)?;
        Ok(Filter { u_hist: vec![0.0; u_len], y_hist: vec![0.0; a.len() - 1], b, a, delay })
    }

    /// Feed one input sample, return the output sample of this period.
    ///
    /// No allocation; see the module docs for the exact sum order.
    pub fn step(&mut self, u: f64) -> f64 {
        // Shift the input history (newest first) and insert u(t).
        let nu = self.u_hist.len();
        self.u_hist.copy_within(0..nu - 1, 1);
        self.u_hist[0] = u;

        let mut acc = 0.0_f64;
        let d = self.delay;
        for (i, &bi) in self.b.iter().enumerate() {
            acc += bi * self.u_hist[d + i];
        }
        // y_hist[j-1] currently holds y(t-j).
        for (aj, &yj) in self.a[1..].iter().zip(self.y_hist.iter()) {
            acc -= aj * yj;
        }

        let ny = self.y_hist.len();
        if ny > 0 {
            self.y_hist.copy_within(0..ny - 1, 1);
            self.y_hist[0] = acc;
        }
        acc
    }

    /// Fill all input history with `u0` and all output history with `y0`.
    ///
    /// This puts the filter at rest for a bumpless start: if the next inputs
    /// stay at `u0` the output stays exactly at `y0` provided `(u0, y0)` is a
    /// fixed point of the difference equation, i.e. `sum(b)·u0 == sum(a)·y0`
    /// (`y0 = dc_gain·u0`, or, for a filter with an integrator where
    /// `sum(a) == 0`, `u0 == 0` with any `y0`). The values are stored as given
    /// even if they are not a fixed point; the caller chooses.
    pub fn reset(&mut self, u0: f64, y0: f64) {
        self.u_hist.fill(u0);
        self.y_hist.fill(y0);
    }

    /// Internal state for save/load: input history then output history
    /// (layout in the module docs). Length is [`Filter::state_len`].
    pub fn state(&self) -> Vec<f64> {
        let mut s = Vec::with_capacity(self.state_len());
        s.extend_from_slice(&self.u_hist);
        s.extend_from_slice(&self.y_hist);
        s
    }

    /// Restore a state previously obtained from [`Filter::state`] of a filter
    /// with the same structure. Errors on wrong length or non-finite values;
    /// on error the filter is unchanged.
    pub fn set_state(&mut self, s: &[f64]) -> Result<(), ControlError> {
        let expected = self.state_len();
        if s.len() != expected {
            return Err(ControlError::StateLength { expected, got: s.len() });
        }
        check_finite("state", s)?;
        let nu = self.u_hist.len();
        self.u_hist.copy_from_slice(&s[..nu]);
        self.y_hist.copy_from_slice(&s[nu..]);
        Ok(())
    }

    /// Take `other`'s histories without allocating, to run a copy of this filter ahead (a
    /// projection) from where `other` is. Errors (nothing copied) unless both have the same
    /// delay and orders.
    pub fn copy_histories_from(&mut self, other: &Filter) -> Result<(), ControlError> {
        if self.u_hist.len() != other.u_hist.len() || self.y_hist.len() != other.y_hist.len() {
            return Err(ControlError::StateLength { expected: self.state_len(), got: other.state_len() });
        }
        self.u_hist.copy_from_slice(&other.u_hist);
        self.y_hist.copy_from_slice(&other.y_hist);
        Ok(())
    }

    /// Length of [`Filter::state`]: `delay + num.len() + den.len() - 1`.
    pub fn state_len(&self) -> usize {
        self.u_hist.len() + self.y_hist.len()
    }

    /// Normalised numerator coefficients (`num[i] / den[0]`), ascending z^-1.
    pub fn num(&self) -> &[f64] {
        &self.b
    }

    /// Normalised denominator coefficients (`den[j] / den[0]`, first is 1).
    pub fn den(&self) -> &[f64] {
        &self.a
    }

    /// The numerator of z^-d N/D as one polynomial in z^-1: `d` leading zeros, then N
    /// (normalised), as a transfer-function value carries it.
    pub fn folded_num(&self) -> Vec<f64> {
        let mut num = vec![0.0; self.delay];
        num.extend_from_slice(&self.b);
        num
    }

    /// Integer input delay `d` in samples.
    pub fn delay(&self) -> usize {
        self.delay
    }

    /// This filter with new coefficients of the same orders, keeping its delay and histories,
    /// so that an on-line change goes on from the current state rather than restarting.
    pub fn with_coefficients(&self, num: &[f64], den: &[f64]) -> Result<Filter, ControlError> {
        if num.len() != self.b.len() || den.len() != self.a.len() {
            return Err(ControlError::OrderChanged {
                num: self.b.len(),
                den: self.a.len(),
                got_num: num.len(),
                got_den: den.len(),
            });
        }
        let mut filter = Filter::new(num, den, self.delay)?;
        filter.set_state(&self.state())?;
        Ok(filter)
    }

    /// Steady-state gain `N(1)/D(1) = sum(b)/sum(a)` (sums in ascending
    /// index order); `None` if `sum(a) == 0` (integrating filter).
    pub fn dc_gain(&self) -> Option<f64> {
        let sn: f64 = self.b.iter().sum();
        let sd: f64 = self.a.iter().sum();
        if sd == 0.0 { None } else { Some(sn / sd) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_delay_line_larger_than_an_instance_may_allocate_is_refused_not_attempted() {
        // 10^12 samples would be 8 TB: an abort on the failed allocation before this check.
        let e = Filter::new(&[0.0, 0.5], &[1.0, -0.5], 1_000_000_000_000).unwrap_err();
        assert!(matches!(e, ControlError::TooLarge(_)), "{e}");
        assert!(e.to_string().starts_with("a delay of 1000000000000 samples"), "{e}");
        assert!(e.to_string().contains("more than an instance may allocate (64 MiB)"), "{e}");
        assert!(Filter::new(&[1.0], &[1.0], usize::MAX).is_err(), "no overflow");
        // Within the limit it is an ordinary delay line.
        assert!(Filter::new(&[1.0], &[1.0], 1_000_000).is_ok());
    }

    #[test]
    fn rejects_bad_coefficients() {
        assert_eq!(Filter::new(&[], &[1.0], 0), Err(ControlError::EmptyCoefficients { what: "numerator" }));
        assert_eq!(Filter::new(&[1.0], &[], 0), Err(ControlError::EmptyCoefficients { what: "denominator" }));
        assert_eq!(Filter::new(&[1.0], &[0.0, 1.0], 0), Err(ControlError::ZeroLeadingDenominator));
        assert!(matches!(Filter::new(&[1.0, f64::NAN], &[1.0], 0), Err(ControlError::NonFinite { index: 1, .. })));
        assert!(matches!(Filter::new(&[1.0], &[f64::INFINITY], 0), Err(ControlError::NonFinite { index: 0, .. })));
        assert!(matches!(Filter::new(&[1.0], &[1e-300, 1e300], 0), Err(ControlError::NonFinite { .. })));
    }

    #[test]
    fn new_coefficients_go_on_from_the_histories_and_keep_the_orders() {
        // y(t) = 0.5 y(t-1) + 0.5 u(t): a unit step gives 0.5, 0.75.
        let mut f = Filter::new(&[0.5], &[1.0, -0.5], 0).unwrap();
        f.step(1.0);
        assert_eq!(f.step(1.0), 0.75);
        // Then y(t) = 0.5 y(t-1) + u(t), from y(t-1) = 0.75: 1.375, not a restart at 1.
        let mut g = f.with_coefficients(&[1.0], &[1.0, -0.5]).unwrap();
        assert_eq!(g.step(1.0), 1.375);
        let err = f.with_coefficients(&[1.0, 0.0], &[1.0, -0.5]).unwrap_err();
        assert_eq!(err, ControlError::OrderChanged { num: 1, den: 2, got_num: 2, got_den: 2 });
    }

    #[test]
    fn the_folded_numerator_carries_the_delay_as_leading_zeros() {
        let f = Filter::new(&[2.0, 4.0], &[2.0, -1.0], 2).unwrap();
        assert_eq!(f.folded_num(), [0.0, 0.0, 1.0, 2.0]);
    }

    #[test]
    fn normalises_by_den0() {
        let f = Filter::new(&[2.0, 4.0], &[2.0, -1.0], 3).unwrap();
        assert_eq!(f.num(), &[1.0, 2.0]);
        assert_eq!(f.den(), &[1.0, -0.5]);
        assert_eq!(f.delay(), 3);
        assert_eq!(f.state_len(), 3 + 2 + 1);
    }

    #[test]
    fn pure_delay_shifts_input() {
        let mut f = Filter::new(&[1.0], &[1.0], 2).unwrap();
        let out: Vec<f64> = [1.0, 2.0, 3.0, 4.0].iter().map(|&u| f.step(u)).collect();
        assert_eq!(out, vec![0.0, 0.0, 1.0, 2.0]);
    }

    #[test]
    fn first_order_impulse_response() {
        // y(t) = 0.5 y(t-1) + u(t-1)  => impulse response 0, 1, 0.5, 0.25, ...
        let mut f = Filter::new(&[0.0, 1.0], &[1.0, -0.5], 0).unwrap();
        let out: Vec<f64> = [1.0, 0.0, 0.0, 0.0].iter().map(|&u| f.step(u)).collect();
        assert_eq!(out, vec![0.0, 1.0, 0.5, 0.25]);
        // Same with the one-sample lag expressed as delay instead.
        let mut g = Filter::new(&[1.0], &[1.0, -0.5], 1).unwrap();
        let out2: Vec<f64> = [1.0, 0.0, 0.0, 0.0].iter().map(|&u| g.step(u)).collect();
        assert_eq!(out, out2);
    }

    /// Independent recomputation of the documented difference equation with
    /// plain arrays indexed by time (zero initial conditions); must agree
    /// bit for bit since the sum order is documented.
    #[test]
    fn matches_documented_difference_equation_exactly() {
        let num = [0.3, -0.2, 0.05];
        let den = [1.0, -1.1, 0.3, -0.02];
        let d = 2;
        let mut f = Filter::new(&num, &den, d).unwrap();
        let n = 60;
        let u: Vec<f64> = (0..n).map(|k| ((k * 7 % 11) as f64 - 5.0) * 0.37).collect();
        let mut y = vec![0.0; n];
        for t in 0..n {
            let mut acc = 0.0;
            for (i, bi) in num.iter().enumerate() {
                if t >= d + i {
                    acc += bi * u[t - d - i];
                }
            }
            for (j, aj) in den.iter().enumerate().skip(1) {
                if t >= j {
                    acc -= aj * y[t - j];
                }
            }
            y[t] = acc;
            assert_eq!(f.step(u[t]).to_bits(), y[t].to_bits(), "t = {t}");
        }
    }

    #[test]
    fn reset_gives_steady_state() {
        let mut f = Filter::new(&[0.2, 0.1], &[1.0, -0.7], 3).unwrap();
        let g = f.dc_gain().unwrap();
        assert!((g - 1.0).abs() < 1e-15);
        f.reset(2.0, 2.0 * g);
        for _ in 0..20 {
            assert!((f.step(2.0) - 2.0 * g).abs() < 1e-14);
        }
        // Integrator: any y0 with u0 = 0 is at rest.
        let mut i = Filter::new(&[0.0, 0.5], &[1.0, -1.0], 0).unwrap();
        assert_eq!(i.dc_gain(), None);
        i.reset(0.0, 7.5);
        for _ in 0..5 {
            assert_eq!(i.step(0.0), 7.5);
        }
    }

    #[test]
    fn state_round_trip() {
        let mut f = Filter::new(&[0.1, 0.2, 0.3], &[1.0, -0.5, 0.06], 1).unwrap();
        for k in 0..7 {
            f.step(k as f64);
        }
        let s = f.state();
        assert_eq!(s.len(), f.state_len());
        let mut g = Filter::new(&[0.1, 0.2, 0.3], &[1.0, -0.5, 0.06], 1).unwrap();
        g.set_state(&s).unwrap();
        for k in 0..10 {
            let u = (k as f64).sin();
            assert_eq!(f.step(u).to_bits(), g.step(u).to_bits());
        }
        assert_eq!(g.set_state(&s[1..]), Err(ControlError::StateLength { expected: s.len(), got: s.len() - 1 }));
        let mut bad = s.clone();
        bad[2] = f64::NAN;
        let before = g.state();
        assert!(g.set_state(&bad).is_err());
        assert_eq!(g.state(), before);
    }

    #[test]
    fn static_gain_has_no_output_history() {
        let mut f = Filter::new(&[3.0], &[2.0], 0).unwrap();
        assert_eq!(f.step(2.0), 3.0);
        assert_eq!(f.state(), vec![2.0]);
        assert_eq!(f.dc_gain(), Some(1.5));
    }
}
