//! `DiscreteTf::poles` / `zeros` against `numpy.roots` of the positive-power
//! polynomials `z^p N(z^-1)` and `z^(p+d) D(z^-1)` (p = max degree), which
//! is the documented convention (delay = poles at the origin).
//!
//! Root order differs between eigenvalue solvers, and sorting by real part
//! is fragile for conjugate pairs or repeated roots at the origin, so both
//! sets are put in the same canonical order — by real part, then imaginary
//! part, with real parts equal to within 1e-9 treated as equal — and compared
//! element-wise to 1e-9·max(1, |r|).

use multicon_control::{Complex, DiscreteTf};

#[allow(dead_code, clippy::approx_constant, clippy::excessive_precision)]
mod reference {
    include!("reference/reference_data.rs");
}

fn canonical(mut r: Vec<Complex<f64>>) -> Vec<Complex<f64>> {
    r.sort_by(|a, b| if (a.re - b.re).abs() <= 1e-9 { a.im.total_cmp(&b.im) } else { a.re.total_cmp(&b.re) });
    r
}

fn assert_roots(name: &str, got: Vec<Complex<f64>>, re: &[f64], im: &[f64]) {
    let want: Vec<Complex<f64>> = re.iter().zip(im).map(|(&a, &b)| Complex::new(a, b)).collect();
    let got = canonical(got);
    let want = canonical(want);
    assert_eq!(got.len(), want.len(), "{name}: {got:?} vs {want:?}");
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).norm() <= 1e-9 * w.norm().max(1.0), "{name}: {g} vs {w}\n got {got:?}\nwant {want:?}");
    }
}

#[test]
fn match_numpy_roots() {
    assert!(reference::ROOTS.len() >= 5);
    for case in reference::ROOTS {
        let g = DiscreteTf::new(case.num, case.den, case.delay, 1.0).unwrap();
        assert_roots(case.name, g.zeros().unwrap(), case.zeros_re, case.zeros_im);
        assert_roots(case.name, g.poles().unwrap(), case.poles_re, case.poles_im);
    }
}

#[test]
fn delay_gives_exact_poles_at_origin() {
    let g = DiscreteTf::new(&[0.0, 0.07, 0.02], &[1.0, -0.9], 5, 8.0).unwrap();
    let p = g.poles().unwrap();
    // p = 2, d = 5: z^7 - 0.9 z^6 -> six exact zeros and 0.9.
    assert_eq!(p.len(), 7);
    assert_eq!(p.iter().filter(|z| **z == Complex::new(0.0, 0.0)).count(), 6);
    assert!(p.iter().any(|z| (z - Complex::new(0.9, 0.0)).norm() < 1e-15));
    // Leading zero numerator coefficient: one finite zero only (-0.02/0.07).
    let z = g.zeros().unwrap();
    assert_eq!(z.len(), 1);
    assert!((z[0].re + 0.02 / 0.07).abs() < 1e-15 && z[0].im == 0.0);
}
