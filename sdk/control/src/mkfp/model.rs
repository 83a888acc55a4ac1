//! The state-space model of eqs. 4.2.14–4.2.15, kept as its few non-trivial numbers.
//!
//! State X = [x0, x1 … xn, x_{n+1} … x_{n+d̂}], N = n + d̂ + 1 (0-based indices below):
//!
//! ```text
//! x0'      = x0                                                  the integrating disturbance
//! x_i'     = ξ_i x0 + x_{i−1} − a_{n+1−i} x_n + b_{n+1−i} u + c_{n+1−i} v     i = 1..n (x_{i−1} from i = 2)
//! x_s'     = x_{s−1}                                             s = n+1 .. n+d̂ (the delay chain)
//! y        = x_{n+d̂} + η2
//! ```
//!
//! i.e. Φ is the identity in row 0, the observable canonical form of A (sub-diagonal ones, −a in
//! column n) with ξ in column 0, then a shift; Λ = [0, b_n … b_1, 0 …] (and the measured
//! disturbance's column c the same way); Ξ = e0; H = e_{N−1}. Forward substitution gives
//! `A x_n = z^-1 (B u + C_v v) + C x0` with C = ξ_n z^-1 + … + ξ_1 z^-n, so
//! `y = z^-d̂ (B u + C_v v)/A + z^-(d̂+1) C/(A Δ) η1 + η2` (eq. 4.2.16, with u(t) = U(t−1)).
//!
//! Every product with Φ touches O(1) numbers per row, so Φ x costs O(N) and Φ U O(N²): the
//! sparseness Walgama's "speed-up" MKFP exploits (section 4.5.2); the factored covariance update
//! (`ud.rs`) is O(N³) for its Gram–Schmidt.

/// The MKFP model of order n (`a`, `b`, the feedforward column `c` and ξ each hold n numbers,
/// zero-padded) and delay d̂.
#[derive(Debug, Clone, PartialEq)]
pub struct MkfpModel {
    n: usize,
    delay: usize,
    /// a_1 … a_n of A = 1 + a_1 z^-1 + … .
    a: Vec<f64>,
    /// b_1 … b_n of B = b_1 + b_2 z^-1 + … .
    b: Vec<f64>,
    /// The measured disturbance's polynomial, already shifted by its extra delay.
    c: Vec<f64>,
    /// ξ_1 … ξ_n.
    xi: Vec<f64>,
}

impl MkfpModel {
    /// A model of order `n` ≥ 1 and delay `delay`, with A = 1, B = 0, no feedforward and the
    /// default noise vector ξ = e_n ([`MkfpModel::default_xi`]).
    pub fn new(n: usize, delay: usize) -> MkfpModel {
        assert!(n >= 1, "the MKFP model order must be at least 1");
        let mut model = MkfpModel { n, delay, a: vec![0.0; n], b: vec![0.0; n], c: vec![0.0; n], xi: vec![0.0; n] };
        model.xi[n - 1] = 1.0;
        model
    }

    /// The default ξ = [0 … 0 1] (ξ_n = 1): C(z^-1) = z^-1, so the disturbance is
    /// z^-(d̂+1) η1/(A Δ), GPC's CARIMA noise model 1/(AΔ) (section 4.1's equivalence), and for
    /// n = 1 the ξ1 = 1 of the thesis's example (eq. 4.2.36).
    pub fn default_xi(n: usize) -> Vec<f64> {
        let mut xi = vec![0.0; n];
        xi[n - 1] = 1.0;
        xi
    }

    /// Model order n.
    pub fn order(&self) -> usize {
        self.n
    }

    /// Model delay d̂ in samples.
    pub fn delay(&self) -> usize {
        self.delay
    }

    /// Number of states N = n + d̂ + 1.
    pub fn states(&self) -> usize {
        self.n + self.delay + 1
    }

    /// Index of the measured state x_{n+d̂} (H = e_last).
    pub fn output_state(&self) -> usize {
        self.n + self.delay
    }

    /// a_1 … a_n (zero-padded).
    pub fn a(&self) -> &[f64] {
        &self.a
    }

