//! GPC's j-step predictor (Clarke, Mohtadi and Tuffs 1987) from the CARIMA model with the
//! T-filter, in the adaptive ACTs' convention (docs/adaptive.md: u(t) = U(t−1)):
//!
//! ```text
//! A(z^-1) y(t) = z^-d B(z^-1) U(t−1) + T(z^-1) ξ(t)/Δ,        Δ = 1 − z^-1
//! ```
//!
//! Two Diophantine identities for each j of the horizon (see [`crate::diophantine`]):
//!
//! ```text
//! T = E_j A Δ + z^-j F_j                (E_j: j terms of T/(AΔ))
//! E_j z^-d B = G_j T + z^-j Γ_j         (G_j: j terms of E_j z^-d B/T)
//! ```
//!
//! Multiplying the model by E_j Δ at t + j and using both:
//!
//! ```text
//! y(t+j) = F_j y^f(t) + Γ_j ΔU^f(t−1) + G_j ΔU(t+j−1) + E_j ξ(t+j),    y^f = y/T, ΔU^f = ΔU/T
//! ```
//!
//! The last term is future noise (zero mean), G_j ΔU(t+j−1) holds only future moves ΔU(t)..
//! ΔU(t+j−1) (G_j's coefficients are the step response s_1..s_j), and the rest is known at t:
//! the free response, the prediction with the input held at U(t−1),
//!
//! ```text
//! y°(t+j|t) = F_j y^f(t) + Γ_j ΔU^f(t−1)
//! ```
//!
//! which is what the multistep law ([`crate::MultistepLaw`]) takes, as MAPC takes the Kalman
//! filter's. T is the observer polynomial: with T equal to the innovations polynomial of the
//! Kalman predictor (its C′), the two predictors are the same optimal predictor of the same
//! model, started from different initial conditions (docs/mapc.md).
//!
//! An adaptive model changes every sample: [`CarimaPredictor::set_model`] redoes both divisions
//! for every j in buffers sized at creation ([`LongDivision::reset`]).

use crate::diophantine::LongDivision;
use crate::error::{ControlError, check_finite};
use crate::filter::Filter;
use crate::multistep::Horizon;
use crate::poly;

/// The residual filter of the least-squares (T-filter) predictor, eq. 4.2.32: G_f = F/T with F
/// of `T = E AΔ + z^-(d+1) F`. Its (d+1)-step prediction is a Smith predictor with this filter on
/// the residual (eq. 4.2.31, index corrected: docs/thesis-notes.md). Returns F, ascending; G_f(1) = 1
/// because F(1) = T(1).
pub fn t_filter_residual(a: &[f64], t: &[f64], delay: usize) -> Result<Vec<f64>, ControlError> {
    check_finite("a", a)?;
    check_finite("t", t)?;
    match t.first() {
        None | Some(0.0) => return Err(ControlError::ZeroLeadingDenominator),
        _ if poly::at_one(t) == 0.0 => {
            return Err(ControlError::InvalidParameter { name: "T(1)", value: 0.0, reason: "T must not contain Δ" });
        }
        _ => {}
    }
    let a_delta = poly::delta(&[&[1.0], a].concat());
    Ok(crate::diophantine(t, &a_delta, delay + 1)?.f)
}

/// The free response of the CARIMA model over the output horizon, from filtered y and ΔU.
/// Allocates only in [`new`](Self::new).
#[derive(Debug, Clone)]
pub struct CarimaPredictor {
    horizon: Horizon,
    delay: usize,
    na: usize,
    nb: usize,
    /// T, normalised so that t[0] = 1.
    t: Vec<f64>,
    /// A Δ (na + 2 coefficients).
    a_delta: Vec<f64>,
    /// z^-d B (d + nb coefficients).
    b_delayed: Vec<f64>,
    /// T / (AΔ): E_j and F_j, one j at a time.
    t_by_a_delta: LongDivision,
    /// E_j z^-d B / T: G_j and Γ_j.
    by_t: LongDivision,
    /// E_j z^-d B, zero-padded to the longest (j = N2).
    e_b: Vec<f64>,
    /// F_j for j = N1..N2, `f_len` each.
    f: Vec<f64>,
    f_len: usize,
    /// Γ_j for j = N1..N2, `gamma_len` each.
    gamma: Vec<f64>,
    gamma_len: usize,
    /// G_N2: the step response s_1..s_N2 as the second identity gives it.
    g: Vec<f64>,
    /// 1/T on y and on ΔU.
    y_filter: Filter,
    du_filter: Filter,
    /// y^f(t), y^f(t−1), ... (newest first, `f_len` values).
    y_f: Vec<f64>,
    /// ΔU^f(t−1), ΔU^f(t−2), ... (newest first, `gamma_len` values).
    du_f: Vec<f64>,
    /// U(t−1) of the last sample; `None` before the first (or after a restart).
    last_u: Option<f64>,
    model_set: bool,
}

