//! The multistep (receding-horizon) control law of MAPC (thesis section 4.4.1) and GPC (Clarke,
//! Mohtadi and Tuffs 1987): the one both controllers run.
//!
//! Over the output horizon j = N1..N2 the predicted output is the free response plus the effect
//! of the next Nu input moves (eq. 4.4.5):
//!
//! ```text
//! ŷ(t+j|t) = y°(t+j|t) + Σ_{m=0}^{Nu-1} s_{j-m} ΔU(t+m),      ΔU(t+m) = U(t+m) - U(t+m-1)
//! ```
//!
//! y° is the free response (the input held at U(t−1) from t on), s_k the model's step-response
//! coefficients (s_k = 0 for k ≤ 0: [`step_response`](crate::step_response)), and after Nu moves
//! the input is held. So G = G'S of eqs. 4.4.7–4.4.9 is the (N2 − N1 + 1) × Nu matrix
//! `G[j − N1][m] = s_{j−m}`. The cost (eqs. 4.4.1, 4.4.10)
//!
//! ```text
//! J = Σ_{j=N1}^{N2} γ_y,j (w(t+j) − ŷ(t+j|t))² + Σ_{m=1}^{Nu} γ_u,m ΔU(t+m−1)²
//! ```
//!
//! has its minimum at `ΔU = (GᵀΓ_y G + Γ_u)⁻¹ GᵀΓ_y (w − y°)` (eq. 4.4.12 with the free response
//! y°, not ŷ, on the right). Only the first move is applied, so only the first row of that
//! matrix, the gain row k, is needed: ΔU(t) = k·(w − y°). The thesis's printing of these equations
//! has several slips (docs/thesis-notes.md, "The multistep controller").
//!
//! The model adapts, so the gain row is recomputed from the step response every sample, in
//! buffers sized at creation: a Cholesky factorisation of the Nu × Nu matrix, one solve.

use crate::error::{ControlError, check_finite};

/// The horizons of the cost: outputs y(t+N1)..y(t+N2), Nu input moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Horizon {
    /// First predicted output in the cost, N1 ≥ 1.
    pub n1: usize,
    /// Last predicted output in the cost, N2 ≥ N1.
    pub n2: usize,
    /// Number of input moves, 1 ≤ Nu ≤ N2 (a move at t + N2 or later reaches no output in the
    /// cost).
    pub nu: usize,
}

impl Horizon {
    /// Check `1 ≤ n1 ≤ n2` and `1 ≤ nu ≤ n2`.
    pub fn new(n1: usize, n2: usize, nu: usize) -> Result<Horizon, ControlError> {
        let invalid = |name, value: usize, reason| ControlError::InvalidParameter { name, value: value as f64, reason };
        if n1 < 1 {
            return Err(invalid("n1", n1, "the first point of the output horizon must be at least 1"));
        }
        if n2 < n1 {
            return Err(invalid("n2", n2, "the last point of the output horizon must be at least n1"));
        }
        if nu < 1 || nu > n2 {
            return Err(invalid("nu", nu, "the control horizon must satisfy 1 <= nu <= n2"));
        }
        Ok(Horizon { n1, n2, nu })
    }

    /// Number of predicted outputs in the cost, N2 − N1 + 1 (the length of y°, w and the gain
    /// row).
    pub fn outputs(&self) -> usize {
        self.n2 - self.n1 + 1
    }
}

/// Check weights given as one value for every point or one per point: `values` of length 1 or
/// `len`, finite, ≥ 0.
fn check_weights(what: &'static str, values: &[f64], len: usize) -> Result<(), ControlError> {
    check_finite(what, values)?;
    if let Some(index) = values.iter().position(|&g| g < 0.0) {
        return Err(ControlError::InvalidParameter {
            name: what,
            value: values[index],
            reason: "weights must be >= 0",
        });
    }
    if values.len() != 1 && values.len() != len {
        return Err(ControlError::InvalidParameter {
            name: what,
            value: values.len() as f64,
            reason: "give one weight for every point, or one per point of its horizon",
        });
    }
    Ok(())
}

