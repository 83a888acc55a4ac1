//! Gain, phase and delay margins of a discrete open loop `L(e^{jωT})`.
//!
//! Used for the robustness analysis of classical loops (thesis section 2.6)
//! where the plant dead time dominates, so the loop's integer delay is kept
//! exact (see [`DiscreteTf::response_at`]).
//!
//! Crossings are bracketed on a dense logarithmic grid ending at the Nyquist
//! frequency and then refined by bisection to full double precision
//! (the interval is halved until its midpoint equals an end point, which is
//! well below 1e-12 relative):
//!
//! * gain crossovers: sign changes of `ln|L|`;
//! * phase crossovers: sign changes of `Im L / |L|` (= sin of the phase —
//!   no unwrapping needed) where `Re L < 0` at the refined point. The
//!   Nyquist frequency itself, where `L` is real, is a phase crossover if
//!   `L(-1) < 0`.
//!
//! Selection follows python-control's `stability_margins` so that numbers
//! can be compared: the reported gain margin is the one with the smallest
//! `|ln GM|`, the reported phase margin the one with the smallest `|PM|`,
//! `PM = ((arg L in degrees) mod 360) - 180` ∈ [-180, 180). (python-control
//! does not report a crossover exactly at Nyquist; this module does.)
//!
//! A crossing lying below the first grid frequency
//! `π/T · 10^-decades` is not found; widen [`MarginOptions::decades`] for
//! very slow loops.

use std::f64::consts::PI;

use nalgebra::Complex;

use crate::error::ControlError;
use crate::poly;
use crate::tf::{DiscreteTf, log_frequency_grid};

/// Search grid for [`stability_margins_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarginOptions {
    /// Number of log-spaced grid points up to Nyquist (at least 2).
    pub n_grid: usize,
    /// Decades below Nyquist covered by the grid.
    pub decades: f64,
}

impl Default for MarginOptions {
    /// 20 000 points over 6 decades: a relative spacing of 7e-4, enough to
    /// separate the phase crossovers of a loop with hundreds of samples of
    /// delay.
    fn default() -> Self {
        MarginOptions { n_grid: 20_000, decades: 6.0 }
    }
}

/// A frequency where the phase of `L` is -180° (mod 360°).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseCrossover {
    /// Phase-crossover frequency, rad/s.
    pub omega: f64,
    /// Gain margin `1/|L|` (a ratio, not dB).
    pub gain_margin: f64,
    /// `20·log10(gain_margin)`.
    pub gain_margin_db: f64,
}

/// A frequency where `|L| = 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GainCrossover {
    /// Gain-crossover frequency, rad/s.
    pub omega: f64,
    /// Phase margin in degrees, in [-180, 180).
    pub phase_margin_deg: f64,
    /// `PM(rad) / ω`: extra pure delay (seconds) that brings this crossing
    /// onto -1. Negative when the phase margin is negative.
    pub delay_margin_s: f64,
    /// `delay_margin_s / T`, in (fractional) samples.
    pub delay_margin_samples: f64,
}

/// Result of [`stability_margins`].
#[derive(Debug, Clone, PartialEq)]
pub struct Margins {
    /// Selected phase crossover (smallest `|ln GM|`), `None` if the phase
    /// never reaches -180° (infinite gain margin).
    pub gain: Option<PhaseCrossover>,
    /// Selected gain crossover (smallest `|PM|`), `None` if `|L|` never
    /// crosses 1 on the grid (infinite phase margin).
    pub phase: Option<GainCrossover>,
    /// All phase crossovers, ascending frequency.
    pub phase_crossovers: Vec<PhaseCrossover>,
    /// All gain crossovers, ascending frequency.
    pub gain_crossovers: Vec<GainCrossover>,
}

impl Margins {
    /// Smallest non-negative delay margin over all gain crossovers, in
    /// seconds: the smallest extra dead time that destabilises a loop that is
    /// stable with some phase margin at each crossing. `None` without a
    /// crossing with `PM >= 0`.
    pub fn min_delay_margin_s(&self) -> Option<f64> {
        self.gain_crossovers.iter().filter(|c| c.phase_margin_deg >= 0.0).map(|c| c.delay_margin_s).reduce(f64::min)
    }
}

/// [`stability_margins_with`] with [`MarginOptions::default`].
pub fn stability_margins(loop_tf: &DiscreteTf) -> Result<Margins, ControlError> {
    stability_margins_with(loop_tf, &MarginOptions::default())
}