impl CarimaPredictor {
    /// A predictor for `A` of order `na` (`a = [a1..a_na]`), `B` with `nb` coefficients, delay
    /// `delay` = d, observer polynomial `t` (ascending, t[0] ≠ 0, roots inside the unit circle),
    /// over the output horizon `horizon` (its Nu is not used).
    pub fn new(
        na: usize,
        nb: usize,
        delay: usize,
        t: &[f64],
        horizon: Horizon,
    ) -> Result<CarimaPredictor, ControlError> {
        if nb == 0 {
            return Err(ControlError::EmptyCoefficients { what: "B" });
        }
        if t.is_empty() {
            return Err(ControlError::EmptyCoefficients { what: "T" });
        }
        check_finite("T", t)?;
        if t[0] == 0.0 {
            return Err(ControlError::ZeroLeadingDenominator);
        }
        let t = poly::trim(t).iter().map(|c| c / t[0]).collect::<Vec<_>>();
        let largest = poly::roots(&t)?.iter().map(|r| r.norm()).fold(0.0f64, f64::max);
        if largest >= 1.0 {
            return Err(ControlError::InvalidParameter {
                name: "T",
                value: largest,
                reason: "the T-filter must be stable: the roots of T lie inside the unit circle",
            });
        }
        let n2 = horizon.n2;
        let a_delta = vec![0.0; na + 2];
        let b_delayed = vec![0.0; delay + nb];
        let e_b = vec![0.0; n2 + delay + nb - 1];
        // A placeholder AΔ of the right length (Δ itself, a = 0): set_model fills it in.
        let mut placeholder = vec![0.0; na + 2];
        placeholder[..2].copy_from_slice(&[1.0, -1.0]);
        let t_by_a_delta = LongDivision::new(&t, &placeholder, n2)?;
        let by_t = LongDivision::new(&e_b, &t, n2)?;
        let (f_len, gamma_len) = (t_by_a_delta.remainder().len(), by_t.remainder().len());
        let rows = horizon.outputs();
        Ok(CarimaPredictor {
            horizon,
            delay,
            na,
            nb,
            y_filter: Filter::new(&[1.0], &t, 0)?,
            du_filter: Filter::new(&[1.0], &t, 0)?,
            t,
            a_delta,
            b_delayed,
            t_by_a_delta,
            by_t,
            e_b,
            f: vec![0.0; rows * f_len],
            f_len,
            gamma: vec![0.0; rows * gamma_len],
            gamma_len,
            g: vec![0.0; n2],
            y_f: vec![0.0; f_len],
            du_f: vec![0.0; gamma_len],
            last_u: None,
            model_set: false,
        })
    }

    /// The observer polynomial T, normalised (t[0] = 1).
    pub fn t(&self) -> &[f64] {
        &self.t
    }

    /// New model coefficients `a = [a1..a_na]`, `b = [b1..b_nb]` (the orders given at creation):
    /// E_j, F_j, G_j, Γ_j for every j of the horizon. Does not allocate. On error the last
    /// model is kept.
    pub fn set_model(&mut self, a: &[f64], b: &[f64]) -> Result<(), ControlError> {
        if a.len() != self.na || b.len() != self.nb {
            return Err(ControlError::OrderChanged { num: self.nb, den: self.na, got_num: b.len(), got_den: a.len() });
        }
        check_finite("a", a)?;
        check_finite("b", b)?;
        // AΔ = (1 + a1 z^-1 + ...)(1 − z^-1).
        for (i, c) in self.a_delta.iter_mut().enumerate() {
            let ai = |k: usize| if k == 0 { 1.0 } else { a.get(k - 1).copied().unwrap_or(0.0) };
            *c = ai(i) - if i > 0 { ai(i - 1) } else { 0.0 };
        }
        self.b_delayed[..self.delay].fill(0.0);
        self.b_delayed[self.delay..].copy_from_slice(b);
        self.t_by_a_delta.reset(&self.t, &self.a_delta)?;
        let (n1, n2) = (self.horizon.n1, self.horizon.n2);
        for j in 1..=n2 {
            self.t_by_a_delta.advance();
            // E_j z^-d B into the padded buffer.
            let e = self.t_by_a_delta.quotient();
            self.e_b.fill(0.0);
            for (i, &ei) in e.iter().enumerate() {
                for (k, &bk) in self.b_delayed.iter().enumerate() {
                    self.e_b[i + k] += ei * bk;
                }
            }
            self.by_t.reset(&self.e_b, &self.t)?;
            for _ in 0..j {
                self.by_t.advance();
            }
            if j >= n1 {
                let row = j - n1;
                self.f[row * self.f_len..(row + 1) * self.f_len].copy_from_slice(self.t_by_a_delta.remainder());
                self.gamma[row * self.gamma_len..(row + 1) * self.gamma_len].copy_from_slice(self.by_t.remainder());
            }
            if j == n2 {
                self.g.copy_from_slice(self.by_t.quotient());
            }
        }
        self.model_set = true;
        Ok(())
    }