/// `values` (checked by [`check_weights`]) written out one per point.
fn expand_weights(values: &[f64], out: &mut [f64]) {
    if values.len() == 1 {
        out.fill(values[0]);
    } else {
        out.copy_from_slice(values);
    }
}

/// The receding-horizon law: the gain row from the step response, and the moves it gives.
/// Allocates only in [`new`](Self::new).
#[derive(Debug, Clone)]
pub struct MultistepLaw {
    horizon: Horizon,
    /// γ_y,j for j = N1..N2.
    gamma_y: Vec<f64>,
    /// γ_u,m for m = 1..Nu.
    gamma_u: Vec<f64>,
    /// G, row-major: `g[r * nu + m] = s_{N1 + r − m}`.
    g: Vec<f64>,
    /// GᵀΓ_y G + Γ_u, then (lower triangle, row-major) its Cholesky factor.
    h: Vec<f64>,
    /// First column of (GᵀΓ_y G + Γ_u)⁻¹ (also its first row: the matrix is symmetric).
    first: Vec<f64>,
    /// The gain row: first row of (GᵀΓ_y G + Γ_u)⁻¹ GᵀΓ_y.
    gain: Vec<f64>,
    /// Gᵀ Γ_y (w − y°) and then the plan, for [`plan`](Self::plan).
    rhs: Vec<f64>,
    /// False until a step response has been given.
    ready: bool,
}

impl MultistepLaw {
    /// A law for `horizon` with weights `gamma_y` (1 or N2 − N1 + 1 values, ≥ 0, not all 0) and
    /// `gamma_u` (1 or Nu values, ≥ 0).
    pub fn new(horizon: Horizon, gamma_y: &[f64], gamma_u: &[f64]) -> Result<MultistepLaw, ControlError> {
        let (ny, nu) = (horizon.outputs(), horizon.nu);
        let mut law = MultistepLaw {
            horizon,
            gamma_y: vec![0.0; ny],
            gamma_u: vec![0.0; nu],
            g: vec![0.0; ny * nu],
            h: vec![0.0; nu * nu],
            first: vec![0.0; nu],
            gain: vec![0.0; ny],
            rhs: vec![0.0; nu],
            ready: false,
        };
        law.set_weights(gamma_y, gamma_u)?;
        Ok(law)
    }

    /// The horizons the law was created for.
    pub fn horizon(&self) -> Horizon {
        self.horizon
    }