/// Gain, phase and delay margins of the open loop `loop_tf` (see module
/// docs for the method and selection rules).
pub fn stability_margins_with(loop_tf: &DiscreteTf, opts: &MarginOptions) -> Result<Margins, ControlError> {
    if opts.n_grid < 2 {
        return Err(ControlError::InvalidParameter {
            name: "n_grid",
            value: opts.n_grid as f64,
            reason: "need at least 2 grid points",
        });
    }
    let ts = loop_tf.ts();
    let grid = log_frequency_grid(ts, opts.n_grid, opts.decades)?;

    let log_mag = |w: f64| loop_tf.response_at(w).norm().ln();
    let sin_phase = |w: f64| {
        let l = loop_tf.response_at(w);
        l.im / l.norm()
    };

    // Gain crossovers over the whole grid.
    let mut gain_crossovers = Vec::new();
    for w in find_sign_changes(&grid, &log_mag) {
        let l = loop_tf.response_at(w);
        let pm = l.arg().to_degrees().rem_euclid(360.0) - 180.0;
        let dm = pm.to_radians() / w;
        gain_crossovers.push(GainCrossover {
            omega: w,
            phase_margin_deg: pm,
            delay_margin_s: dm,
            delay_margin_samples: dm / ts,
        });
    }

    // Phase crossovers strictly inside (0, Nyquist), then Nyquist itself.
    let inner = &grid[..grid.len() - 1];
    let mut phase_crossovers: Vec<PhaseCrossover> = find_sign_changes(inner, &sin_phase)
        .into_iter()
        .filter_map(|w| {
            let l = loop_tf.response_at(w);
            (l.re < 0.0).then(|| phase_crossover(w, l.norm()))
        })
        .collect();
    let l_nyq = value_at_minus_one(loop_tf);
    if l_nyq < 0.0 {
        phase_crossovers.push(phase_crossover(PI / ts, l_nyq.abs()));
    }

    let gain = phase_crossovers
        .iter()
        .copied()
        .reduce(|best, c| if c.gain_margin.ln().abs() < best.gain_margin.ln().abs() { c } else { best });
    let phase = gain_crossovers
        .iter()
        .copied()
        .reduce(|best, c| if c.phase_margin_deg.abs() < best.phase_margin_deg.abs() { c } else { best });
    Ok(Margins { gain, phase, phase_crossovers, gain_crossovers })
}

fn phase_crossover(omega: f64, mag: f64) -> PhaseCrossover {
    let gm = 1.0 / mag;
    PhaseCrossover { omega, gain_margin: gm, gain_margin_db: 20.0 * gm.log10() }
}

/// `L(z = -1)` in real arithmetic (exactly real, unlike `e^{jπ}`).
fn value_at_minus_one(l: &DiscreteTf) -> f64 {
    let m1 = Complex::new(-1.0, 0.0);
    let n = poly::eval_ascending(l.num(), m1).re;
    let d = poly::eval_ascending(l.den(), m1).re;
    let sign = if l.delay().is_multiple_of(2) { 1.0 } else { -1.0 };
    sign * n / d
}

/// Roots of `f` on the grid: every interval with a strict sign change is
/// refined by bisection; a grid point where `f` is exactly 0 is a root.
/// Non-finite values (poles or zeros on the unit circle) break brackets.
fn find_sign_changes(grid: &[f64], f: &dyn Fn(f64) -> f64) -> Vec<f64> {
    let mut roots = Vec::new();
    let mut prev: Option<(f64, f64)> = None;
    for &w in grid {
        let fw = f(w);
        if !fw.is_finite() {
            prev = None;
            continue;
        }
        if fw == 0.0 {
            roots.push(w);
        } else if let Some((wa, fa)) = prev
            && fa != 0.0
            && (fa < 0.0) != (fw < 0.0)
        {
            roots.push(bisect(f, wa, w, fa));
        }
        prev = Some((w, fw));
    }
    roots
}

/// Bisection on `[a, b]` with `f(a) = fa` of opposite sign to `f(b)`,
/// until the interval cannot be halved any more.
fn bisect(f: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64, mut fa: f64) -> f64 {
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        let fm = f(m);
        if fm == 0.0 {
            return m;
        }
        if (fm < 0.0) == (fa < 0.0) {
            a = m;
            fa = fm;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisection_finds_root_to_full_precision() {
        let r = bisect(&|x| x * x - 2.0, 1.0, 2.0, -1.0);
        assert!((r - 2f64.sqrt()).abs() <= 4.0 * f64::EPSILON);
    }

    #[test]
    fn sign_changes_and_exact_zeros() {
        let g = [0.5, 1.0, 1.5, 2.5, 3.5];
        let r = find_sign_changes(&g, &|x| (x - 1.0) * (x - 3.0));
        assert_eq!(r.len(), 2);
        assert_eq!(r[0], 1.0);
        assert!((r[1] - 3.0).abs() < 1e-14);
    }

    #[test]
    fn options_are_validated() {
        let l = DiscreteTf::new(&[0.5], &[1.0], 1, 1.0).unwrap();
        let bad = MarginOptions { n_grid: 1, decades: 3.0 };
        assert!(stability_margins_with(&l, &bad).is_err());
    }
}
