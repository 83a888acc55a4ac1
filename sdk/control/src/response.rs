//! Step responses of the adaptive ACTs' process model (docs/adaptive.md):
//! `A(z^-1) y(t) = z^-d B(z^-1) u(t)` with u(t) = U(t−1), i.e. `y = z^-(d+1) B/A U`.
//!
//! Every multistep controller needs the coefficients s_j of the response of y(t+j) to a unit
//! step of the controller's output starting at U(t): they fill the dynamic matrix G of eq. 4.4.7
//! (`G[j][m] = s_{j-m}`), and they are the "effect of U(t−1)" term of eq. 4.4.4 when the input
//! is held. MAPC (from the Kalman filter's model) and GPC (from the CARIMA model) compute them
//! here, so the two controllers agree on them exactly.

/// `out[j-1] = s_j`, j = 1..=out.len(): y(t+j) after U steps from 0 to 1 at t (y at rest before),
/// for the model `y = z^-(d+1) B/A U`, `a = [a1..a_na]`, `b = [b1..b_nb]`, `delay = d`.
/// Does not allocate.
pub fn step_response(a: &[f64], b: &[f64], delay: usize, out: &mut [f64]) {
    // s_j = Σ_i b[i]·U(t + j - d - 1 - i) - Σ_i a[i]·s_{j-1-i} (0-based i), where U(t + m) = 1
    // for m >= 0 and 0 before, so b[i] counts once j > d + i; s_j = 0 for j <= 0.
    for j in 1..=out.len() {
        let mut acc = 0.0;
        for (i, &bi) in b.iter().enumerate() {
            if j > delay + i {
                acc += bi;
            }
        }
        for (i, &ai) in a.iter().enumerate() {
            let lag = i + 1;
            if j > lag {
                acc -= ai * out[j - lag - 1];
            }
        }
        out[j - 1] = acc;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DiscreteTf;

    #[test]
    fn a_first_order_model_with_dead_time_rises_after_the_hold_and_the_delay() {
        // Thermocouple 1 at 8 s: a = e^{-8/70}, b = 0.76 (1 - a), d = 1.
        let a1 = (-8.0f64 / 70.0).exp();
        let b1 = 0.76 * (1.0 - a1);
        let mut s = [0.0; 6];
        step_response(&[-a1], &[b1], 1, &mut s);
        assert_eq!(s[0], 0.0, "the hold: U(t) reaches y no sooner than t + 1, and d = 1 more");
        for (j, &sj) in s.iter().enumerate().skip(1) {
            // Continuous FOPDT 0.76 (1 - e^{-(t - 8)/70}) sampled: at t = (j+1)·8 - 8 - 8 after the step.
            let expected = 0.76 * (1.0 - a1.powi(j as i32));
            assert!((sj - expected).abs() < 1e-15, "s_{} = {sj}, expected {expected}", j + 1);
        }
    }

    #[test]
    fn the_step_response_is_the_simulated_response_of_the_model_transfer_function() {
        // A second-order model with a zero, d = 2: simulate z^-(d+1) B/A with the filter.
        let (a, b) = ([-1.2, 0.35], [0.4, 0.25, -0.1]);
        let d = 2;
        let mut s = [0.0; 15];
        step_response(&a, &b, d, &mut s);
        let num = [vec![0.0; d + 1], b.to_vec()].concat();
        let den = [vec![1.0], a.to_vec()].concat();
        let mut f = DiscreteTf::new(&num, &den, 0, 1.0).unwrap().to_filter();
        f.step(1.0); // y(t) with U(t) = 1: still 0
        for (j, &sj) in s.iter().enumerate() {
            let y = f.step(1.0);
            assert!((y - sj).abs() < 1e-13, "j = {}: simulated {y}, step_response {sj}", j + 1);
        }
    }
}
