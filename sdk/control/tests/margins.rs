//! Loop margins against python-control `stability_margins(L, method='poly')`
//! (exact polynomial root finding on the unit circle, independent of our
//! grid-and-bisection method) and against an analytic loop whose phase
//! crossover sits exactly at the Nyquist frequency.

use std::f64::consts::PI;

use multicon_control::{DiscreteTf, stability_margins};

#[allow(dead_code, clippy::approx_constant, clippy::excessive_precision)]
mod reference {
    include!("reference/reference_data.rs");
}

fn close_rel(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs()
}

#[test]
fn match_python_control() {
    assert!(reference::MARGINS.len() >= 3);
    for c in reference::MARGINS {
        let l = DiscreteTf::new(c.num, c.den, c.delay, c.ts).unwrap();
        let m = stability_margins(&l).unwrap();
        let name = c.name;

        let gm = m.gain.expect("phase crossover");
        assert!(close_rel(gm.gain_margin, c.gm, 1e-9), "{name}: GM {} vs {}", gm.gain_margin, c.gm);
        assert!(close_rel(gm.omega, c.wpc, 1e-9), "{name}: wpc {} vs {}", gm.omega, c.wpc);
        assert!((gm.gain_margin_db - 20.0 * c.gm.log10()).abs() < 1e-8);

        let pm = m.phase.expect("gain crossover");
        assert!((pm.phase_margin_deg - c.pm).abs() < 1e-9, "{name}: PM {} vs {}", pm.phase_margin_deg, c.pm);
        assert!(close_rel(pm.omega, c.wgc, 1e-9), "{name}: wgc {} vs {}", pm.omega, c.wgc);
        let dm = c.pm.to_radians() / c.wgc;
        assert!(close_rel(pm.delay_margin_s, dm, 1e-9), "{name}: DM {} vs {dm}", pm.delay_margin_s);
        assert!(close_rel(pm.delay_margin_samples, dm / c.ts, 1e-9));

        assert_eq!(m.phase_crossovers.len(), c.all_wpc.len(), "{name}: {:?}", m.phase_crossovers);
        for (got, (&w, &g)) in m.phase_crossovers.iter().zip(c.all_wpc.iter().zip(c.all_gm)) {
            assert!(close_rel(got.omega, w, 1e-9), "{name}: {} vs {w}", got.omega);
            assert!(close_rel(got.gain_margin, g, 1e-9), "{name}: {} vs {g}", got.gain_margin);
        }
        assert_eq!(m.gain_crossovers.len(), c.all_wgc.len(), "{name}");
        for (got, (&w, &p)) in m.gain_crossovers.iter().zip(c.all_wgc.iter().zip(c.all_pm)) {
            assert!(close_rel(got.omega, w, 1e-9));
            assert!((got.phase_margin_deg - p).abs() < 1e-9);
        }
    }
}

/// `L = k z^-1/(1 - z^-1)` with T = 1: `L(e^{jω}) = k/(e^{jω} - 1)`, so
/// `|L| = k/(2 sin(ω/2))`, `arg L = -90° - ω/2`. The phase reaches -180°
/// exactly at Nyquist (GM = 2/k); `ω_c = 2 asin(k/2)`,
/// `PM = 90° - asin(k/2)`.
#[test]
fn integrator_loop_analytic_with_nyquist_crossover() {
    let k: f64 = 0.5;
    let l = DiscreteTf::new(&[0.0, k], &[1.0, -1.0], 0, 1.0).unwrap();
    let m = stability_margins(&l).unwrap();
    let g = m.gain.unwrap();
    assert_eq!(g.omega, PI);
    assert!((g.gain_margin - 2.0 / k).abs() < 1e-12);
    let p = m.phase.unwrap();
    let wc = 2.0 * (k / 2.0).asin();
    let pm = 90.0 - (k / 2.0).asin().to_degrees();
    assert!(close_rel(p.omega, wc, 1e-12), "{} vs {wc}", p.omega);
    assert!((p.phase_margin_deg - pm).abs() < 1e-9);
    assert!(close_rel(p.delay_margin_s, pm.to_radians() / wc, 1e-12));
    assert_eq!(m.min_delay_margin_s(), Some(p.delay_margin_s));
}

/// The same loop with 2 samples of extra delay: the delay margin of the
/// delay-free loop predicts the phase margin lost, `2·ω_c` rad.
#[test]
fn extra_delay_eats_phase_margin() {
    let k: f64 = 0.5;
    let l0 = DiscreteTf::new(&[0.0, k], &[1.0, -1.0], 0, 1.0).unwrap();
    let l2 = DiscreteTf::new(&[0.0, k], &[1.0, -1.0], 2, 1.0).unwrap();
    let p0 = stability_margins(&l0).unwrap().phase.unwrap();
    let p2 = stability_margins(&l2).unwrap().phase.unwrap();
    assert!(close_rel(p2.omega, p0.omega, 1e-12));
    let lost = (2.0 * p0.omega).to_degrees();
    assert!((p0.phase_margin_deg - p2.phase_margin_deg - lost).abs() < 1e-9);
    assert!((p2.delay_margin_samples - (p0.delay_margin_samples - 2.0)).abs() < 1e-9);
}

#[test]
fn no_crossings_means_infinite_margins() {
    let l = DiscreteTf::new(&[0.5], &[1.0, -0.2], 0, 1.0).unwrap();
    let m = stability_margins(&l).unwrap();
    assert!(m.gain.is_none());
    assert!(m.phase.is_none());
    assert!(m.phase_crossovers.is_empty() && m.gain_crossovers.is_empty());
    assert_eq!(m.min_delay_margin_s(), None);
}