    /// b_1 … b_n (zero-padded).
    pub fn b(&self) -> &[f64] {
        &self.b
    }

    /// The measured disturbance's column, shifted by its extra delay (zero-padded).
    pub fn c(&self) -> &[f64] {
        &self.c
    }

    /// ξ_1 … ξ_n.
    pub fn xi(&self) -> &[f64] {
        &self.xi
    }

    /// Set A's coefficients a_1 … (at most n; the rest are zero: the lower order for A than
    /// for B of section 4.5.2).
    pub fn set_a(&mut self, a: &[f64]) {
        assert!(a.len() <= self.n, "{} coefficients of A for a model of order {}", a.len(), self.n);
        self.a.fill(0.0);
        self.a[..a.len()].copy_from_slice(a);
    }

    /// Set B's coefficients b_1 … (at most n).
    pub fn set_b(&mut self, b: &[f64]) {
        assert!(b.len() <= self.n, "{} coefficients of B for a model of order {}", b.len(), self.n);
        self.b.fill(0.0);
        self.b[..b.len()].copy_from_slice(b);
    }

    /// Set the measured disturbance's polynomial c_1 … delayed by `shift` more samples than u
    /// (its delay minus d̂): `shift + c.len()` must not exceed n.
    pub fn set_c(&mut self, c: &[f64], shift: usize) {
        assert!(shift + c.len() <= self.n, "feedforward column of {} + {shift} for order {}", c.len(), self.n);
        self.c.fill(0.0);
        self.c[shift..shift + c.len()].copy_from_slice(c);
    }

    /// Set ξ (n numbers).
    pub fn set_xi(&mut self, xi: &[f64]) {
        self.xi.copy_from_slice(xi);
    }

    /// `out = Φ x` (no input): O(N).
    pub fn phi_mul(&self, x: &[f64], out: &mut [f64]) {
        let n = self.n;
        let (x0, xn) = (x[0], x[n]);
        out[0] = x0;
        for i in 1..=n {
            let prev = if i >= 2 { x[i - 1] } else { 0.0 };
            out[i] = self.xi[i - 1] * x0 + prev - self.a[n - i] * xn;
        }
        out[n + 1..self.states()].copy_from_slice(&x[n..self.states() - 1]);
    }

    /// `x ← Φ x + Λ_u u + Λ_v v`, in place: one time update of a state. O(N).
    pub fn advance(&self, x: &mut [f64], u: f64, v: f64) {
        let n = self.n;
        let (x0, xn) = (x[0], x[n]);
        x.copy_within(n..self.states() - 1, n + 1);
        // From the bottom of the companion block up, so x_{i−1} is still the old value.
        for i in (1..=n).rev() {
            let prev = if i >= 2 { x[i - 1] } else { 0.0 };
            let k = n - i;
            x[i] = self.xi[i - 1] * x0 + prev - self.a[k] * xn + self.b[k] * u + self.c[k] * v;
        }
    }

    /// Φ as a dense row-major `N × N` matrix (for the Riccati solver and the dense reference).
    pub fn dense_phi(&self, out: &mut [f64]) {
        let (n, big_n) = (self.n, self.states());
        out[..big_n * big_n].fill(0.0);
        out[0] = 1.0;
        for i in 1..=n {
            out[i * big_n] = self.xi[i - 1];
            if i >= 2 {
                out[i * big_n + i - 1] = 1.0;
            }
            out[i * big_n + n] -= self.a[n - i];
        }
        for s in n + 1..big_n {
            out[s * big_n + s - 1] = 1.0;
        }
    }

    /// Λ's columns for u and v as dense vectors of length N.
    pub fn dense_inputs(&self, lambda_u: &mut [f64], lambda_v: &mut [f64]) {
        lambda_u.fill(0.0);
        lambda_v.fill(0.0);
        for i in 1..=self.n {
            lambda_u[i] = self.b[self.n - i];
            lambda_v[i] = self.c[self.n - i];
        }
    }