    /// Change the weights (same lengths as accepted by [`new`](Self::new)); the gain row is
    /// recomputed at the next [`update`](Self::update). On error nothing changes.
    pub fn set_weights(&mut self, gamma_y: &[f64], gamma_u: &[f64]) -> Result<(), ControlError> {
        check_weights("gamma_y", gamma_y, self.horizon.outputs())?;
        check_weights("gamma_u", gamma_u, self.horizon.nu)?;
        if gamma_y.iter().all(|&g| g == 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "gamma_y",
                value: 0.0,
                reason: "at least one output weight must be > 0",
            });
        }
        expand_weights(gamma_y, &mut self.gamma_y);
        expand_weights(gamma_u, &mut self.gamma_u);
        self.ready = false;
        Ok(())
    }

    /// Recompute G and the gain row from the step response `step` = s_1..s_n (n ≥ N2; the model
    /// changed). Does not allocate.
    ///
    /// Errors: `step` too short or not finite; the step response zero over the whole horizon
    /// (the model's delay reaches N2: [`ControlError::NoInputEffect`]); with Γ_u = 0, a move that
    /// changes nothing the earlier moves cannot ([`ControlError::IndistinctMoves`]). On error the
    /// law is not ready: [`increment`](Self::increment) returns `None` until an update succeeds.
    pub fn update(&mut self, step: &[f64]) -> Result<(), ControlError> {
        self.ready = false;
        let Horizon { n1, n2, nu } = self.horizon;
        if step.len() < n2 {
            return Err(ControlError::InvalidParameter {
                name: "step",
                value: step.len() as f64,
                reason: "the step response must reach the end of the output horizon (n2 coefficients)",
            });
        }
        check_finite("step", &step[..n2])?;
        let s = |k: usize| if k == 0 { 0.0 } else { step[k - 1] };
        for r in 0..self.horizon.outputs() {
            for m in 0..nu {
                let j = n1 + r;
                self.g[r * nu + m] = if j > m { s(j - m) } else { 0.0 };
            }
        }
        if self.g.iter().step_by(nu).all(|&x| x == 0.0) {
            return Err(ControlError::NoInputEffect { n1, n2 });
        }
        // H = GᵀΓ_y G + Γ_u (only the lower triangle is needed).
        for p in 0..nu {
            for q in 0..=p {
                let mut acc = 0.0;
                for (r, &gy) in self.gamma_y.iter().enumerate() {
                    acc += self.g[r * nu + p] * gy * self.g[r * nu + q];
                }
                if p == q {
                    acc += self.gamma_u[p];
                }
                self.h[p * nu + q] = acc;
            }
        }
        cholesky_in_place(&mut self.h, nu).map_err(|index| ControlError::IndistinctMoves { index: index + 1, nu })?;
        // first = H⁻¹ e1; gain_r = γ_y,r Σ_m first_m G[r][m].
        self.first.iter_mut().for_each(|x| *x = 0.0);
        self.first[0] = 1.0;
        cholesky_solve(&self.h, nu, &mut self.first);
        for (r, k) in self.gain.iter_mut().enumerate() {
            let row = &self.g[r * nu..(r + 1) * nu];
            *k = self.gamma_y[r] * row.iter().zip(&self.first).map(|(g, f)| g * f).sum::<f64>();
        }
        self.ready = true;
        Ok(())
    }

    /// The gain row k (N2 − N1 + 1 values): ΔU(t) = k·(w − y°). Zero before the first successful
    /// [`update`](Self::update).
    pub fn gain(&self) -> &[f64] {
        &self.gain
    }

    /// G, row-major (N2 − N1 + 1 rows, Nu columns), as the last update built it.
    pub fn dynamic_matrix(&self) -> &[f64] {
        &self.g
    }

    /// The first move ΔU(t) = k·(w − y°) for the setpoint trajectory `w` and free response
    /// `y_free` (both N2 − N1 + 1 values, j = N1..N2); `None` if the last update failed.
    pub fn increment(&self, w: &[f64], y_free: &[f64]) -> Option<f64> {
        self.ready.then(|| self.gain.iter().zip(w.iter().zip(y_free)).map(|(k, (w, y))| k * (w - y)).sum())
    }

    /// The whole optimal plan ΔU(t)..ΔU(t+Nu−1) into `moves` (Nu values); its first entry is
    /// [`increment`](Self::increment)'s. Returns false (moves untouched) if the last update failed.
    pub fn plan(&mut self, w: &[f64], y_free: &[f64], moves: &mut [f64]) -> bool {
        if !self.ready {
            return false;
        }
        let nu = self.horizon.nu;
        for m in 0..nu {
            self.rhs[m] =
                (0..self.horizon.outputs()).map(|r| self.g[r * nu + m] * self.gamma_y[r] * (w[r] - y_free[r])).sum();
        }
        cholesky_solve(&self.h, nu, &mut self.rhs);
        moves.copy_from_slice(&self.rhs);
        true
    }

    /// The output trajectory the plan predicts, y° + G·moves, into `out` (N2 − N1 + 1 values).
    pub fn predicted(&self, y_free: &[f64], moves: &[f64], out: &mut [f64]) {
        let nu = self.horizon.nu;
        for (r, o) in out.iter_mut().enumerate() {
            *o = y_free[r] + self.g[r * nu..(r + 1) * nu].iter().zip(moves).map(|(g, m)| g * m).sum::<f64>();
        }
    }
}