    /// The step response s_1..s_N2 as G_N2 of the second identity (equal to
    /// [`step_response`](crate::step_response) of the same model up to rounding).
    pub fn step_coefficients(&self) -> &[f64] {
        &self.g
    }

    /// F_j of the current model, j in N1..N2.
    pub fn f(&self, j: usize) -> &[f64] {
        let row = j - self.horizon.n1;
        &self.f[row * self.f_len..(row + 1) * self.f_len]
    }

    /// Γ_j of the current model, j in N1..N2.
    pub fn gamma(&self, j: usize) -> &[f64] {
        let row = j - self.horizon.n1;
        &self.gamma[row * self.gamma_len..(row + 1) * self.gamma_len]
    }

    /// The state a snapshot keeps (the data filters and their histories, the last input; the
    /// model is set again every sample): with it a predictor made with the same orders, delay,
    /// T and horizon continues exactly.
    pub fn save(&self) -> Vec<f64> {
        let mut s = vec![self.last_u.unwrap_or(f64::NAN)];
        s.extend(self.y_filter.state());
        s.extend(self.du_filter.state());
        s.extend_from_slice(&self.y_f);
        s.extend_from_slice(&self.du_f);
        s
    }

    /// Restore what [`save`](Self::save) wrote; on an error nothing changes.
    pub fn load(&mut self, s: &[f64]) -> Result<(), ControlError> {
        let (ny, nu) = (self.y_filter.state_len(), self.du_filter.state_len());
        let expected = 1 + ny + nu + self.y_f.len() + self.du_f.len();
        if s.len() != expected {
            return Err(ControlError::StateLength { expected, got: s.len() });
        }
        let (mut y_filter, mut du_filter) = (self.y_filter.clone(), self.du_filter.clone());
        y_filter.set_state(&s[1..1 + ny])?;
        du_filter.set_state(&s[1 + ny..1 + ny + nu])?;
        let rest = &s[1 + ny + nu..];
        crate::error::check_finite("state", rest)?;
        (self.y_filter, self.du_filter) = (y_filter, du_filter);
        let (y_f, du_f) = rest.split_at(self.y_f.len());
        self.y_f.copy_from_slice(y_f);
        self.du_f.copy_from_slice(du_f);
        self.last_u = if s[0].is_nan() { None } else { Some(s[0]) };
        Ok(())
    }

    /// Start again at rest at the next sample (after a gap in the samples).
    pub fn restart(&mut self) {
        self.last_u = None;
    }

    /// The sample's data: `u` = U(t−1), the input held over the last period, and `y` = y(t).
    /// The first sample (or the first after [`restart`](Self::restart)) starts at rest there:
    /// y constant at y(t) and no input moves before. Does not allocate.
    pub fn observe(&mut self, u: f64, y: f64) {
        let du = match self.last_u {
            Some(previous) => u - previous,
            None => {
                let y_f = y / poly::at_one(&self.t);
                self.y_filter.reset(y, y_f);
                self.y_f.fill(y_f);
                self.du_filter.reset(0.0, 0.0);
                self.du_f.fill(0.0);
                0.0
            }
        };
        self.last_u = Some(u);
        push_newest(&mut self.y_f, self.y_filter.step(y));
        push_newest(&mut self.du_f, self.du_filter.step(du));
    }

