//! The locus of RAC's augmented zeros against numpy (reference/make_locus_reference.py): the
//! zeros at sample values of λ (numpy.roots) and the stability threshold (scipy's brentq on the
//! largest modulus).

use multicon_control::augmented::ZeroLocus;

#[allow(dead_code, clippy::approx_constant, clippy::excessive_precision)]
mod reference {
    include!("reference/locus_reference.rs");
}

fn grid(&(start, stop, step): &(f64, f64, f64)) -> Vec<f64> {
    let n = ((stop - start) / step).round() as usize;
    (0..=n).map(|i| start + i as f64 * step).collect()
}

#[test]
fn zeros_and_thresholds_agree_with_numpy() {
    for case in reference::LOCUS {
        let locus = ZeroLocus::new(case.a, case.b, case.d, case.k, (case.pn, case.pd), case.qd).unwrap();
        for &(lambda, re, im) in case.zeros {
            let mut zeros = locus.at(lambda).unwrap().zeros.expect("finite zeros");
            zeros.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
            assert_eq!(zeros.len(), re.len(), "{} at λ = {lambda}", case.name);
            for (z, (&r, &i)) in zeros.iter().zip(re.iter().zip(im)) {
                // Both are companion-matrix eigenvalues of polynomials of degree <= 5 with
                // coefficients of order 1; 1e-10 is far below any difference that matters and
                // far above the two libraries' rounding (measured below 1e-14).
                assert!((z.re - r).abs() < 1e-10 && (z.im - i).abs() < 1e-10, "{}: {z} vs {r} {i}", case.name);
            }
        }
        let threshold = locus.threshold(&grid(&case.grid)).unwrap();
        match threshold {
            // Both bracket the same crossing and refine it to ~1e-14; 1e-9 allows for a flat
            // crossing (the largest modulus changes slowly near the circle).
            Some(t) => assert!((t - case.threshold).abs() < 1e-9, "{}: {t} vs numpy {}", case.name, case.threshold),
            None => assert!(case.threshold.is_nan(), "{}: none, numpy {}", case.name, case.threshold),
        }
        eprintln!("{}: threshold {threshold:?}", case.name);
    }
}