/// Cholesky factorisation H = L Lᵀ of the symmetric n × n matrix in `h` (row-major, lower
/// triangle read), L written over that triangle. `Err(i)` when pivot i is not positive beyond
/// rounding (relative to the largest diagonal entry): the matrix is singular there.
fn cholesky_in_place(h: &mut [f64], n: usize) -> Result<(), usize> {
    let scale = (0..n).map(|i| h[i * n + i]).fold(0.0f64, f64::max);
    // Rounding in GᵀG leaves a singular matrix's pivot at about ε times its scale.
    let tol = scale * 1e-12;
    for i in 0..n {
        for j in 0..=i {
            let mut acc = h[i * n + j];
            for k in 0..j {
                acc -= h[i * n + k] * h[j * n + k];
            }
            if i == j {
                // NaN fails too.
                if acc.partial_cmp(&tol) != Some(std::cmp::Ordering::Greater) {
                    return Err(i);
                }
                h[i * n + i] = acc.sqrt();
            } else {
                h[i * n + j] = acc / h[j * n + j];
            }
        }
    }
    Ok(())
}

/// Solve L Lᵀ x = b in place, L from [`cholesky_in_place`].
fn cholesky_solve(l: &[f64], n: usize, x: &mut [f64]) {
    for i in 0..n {
        let mut acc = x[i];
        for k in 0..i {
            acc -= l[i * n + k] * x[k];
        }
        x[i] = acc / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut acc = x[i];
        for k in i + 1..n {
            acc -= l[k * n + i] * x[k];
        }
        x[i] = acc / l[i * n + i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::step_response;
    use nalgebra::{DMatrix, DVector};

    /// The minimiser of the cost by another route: least squares on the stacked system
    /// [√Γ_y G; √Γ_u I] ΔU ≈ [√Γ_y (w − y°); 0], solved by nalgebra's QR, with G built here from
    /// its definition (y(t+j) after moves ΔU(t+m) held: Σ_m s_{j−m} ΔU(t+m)).
    fn least_squares(step: &[f64], h: Horizon, gy: &[f64], gu: &[f64], w: &[f64], y_free: &[f64]) -> Vec<f64> {
        let ny = h.outputs();
        let mut a = DMatrix::<f64>::zeros(ny + h.nu, h.nu);
        let mut rhs = DVector::<f64>::zeros(ny + h.nu);
        for r in 0..ny {
            let j = h.n1 + r;
            for m in 0..h.nu {
                // The response at t + j to a unit move at t + m: the step response j − m later.
                let s = if j > m { step[j - m - 1] } else { 0.0 };
                a[(r, m)] = gy[r].sqrt() * s;
            }
            rhs[r] = gy[r].sqrt() * (w[r] - y_free[r]);
        }
        for m in 0..h.nu {
            a[(ny + m, m)] = gu[m].sqrt();
        }
        let qr = a.qr();
        let (q, r) = (qr.q(), qr.r());
        let x = r.solve_upper_triangular(&(q.transpose() * rhs)).expect("full rank");
        x.iter().copied().collect()
    }

    fn cost(step: &[f64], h: Horizon, gy: &[f64], gu: &[f64], w: &[f64], y_free: &[f64], moves: &[f64]) -> f64 {
        let mut j_cost = 0.0;
        for r in 0..h.outputs() {
            let j = h.n1 + r;
            let y: f64 = y_free[r] + (0..h.nu).filter(|&m| j > m).map(|m| step[j - m - 1] * moves[m]).sum::<f64>();
            j_cost += gy[r] * (w[r] - y).powi(2);
        }
        j_cost + moves.iter().zip(gu).map(|(m, g)| g * m * m).sum::<f64>()
    }

    fn model_step(n: usize) -> Vec<f64> {
        // Second order with a zero and one sample of delay beyond the hold.
        let mut s = vec![0.0; n];
        step_response(&[-1.3, 0.42], &[0.2, 0.1], 1, &mut s);
        s
    }

    #[test]
    fn the_law_minimises_the_cost_it_states() {
        let cases: &[(Horizon, &[f64], &[f64])] = &[
            (Horizon::new(1, 10, 1).unwrap(), &[1.0], &[0.0]),
            (Horizon::new(1, 10, 3).unwrap(), &[1.0], &[0.5]),
            (Horizon::new(3, 12, 2).unwrap(), &[0.5, 1.0, 1.5, 2.0, 1.0, 1.0, 2.0, 0.5, 1.0, 3.0], &[0.1, 0.7]),
            (Horizon::new(2, 8, 4).unwrap(), &[1.0], &[0.2, 0.0, 0.3, 1.0]),
        ];
        for &(h, gy, gu) in cases {
            let step = model_step(h.n2);
            let ny = h.outputs();
            let w: Vec<f64> = (0..ny).map(|r| 1.0 + 0.1 * r as f64).collect();
            let y_free: Vec<f64> = (0..ny).map(|r| 0.3 * (r as f64 * 0.7).sin()).collect();
            let mut law = MultistepLaw::new(h, gy, gu).unwrap();
            law.update(&step).unwrap();
            let mut moves = vec![0.0; h.nu];
            assert!(law.plan(&w, &y_free, &mut moves));
            let gy_full: Vec<f64> = if gy.len() == 1 { vec![gy[0]; ny] } else { gy.to_vec() };
            let gu_full: Vec<f64> = if gu.len() == 1 { vec![gu[0]; h.nu] } else { gu.to_vec() };
            let reference = least_squares(&step, h, &gy_full, &gu_full, &w, &y_free);
            // Both solve a system whose condition number is below 1e4 here: agreement to 1e-10
            // of moves of order 1 leaves room for the normal equations' squared condition number.
            for (m, (x, r)) in moves.iter().zip(&reference).enumerate() {
                assert!((x - r).abs() < 1e-10 * r.abs().max(1.0), "{h:?}: move {m}: {x} vs QR {r}");
            }
            let first = law.increment(&w, &y_free).unwrap();
            assert!((first - reference[0]).abs() < 1e-10 * reference[0].abs().max(1.0));
            // And it is a minimum: any nudge of a move raises the cost.
            let j0 = cost(&step, h, &gy_full, &gu_full, &w, &y_free, &moves);
            for m in 0..h.nu {
                for delta in [-1e-4, 1e-4] {
                    let mut nudged = moves.clone();
                    nudged[m] += delta;
                    assert!(cost(&step, h, &gy_full, &gu_full, &w, &y_free, &nudged) > j0);
                }
            }
            let mut y_plan = vec![0.0; ny];
            law.predicted(&y_free, &moves, &mut y_plan);
            let r = ny - 1;
            let direct: f64 =
                y_free[r] + (0..h.nu).filter(|&m| h.n2 > m).map(|m| step[h.n2 - m - 1] * moves[m]).sum::<f64>();
            assert!((y_plan[r] - direct).abs() < 1e-12);
        }
    }

    #[test]
    fn with_one_move_and_no_move_weight_it_is_the_mean_level_law() {
        // Nu = 1, Γ_u = 0, Γ_y = 1: ΔU = Σ s_j e_j / Σ s_j², e = w − y°.
        let h = Horizon::new(1, 10, 1).unwrap();
        let step = model_step(10);
        let mut law = MultistepLaw::new(h, &[1.0], &[0.0]).unwrap();
        law.update(&step).unwrap();
        let s2: f64 = step.iter().map(|s| s * s).sum();
        for (k, s) in law.gain().iter().zip(&step) {
            assert!((k - s / s2).abs() < 1e-15);
        }
    }

    #[test]
    fn a_horizon_the_input_does_not_reach_is_refused_with_the_reason() {
        // Delay 4 beyond the hold: U(t) reaches y(t+5) first, s_1..s_4 = 0, so N2 = 4 sees nothing.
        let mut s = vec![0.0; 5];
        step_response(&[-0.9], &[0.1], 4, &mut s);
        assert!(s[..4].iter().all(|&x| x == 0.0) && s[4] > 0.0);
        let mut law = MultistepLaw::new(Horizon::new(1, 4, 1).unwrap(), &[1.0], &[0.0]).unwrap();
        let err = law.update(&s).unwrap_err();
        assert_eq!(err, ControlError::NoInputEffect { n1: 1, n2: 4 });
        assert!(err.to_string().contains("N2 must exceed"), "{err}");
        assert_eq!(law.increment(&[1.0; 4], &[0.0; 4]), None);
        // One more point and it does.
        let mut law = MultistepLaw::new(Horizon::new(1, 5, 1).unwrap(), &[1.0], &[0.0]).unwrap();
        law.update(&s).unwrap();
        assert!((law.increment(&[1.0; 5], &[0.0; 5]).unwrap() - 1.0 / s[4]).abs() < 1e-12);
    }

    #[test]
    fn moves_that_reach_no_output_need_a_move_weight() {
        // Delay 6 and N2 = 7: U(t) reaches y(t+7), the last output in the cost, and the moves at
        // t+1, t+2 reach none; their columns of G are zero.
        let mut s = vec![0.0; 7];
        step_response(&[-0.9], &[0.1], 6, &mut s);
        let h = Horizon::new(1, 7, 3).unwrap();
        let mut law = MultistepLaw::new(h, &[1.0], &[0.0]).unwrap();
        assert_eq!(law.update(&s).unwrap_err(), ControlError::IndistinctMoves { index: 2, nu: 3 });
        // A move weight makes the problem well posed; the idle moves come out zero.
        law.set_weights(&[1.0], &[0.0, 0.1, 0.1]).unwrap();
        law.update(&s).unwrap();
        let mut moves = [0.0; 3];
        assert!(law.plan(&[1.0; 7], &[0.0; 7], &mut moves));
        assert!(moves[0] > 0.0 && moves[1] == 0.0 && moves[2] == 0.0, "{moves:?}");
    }

    #[test]
    fn bad_horizons_and_weights_are_refused() {
        assert!(Horizon::new(0, 10, 1).is_err());
        assert!(Horizon::new(5, 4, 1).is_err());
        assert!(Horizon::new(1, 4, 5).is_err());
        assert!(Horizon::new(1, 4, 0).is_err());
        let h = Horizon::new(1, 4, 2).unwrap();
        assert!(MultistepLaw::new(h, &[1.0, 1.0], &[0.0]).is_err(), "2 weights for 4 outputs");
        assert!(MultistepLaw::new(h, &[1.0], &[0.0, 0.0, 0.0]).is_err(), "3 weights for 2 moves");
        assert!(MultistepLaw::new(h, &[-1.0], &[0.0]).is_err());
        assert!(MultistepLaw::new(h, &[0.0], &[1.0]).is_err(), "no output weighted");
        assert!(MultistepLaw::new(h, &[f64::NAN], &[0.0]).is_err());
        let mut law = MultistepLaw::new(h, &[1.0], &[0.5]).unwrap();
        assert!(law.set_weights(&[1.0], &[-0.5]).is_err());
        assert_eq!(law.gamma_u, [0.5, 0.5], "a refused change leaves the weights as they were");
        assert!(law.update(&[0.1, 0.2]).is_err(), "a step response shorter than N2");
        assert!(law.update(&[0.1, f64::NAN, 0.3, 0.4]).is_err());
    }
}
