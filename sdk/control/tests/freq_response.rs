//! `DiscreteTf::freq_response` against python-control `frequency_response`
//! (reference data from reference/make_reference.py), plus analytic checks of
//! the thesis residual filter `G_f = (1-kf)/(1 - kf z^-1)` (eq. 2.3.1).
//!
//! Phase comparison: python-control returns the principal-value phase of
//! the whole response (the delay folded into the denominator as z^d), so
//! the raw reference is compared modulo 360°. The stored unwrapped
//! reference is `numpy.unwrap` of that, shifted by a multiple of 360° so the
//! first point lies in (-180°, 180°] — the same convention as
//! `freq_response` — and is compared directly. The reference grid (301
//! log-spaced points over 3 decades up to Nyquist) is dense enough that the
//! phase moves far less than 180° between points, so both unwrappings are
//! unambiguous and must agree.

use multicon_control::{DiscreteTf, log_frequency_grid};

#[allow(dead_code, clippy::approx_constant, clippy::excessive_precision)]
mod reference {
    include!("reference/reference_data.rs");
}

#[test]
fn matches_python_control() {
    assert!(reference::FREQ.len() >= 5);
    for case in reference::FREQ {
        let g = DiscreteTf::new(case.num, case.den, case.delay, case.ts).unwrap();
        let fr = g.freq_response(case.omega);
        assert_eq!(fr.len(), case.omega.len());
        for (i, p) in fr.iter().enumerate() {
            let name = case.name;
            assert_eq!(p.omega, case.omega[i]);
            let rel = (p.magnitude - case.mag[i]).abs() / case.mag[i];
            assert!(rel < 1e-9, "{name}[{i}]: |H| {} vs {}", p.magnitude, case.mag[i]);
            let db = 20.0 * case.mag[i].log10();
            assert!((p.mag_db - db).abs() < 1e-9, "{name}[{i}]: dB");
            let d = p.phase_deg - case.phase_deg_raw[i];
            let d = d - 360.0 * (d / 360.0).round();
            assert!(d.abs() < 1e-9, "{name}[{i}]: phase mod 360 differs by {d}");
            let du = p.phase_deg - case.phase_deg_unwrapped[i];
            assert!(du.abs() < 1e-9, "{name}[{i}]: unwrapped phase {} vs {}", p.phase_deg, case.phase_deg_unwrapped[i]);
        }
        assert!(fr[0].phase_deg > -180.0 && fr[0].phase_deg <= 180.0);
    }
}

#[test]
fn reference_includes_a_delayed_model_with_large_phase_lag() {
    // Guard against the reference silently losing the delay cases: the
    // unwrapped phase must run well past -360° somewhere.
    let min = reference::FREQ
        .iter()
        .filter(|c| c.delay > 0)
        .flat_map(|c| c.phase_deg_unwrapped.iter().copied())
        .fold(f64::INFINITY, f64::min);
    assert!(min < -360.0, "min phase {min}");
}

#[test]
fn residual_filter_analytic() {
    let ts = 8.0;
    for kf in [0.5f64, 0.9, 0.95] {
        let g = DiscreteTf::new(&[1.0 - kf], &[1.0, -kf], 0, ts).unwrap();
        assert!((g.dc_gain().unwrap() - 1.0).abs() < 1e-15);
        let grid = log_frequency_grid(ts, 200, 4.0).unwrap();
        let fr = g.freq_response(&grid);
        // Near DC: unity gain, zero phase.
        assert!(fr[0].mag_db.abs() < 1e-3);
        assert!(fr[0].phase_deg < 0.0 && fr[0].phase_deg > -0.5);
        // Exact formula at every point: |G| = (1-kf)/|1 - kf e^{-jωT}|,
        // phase = -atan2(kf sin ωT, 1 - kf cos ωT).
        for p in &fr {
            let x = p.omega * ts;
            let re = 1.0 - kf * x.cos();
            let im = kf * x.sin();
            let mag = (1.0 - kf) / re.hypot(im);
            let ph = -im.atan2(re).to_degrees();
            assert!((p.magnitude - mag).abs() <= 1e-12 * mag);
            assert!((p.phase_deg - ph).abs() < 1e-9);
        }
        // Nyquist: real and positive, (1-kf)/(1+kf).
        let last = fr.last().unwrap();
        assert!((last.magnitude - (1.0 - kf) / (1.0 + kf)).abs() < 1e-12);
        assert!(last.phase_deg.abs() < 1e-9);
        // Low-pass: stronger filtering for larger kf.
        assert!(last.magnitude < 0.34);
    }
}

#[test]
fn long_delay_unwraps_on_the_default_grid() {
    // CSTH thermocouple #3 at T = 8 s has 9 samples of delay: phase at
    // Nyquist must be about -9·180° minus the lag's own phase, continuous.
    let g = DiscreteTf::new(&[0.0, 0.07, 0.02], &[1.0, -0.9], 9, 8.0).unwrap();
    let grid = log_frequency_grid(8.0, 50, 3.0).unwrap();
    let fr = g.freq_response(&grid);
    for w in fr.windows(2) {
        assert!(w[1].phase_deg < w[0].phase_deg, "phase must decrease monotonically here");
    }
    let last = fr.last().unwrap();
    // At z = -1, (b1 + b2 z^-1)/(1 - 0.9 z^-1) = 0.05/1.9 > 0 has phase 0 and
    // the remaining z^-10 contributes -10·180°.
    assert!((last.phase_deg + 1800.0).abs() < 1e-9, "phase at Nyquist {}", last.phase_deg);
}