    /// The state at rest with constant inputs u, v and output y: the companion block in the
    /// steady state of its recursion, the delay chain at y, and x0 the disturbance level that
    /// makes the model's output y, `(A(1) y − B(1) u − C_v(1) v)/Σξ`. `None` when Σξ = 0 (x0
    /// does not reach the output).
    pub fn rest_state(&self, u: f64, v: f64, y: f64, x: &mut [f64]) -> Option<()> {
        let n = self.n;
        let xi_sum: f64 = self.xi.iter().sum();
        if xi_sum == 0.0 {
            return None;
        }
        let a1 = 1.0 + self.a.iter().sum::<f64>();
        let (b1, c1): (f64, f64) = (self.b.iter().sum(), self.c.iter().sum());
        let x0 = (a1 * y - b1 * u - c1 * v) / xi_sum;
        x[0] = x0;
        let mut prev = 0.0;
        for i in 1..=n {
            let k = n - i;
            prev += self.xi[i - 1] * x0 - self.a[k] * y + self.b[k] * u + self.c[k] * v;
            x[i] = prev;
        }
        // Rounding aside, the recursion ends at y; set it exactly.
        x[n] = y;
        x[n + 1..self.states()].fill(y);
        Some(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg;

    fn model() -> MkfpModel {
        let mut m = MkfpModel::new(3, 2);
        m.set_a(&[-1.2, 0.35]);
        m.set_b(&[0.4, 0.25, -0.1]);
        m.set_c(&[0.3], 1);
        m.set_xi(&[0.2, -0.5, 1.0]);
        m
    }

    #[test]
    fn the_dense_matrices_are_the_thesis_layout() {
        // n = 1, d̂ = 2: Φ = [[1,0,0,0],[ξ1,-a1,0,0],[0,1,0,0],[0,0,1,0]] (eq. 4.2.36's form).
        let mut m = MkfpModel::new(1, 2);
        m.set_a(&[-0.9]);
        m.set_b(&[0.2]);
        let mut phi = [0.0; 16];
        m.dense_phi(&mut phi);
        #[rustfmt::skip]
        let expected = [
            1.0, 0.0, 0.0, 0.0,
            1.0, 0.9, 0.0, 0.0,
            0.0, 1.0, 0.0, 0.0,
            0.0, 0.0, 1.0, 0.0,
        ];
        assert_eq!(phi, expected);
        let (mut lu, mut lv) = ([0.0; 4], [0.0; 4]);
        m.dense_inputs(&mut lu, &mut lv);
        assert_eq!(lu, [0.0, 0.2, 0.0, 0.0]);
    }

    #[test]
    fn the_structured_products_equal_the_dense_ones() {
        let m = model();
        let n = m.states();
        let mut phi = vec![0.0; n * n];
        m.dense_phi(&mut phi);
        let (mut lu, mut lv) = (vec![0.0; n], vec![0.0; n]);
        m.dense_inputs(&mut lu, &mut lv);
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin() + 0.1).collect();
        let mut dense = vec![0.0; n];
        linalg::mul(&phi, &x, &mut dense, n, n, 1);
        let mut structured = vec![0.0; n];
        m.phi_mul(&x, &mut structured);
        let mut advanced = x.clone();
        m.advance(&mut advanced, 1.5, -0.5);
        for i in 0..n {
            assert!((dense[i] - structured[i]).abs() < 1e-15, "Φx[{i}]");
            let with_inputs = dense[i] + lu[i] * 1.5 - lv[i] * 0.5;
            assert!((with_inputs - advanced[i]).abs() < 1e-15, "advance[{i}]");
        }
    }

    #[test]
    fn the_rest_state_is_a_fixed_point_with_the_given_output() {
        let m = model();
        let n = m.states();
        let mut x = vec![0.0; n];
        m.rest_state(2.0, 1.0, 5.0, &mut x).unwrap();
        let mut next = x.clone();
        m.advance(&mut next, 2.0, 1.0);
        for i in 0..n {
            assert!((next[i] - x[i]).abs() < 1e-13, "x[{i}]: {} -> {}", x[i], next[i]);
        }
        assert_eq!(x[m.output_state()], 5.0);
        let mut zero_xi = m.clone();
        zero_xi.set_xi(&[1.0, -1.0, 0.0]);
        assert!(zero_xi.rest_state(0.0, 0.0, 1.0, &mut x).is_none());
    }
}