    /// The free response y°(t+j|t), j = N1..N2, into `out`: the prediction with the input held
    /// at U(t−1) from t on. Returns false (out untouched) before a model is set or a sample
    /// observed.
    pub fn free_response(&self, out: &mut [f64]) -> bool {
        if !self.model_set || self.last_u.is_none() {
            return false;
        }
        for (row, o) in out.iter_mut().enumerate().take(self.horizon.outputs()) {
            let f = &self.f[row * self.f_len..(row + 1) * self.f_len];
            let gamma = &self.gamma[row * self.gamma_len..(row + 1) * self.gamma_len];
            *o = dot(f, &self.y_f) + dot(gamma, &self.du_f);
        }
        true
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Shift a newest-first history by one and put `x` in front.
fn push_newest(history: &mut [f64], x: f64) {
    let n = history.len();
    history.copy_within(0..n - 1, 1);
    history[0] = x;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::step_response;

    /// The CARIMA model simulated directly: AΔ y(t) = z^-d B ΔU(t−1) + T ξ(t), at rest at
    /// (u0, y0) before t = 0. Inputs as the predictor receives them: `u[k]` = U(k − 1), the
    /// input held over [k − 1, k).
    struct Carima {
        a_delta: Vec<f64>,
        b_delayed: Vec<f64>,
        t: Vec<f64>,
        y0: f64,
        u0: f64,
    }

    impl Carima {
        /// y(0..len) for inputs `u[k]` = U(k−1) and noise `xi`.
        fn simulate(&self, u: &[f64], xi: &[f64]) -> Vec<f64> {
            let n = u.len();
            let mut y: Vec<f64> = Vec::with_capacity(n);
            let y_at = |y: &[f64], k: isize| if k < 0 { self.y0 } else { y[k as usize] };
            // ΔU(k−1) = U(k−1) − U(k−2) = u[k] − u[k−1].
            let du_at = |k: isize| {
                let at = |k: isize| if k < 0 { self.u0 } else { u[k as usize] };
                at(k) - at(k - 1)
            };
            for k in 0..n as isize {
                let mut acc = 0.0;
                for (i, c) in self.a_delta.iter().enumerate().skip(1) {
                    acc -= c * y_at(&y, k - i as isize);
                }
                for (i, c) in self.b_delayed.iter().enumerate() {
                    acc += c * du_at(k - i as isize);
                }
                for (i, c) in self.t.iter().enumerate() {
                    let j = k - i as isize;
                    if j >= 0 {
                        acc += c * xi[j as usize];
                    }
                }
                y.push(acc);
            }
            y
        }
    }

    fn noise(k: usize) -> f64 {
        // Deterministic, irregular, zero at k = 0 (the start is at rest).
        if k == 0 { 0.0 } else { 0.05 * ((k as f64 * 1.7).sin() + (k as f64 * 0.31).cos() * 0.5) }
    }

    #[test]
    fn the_free_response_is_the_model_run_on_with_the_input_held_and_no_more_noise() {
        let (a, b, d) = ([-1.5, 0.56], [0.3, 0.15], 2);
        let t = [1.0, -1.2, 0.36];
        let h = Horizon::new(2, 12, 3).unwrap();
        let (y0, u0) = (35.0, 50.0);
        let plant = Carima {
            a_delta: poly::delta(&[1.0, a[0], a[1]]),
            b_delayed: [vec![0.0; d], b.to_vec()].concat(),
            t: t.to_vec(),
            y0,
            u0,
        };
        let mut p = CarimaPredictor::new(2, 2, d, &t, h).unwrap();
        p.set_model(&a, &b).unwrap();
        let mut s = vec![0.0; h.n2];
        step_response(&a, &b, d, &mut s);
        for (x, y) in p.step_coefficients().iter().zip(&s) {
            assert!((x - y).abs() < 1e-13, "G_N2 {x} vs step response {y}");
        }
        let total = 60;
        let u: Vec<f64> = (0..total).map(|k| if k < 3 { u0 } else { u0 + ((k / 5) % 3) as f64 - 1.0 }).collect();
        let xi: Vec<f64> = (0..total).map(noise).collect();
        let y = plant.simulate(&u, &xi);
        let mut free = vec![0.0; h.outputs()];
        for k in 0..40 {
            p.observe(u[k], y[k]);
            assert!(p.free_response(&mut free));
            // The future: input held at U(k−1), i.e. u[k+i] = u[k], no noise after k. Plus moves.
            for moves in [[0.0, 0.0, 0.0], [0.7, -0.2, 0.4]] {
                let mut u_future = u[..=k].to_vec();
                let mut level = u[k];
                for i in 1..=h.n2 {
                    // u[k + i] = U(k + i − 1): the move at k + m shows in u[k + m + 1].
                    if i - 1 < h.nu {
                        level += moves[i - 1];
                    }
                    u_future.push(level);
                }
                let mut xi_future = xi[..=k].to_vec();
                xi_future.resize(u_future.len(), 0.0);
                let direct = plant.simulate(&u_future, &xi_future);
                for (r, f) in free.iter().enumerate() {
                    let j = h.n1 + r;
                    let forced: f64 = (0..h.nu).filter(|&m| j > m).map(|m| s[j - m - 1] * moves[m]).sum();
                    let predicted = f + forced;
                    // Signals of order 50 through second-order recursions over ~50 samples:
                    // rounding is a few 1e-13; a wrong index is of order the noise, 1e-2.
                    assert!(
                        (predicted - direct[k + j]).abs() < 1e-9,
                        "k = {k}, j = {j}, moves {moves:?}: predicted {predicted}, simulated {}",
                        direct[k + j]
                    );
                }
            }
        }
    }

    #[test]
    fn the_identities_hold_for_every_horizon() {
        let (a, b, d) = ([-0.9], [0.1, 0.05, 0.02], 1);
        let t = [1.0, -0.8];
        let h = Horizon::new(1, 8, 1).unwrap();
        let mut p = CarimaPredictor::new(1, 3, d, &t, h).unwrap();
        p.set_model(&a, &b).unwrap();
        let a_delta = poly::delta(&[1.0, a[0]]);
        let b_delayed = [vec![0.0; d], b.to_vec()].concat();
        for j in h.n1..=h.n2 {
            // T = E_j AΔ + z^-j F_j, with E_j recomputed by the one-shot division.
            let first = crate::diophantine(&t, &a_delta, j).unwrap();
            let mut shifted = vec![0.0; j];
            shifted.extend_from_slice(p.f(j));
            let rebuilt = poly::add(&poly::mul(&first.e, &a_delta), &shifted);
            for (i, c) in rebuilt.iter().enumerate() {
                assert!((c - t.get(i).copied().unwrap_or(0.0)).abs() < 1e-13, "j = {j}: {rebuilt:?}");
            }
            // E_j z^-d B = G_j T + z^-j Γ_j, G_j = s_1..s_j.
            let e_b = poly::mul(&first.e, &b_delayed);
            let mut shifted = vec![0.0; j];
            shifted.extend_from_slice(p.gamma(j));
            let rebuilt = poly::add(&poly::mul(&p.step_coefficients()[..j], &t), &shifted);
            for (i, c) in rebuilt.iter().enumerate() {
                assert!((c - e_b.get(i).copied().unwrap_or(0.0)).abs() < 1e-13, "j = {j}: {rebuilt:?} vs {e_b:?}");
            }
        }
    }

    #[test]
    fn the_t_filter_residual_is_unity_at_zero_frequency_and_low_pass_when_t_is_slower_than_a() {
        // A = 1 − 0.901 z^-1 (Fig. 4.1), T = 1 − β z^-1, no delay: F = (1.901 − β) − 0.901 z^-1 by
        // hand (T − AΔ, shifted once), so |G_f(−1)| = (2.802 − β)/(1 + β): below 1 iff β > 0.901.
        for beta in [0.5, 0.9, 0.901, 0.95] {
            let f = t_filter_residual(&[-0.901], &[1.0, -beta], 0).unwrap();
            assert!((f[0] - (1.901 - beta)).abs() < 1e-12 && (f[1] + 0.901).abs() < 1e-12, "{f:?}");
            let gf = crate::DiscreteTf::new(&f, &[1.0, -beta], 0, 1.0).unwrap();
            assert!((gf.response_at(0.0).norm() - 1.0).abs() < 1e-12);
            let nyquist = gf.response_at(std::f64::consts::PI).norm();
            assert!((nyquist - (2.802 - beta) / (1.0 + beta)).abs() < 1e-12, "β = {beta}: {nyquist}");
        }
        // One sample of delay: T = E AΔ + z^-2 F with E = 1 + e1 z^-1; by hand e1 = 1.901 − β and
        // F = [1.901 e1 − 0.901, −0.901 e1].
        let beta = 0.8;
        let f = t_filter_residual(&[-0.901], &[1.0, -beta], 1).unwrap();
        let e1 = 1.901 - beta;
        assert!((f[0] - (1.901 * e1 - 0.901)).abs() < 1e-12 && (f[1] + 0.901 * e1).abs() < 1e-12, "{f:?}");
        assert!(t_filter_residual(&[-0.9], &[1.0, -1.0], 0).is_err(), "T(1) = 0");
        assert!(t_filter_residual(&[f64::NAN], &[1.0], 0).is_err());
    }

    #[test]
    fn at_the_delay_plus_one_the_prediction_is_a_smith_predictor_with_residual_filter_f_over_t() {
        // Eq. 4.2.31 (with its index corrected): ŷ(t+d+1|t) = B/A U(t) + F/T (y(t) − z^-(d+1) B/A U(t)),
        // F from T = E AΔ + z^-(d+1) F, evaluated here with plain filters on the same data. The
        // free response holds U(t) = U(t−1): B/A U(t) is the delay-free model run one sample past
        // U(t−1) with the input held.
        let (a, b, d) = ([-0.901], [0.045], 5);
        let t = [1.0, -1.8, 0.81]; // (1 − 0.9 z^-1)², the T of Figs. 4.9–4.10
        let k = d + 1;
        let h = Horizon::new(k, k, 1).unwrap();
        let mut p = CarimaPredictor::new(1, 1, d, &t, h).unwrap();
        p.set_model(&a, &b).unwrap();
        let f = crate::diophantine(&t, &poly::delta(&[1.0, a[0]]), k).unwrap().f;
        let (den, num) = ([1.0, a[0]], b);
        let mut model = Filter::new(&num, &den, 0).unwrap(); // B/A, fed U(t − 1) at t
        let mut ahead = model.clone();
        let mut model_delayed = Filter::new(&num, &den, d).unwrap(); // z^-d B/A on U(t − 1)
        let mut residual_filter = Filter::new(&f, &t, 0).unwrap();
        let (y0, u0) = (2.0, 1.0);
        let gain = b[0] / (1.0 + a[0]);
        model.reset(u0, gain * u0);
        model_delayed.reset(u0, gain * u0);
        let r0 = y0 - gain * u0;
        residual_filter.reset(r0, r0 * poly::at_one(&f) / poly::at_one(&t));
        let mut out = [0.0];
        for n in 0..80 {
            let u = u0 + if n > 10 { ((n / 7) % 3) as f64 - 1.0 } else { 0.0 };
            // Any measurement will do: the identity is between two ways of computing from it.
            let y = y0 + 0.3 * (n as f64 * 0.41).sin() + 0.02 * n as f64;
            p.observe(u, y);
            assert!(p.free_response(&mut out));
            model.step(u);
            ahead.copy_histories_from(&model).unwrap();
            let smith = ahead.step(u) + residual_filter.step(y - model_delayed.step(u));
            assert!((out[0] - smith).abs() < 1e-9, "n = {n}: {} vs {smith}", out[0]);
        }
    }

    #[test]
    fn bad_models_and_filters_are_refused() {
        let h = Horizon::new(1, 5, 1).unwrap();
        assert!(CarimaPredictor::new(1, 1, 0, &[1.0, -1.2], h).unwrap_err().to_string().contains("stable"));
        assert!(CarimaPredictor::new(1, 1, 0, &[0.0, 1.0], h).is_err());
        assert!(CarimaPredictor::new(1, 0, 0, &[1.0], h).is_err());
        let mut p = CarimaPredictor::new(1, 2, 0, &[2.0, -1.0], h).unwrap();
        assert_eq!(p.t(), &[1.0, -0.5], "T is normalised");
        assert!(p.set_model(&[-0.9, 0.1], &[0.1, 0.0]).is_err(), "another order");
        assert!(p.set_model(&[f64::NAN], &[0.1, 0.0]).is_err());
        let mut out = [0.0; 5];
        assert!(!p.free_response(&mut out), "no model yet");
        p.set_model(&[-0.9], &[0.1, 0.0]).unwrap();
        assert!(!p.free_response(&mut out), "no sample yet");
        p.observe(1.0, 2.0);
        assert!(p.free_response(&mut out));
        // At rest the prediction is the measurement: F_j(1) = T(1), Γ_j acts on zero moves.
        assert!(out.iter().all(|&y| (y - 2.0).abs() < 1e-12), "{out:?}");
    }
}
