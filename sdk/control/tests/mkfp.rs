//! The Riccati solver and the MKFP's steady filter, C' and F_j against scipy/numpy
//! (reference/make_mkfp_reference.py: scipy's Schur-vector DARE, numpy.poly of the closed loop,
//! F_j from the impulse response of C'/(AΔ)).

use multicon_control::mkfp::{Mkfp, MkfpModel, ResidualFilter, innovations_len};
use multicon_control::{Dare, solve_dare};
use nalgebra::DMatrix;

#[allow(dead_code, clippy::approx_constant, clippy::excessive_precision)]
mod reference {
    include!("reference/mkfp_reference_data.rs");
}

/// `|got − want| ≤ tol · max(1, max |want|)` entry by entry.
fn assert_close(name: &str, got: &[f64], want: &[f64], tol: f64) {
    let scale = want.iter().fold(1.0f64, |m, w| m.max(w.abs()));
    let n = got.len().max(want.len());
    for i in 0..n {
        let (g, w) = (got.get(i).copied().unwrap_or(0.0), want.get(i).copied().unwrap_or(0.0));
        assert!((g - w).abs() <= tol * scale, "{name}[{i}]: {g} vs {w}\n got {got:?}\nwant {want:?}");
    }
}

#[test]
fn the_doubling_solution_matches_scipy() {
    assert!(reference::DARE.len() >= 3);
    for case in reference::DARE {
        let (n, m) = (case.n, case.m);
        let x = solve_dare(
            &DMatrix::from_row_slice(n, n, case.a),
            &DMatrix::from_row_slice(n, m, case.b),
            &DMatrix::from_row_slice(n, n, case.q),
            &DMatrix::from_row_slice(m, m, case.r),
        )
        .unwrap_or_else(|e| panic!("{}: {e}", case.name));
        let got: Vec<f64> = (0..n * n).map(|k| x[(k / n, k % n)]).collect();
        // Two backward-stable methods on well-conditioned problems: 1e-9 relative.
        assert_close(case.name, &got, case.x, 1e-9);
    }
}

fn model_of(case: &reference::MkfpCase) -> MkfpModel {
    let n = case.a.len().max(case.b.len());
    let mut model = MkfpModel::new(n, case.delay);
    model.set_a(case.a);
    model.set_b(case.b);
    model.set_xi(case.xi);
    model
}

#[test]
fn the_steady_filter_c_prime_and_f_match_numpy() {
    assert!(reference::MKFP.len() >= 10);
    for case in reference::MKFP {
        let model = model_of(case);
        let big_n = model.states();
        let mut f = Mkfp::new(model.clone(), 3.0);
        let mut dare = Dare::new(big_n);
        f.use_steady_state(&mut dare, case.r1, case.r2).unwrap_or_else(|e| panic!("{}: {e}", case.name));
        // M and P scale with the noise variances (R2 = 15 gives entries near 1): 1e-8 relative.
        assert_close(&format!("{} M", case.name), dare.solution(), case.m, 1e-8);
        assert_close(&format!("{} L", case.name), f.gain(), case.gain, 1e-8);
        assert_close(&format!("{} P", case.name), f.covariance(), case.p, 1e-8);
        let d = case.delay;
        let mut gf = ResidualFilter::new(&model, d + 1).unwrap();
        gf.compute(&model, f.gain(), d).unwrap();
        assert_eq!(gf.c_prime().len(), innovations_len(&model));
        // numpy.poly's coefficients come from eigenvalues: a multiple zero root leaves ~1e-10.
        assert_close(&format!("{} C'", case.name), gf.c_prime(), case.c_prime, 1e-8);
        assert_close(&format!("{} F_d", case.name), gf.numerator(), case.f_d, 1e-8);
        gf.compute(&model, f.gain(), d + 1).unwrap();
        assert_close(&format!("{} F_d+1", case.name), gf.numerator(), case.f_d1, 1e-8);
    }
}
