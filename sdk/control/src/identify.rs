//! What an auto-tuner measures on a loop: the fundamental of a limit cycle, and a
//! first-order-plus-dead-time model fitted to a step response. Both work on slices the caller
//! owns and allocate nothing, so an ACT can run them inside a step.

use crate::error::ControlError;
use crate::tuning::Fopdt;
use std::f64::consts::PI;

/// The amplitude of the fundamental of `y` over a window holding exactly `cycles` periods:
/// |c₁| with c₁ = (2/L) Σ_k (y_k − ȳ) e^{−j2π·cycles·k/L}, L = `y.len()`. For a periodic
/// signal this is exact whatever the harmonics; white noise of deviation σ adds about
/// σ·√(2/L) (the harmonics and the noise are what a peak-to-peak reading would include).
pub fn fundamental_amplitude(y: &[f64], cycles: usize) -> Result<f64, ControlError> {
    let n = y.len();
    if cycles == 0 || n < 2 * cycles {
        return Err(ControlError::InvalidParameter {
            name: "window",
            value: n as f64,
            reason: "needs at least two samples per cycle",
        });
    }
    let mean = y.iter().sum::<f64>() / n as f64;
    let w = 2.0 * PI * cycles as f64 / n as f64;
    let (mut re, mut im) = (0.0, 0.0);
    for (k, &v) in y.iter().enumerate() {
        let (s, c) = (w * k as f64).sin_cos();
        re += (v - mean) * c;
        im -= (v - mean) * s;
    }
    Ok(2.0 / n as f64 * (re * re + im * im).sqrt())
}

/// A step response: `y[k]` measured at `k·ts`; the input stepped by `step` at sample
/// `step_at` (held from then on, as a zero-order hold holds it), so the samples before it
/// (at rest) tell the fit where the output started.
#[derive(Debug, Clone, Copy)]
pub struct StepData<'a> {
    /// The measured output, one sample per period.
    pub y: &'a [f64],
    /// The sample period, seconds.
    pub ts: f64,
    /// The size of the input step.
    pub step: f64,
    /// The sample at which the input stepped.
    pub step_at: usize,
}

impl StepData<'_> {
    /// Seconds since the step of sample `k` (negative before it).
    fn time(&self, k: usize) -> f64 {
        (k as f64 - self.step_at as f64) * self.ts
    }
}

/// A fitted FOPDT and how well it fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FopdtFit {
    /// The fitted gain, time constant and dead time.
    pub model: Fopdt,
    /// The output before the step (fitted too).
    pub y0: f64,
    /// Root-mean-square residual.
    pub rms: f64,
}

/// The FOPDT response to the step: y0 + K·step·(1 − e^{−(t − θ)/τ}) for t > θ, y0 before.
fn basis(t: f64, tau: f64, theta: f64) -> f64 {
    if t <= theta { 0.0 } else { 1.0 - (-(t - theta) / tau).exp() }
}

/// For given τ and θ the response is linear in y0 and K: their least-squares values and the sum
/// of squared residuals.
fn linear_fit(data: &StepData, tau: f64, theta: f64) -> (f64, f64, f64) {
    let n = data.y.len() as f64;
    let (mut sf, mut sff, mut sy, mut sfy) = (0.0, 0.0, 0.0, 0.0);
    for (k, &y) in data.y.iter().enumerate() {
        let f = data.step * basis(data.time(k), tau, theta);
        sf += f;
        sff += f * f;
        sy += y;
        sfy += f * y;
    }
    let det = n * sff - sf * sf;
    if det.abs() <= 1e-300 {
        return (sy / n, 0.0, f64::INFINITY);
    }
    let gain = (n * sfy - sf * sy) / det;
    let y0 = (sy - gain * sf) / n;
    let mut sse = 0.0;
    for (k, &y) in data.y.iter().enumerate() {
        let r = y - y0 - gain * data.step * basis(data.time(k), tau, theta);
        sse += r * r;
    }
    (y0, gain, sse)
}

/// Fit K, τ, θ (and y0) by least squares over the whole record: a grid over θ ∈ [0, t_end)
/// and log τ ∈ [ts/4, 20·t_end] for a start, then Nelder–Mead on (ln τ, θ) with K and y0
/// solved exactly at every point. Exact FOPDT data (a `ctf` or `csth` plant, which sample the
/// continuous response exactly) gives the model back to the optimiser's tolerance.
///
/// Refused: fewer than 8 samples after the step (the response must last well beyond the dead
/// time), a step of 0,
/// or a response the model cannot follow (no change at all).
pub fn fit_fopdt_step(data: &StepData) -> Result<FopdtFit, ControlError> {
    let n = data.y.len();
    if n < data.step_at + 8 {
        return Err(ControlError::InvalidParameter { name: "samples", value: n as f64, reason: "need at least 8" });
    }
    if !(data.step.is_finite() && data.step != 0.0) {
        return Err(ControlError::InvalidParameter { name: "step", value: data.step, reason: "must be non-zero" });
    }
    if !(data.ts.is_finite() && data.ts > 0.0) {
        return Err(ControlError::InvalidParameter { name: "ts", value: data.ts, reason: "must be > 0" });
    }
    crate::error::check_finite("y", data.y)?;
    let t_end = data.time(n - 1);
    let cost = |p: [f64; 2]| -> f64 {
        let (tau, theta) = (p[0].exp(), p[1]);
        if !(theta >= 0.0 && theta < t_end && tau.is_finite()) {
            return f64::INFINITY;
        }
        linear_fit(data, tau, theta).2
    };
    const GRID: usize = 40;
    let (ln_lo, ln_hi) = ((data.ts / 4.0).ln(), (20.0 * t_end).ln());
    let mut best = ([0.0, 0.0], f64::INFINITY);
    for i in 0..GRID {
        let ln_tau = ln_lo + (ln_hi - ln_lo) * i as f64 / (GRID - 1) as f64;
        for j in 0..GRID {
            let theta = 0.8 * t_end * j as f64 / GRID as f64;
            let c = cost([ln_tau, theta]);
            if c < best.1 {
                best = ([ln_tau, theta], c);
            }
        }
    }
    let scale = [(ln_hi - ln_lo) / GRID as f64, 0.8 * t_end / GRID as f64];
    let p = nelder_mead(cost, best.0, scale);
    let (tau, theta) = (p[0].exp(), p[1]);
    let (y0, gain, sse) = linear_fit(data, tau, theta);
    if !(sse.is_finite() && gain != 0.0) {
        return Err(ControlError::Numerical("no first-order-plus-dead-time model fits the response"));
    }
    let model = Fopdt { gain, time_constant: tau, dead_time: theta };
    model.check()?;
    Ok(FopdtFit { model, y0, rms: (sse / n as f64).sqrt() })
}

/// Nelder–Mead on two variables from `start`, first steps `scale`; stops when the simplex has
/// shrunk to 1e-11 of the scale or after 2000 iterations. Fixed arrays: no allocation.
fn nelder_mead(f: impl Fn([f64; 2]) -> f64, start: [f64; 2], scale: [f64; 2]) -> [f64; 2] {
    let mut pts = [start, [start[0] + scale[0], start[1]], [start[0], start[1] + scale[1]]];
    let mut vals = pts.map(&f);
    for _ in 0..2000 {
        // Order best, middle, worst.
        let mut idx = [0, 1, 2];
        idx.sort_by(|&a, &b| vals[a].total_cmp(&vals[b]));
        pts = idx.map(|i| pts[i]);
        vals = idx.map(|i| vals[i]);
        let size = (0..2).map(|d| ((pts[1][d] - pts[0][d]).abs().max((pts[2][d] - pts[0][d]).abs())) / scale[d]);
        if size.fold(0.0, f64::max) < 1e-11 {
            break;
        }
        let centroid = [(pts[0][0] + pts[1][0]) / 2.0, (pts[0][1] + pts[1][1]) / 2.0];
        let along = |t: f64| [centroid[0] + t * (pts[2][0] - centroid[0]), centroid[1] + t * (pts[2][1] - centroid[1])];
        let reflected = along(-1.0);
        let fr = f(reflected);
        if fr < vals[0] {
            let expanded = along(-2.0);
            let fe = f(expanded);
            (pts[2], vals[2]) = if fe < fr { (expanded, fe) } else { (reflected, fr) };
        } else if fr < vals[1] {
            (pts[2], vals[2]) = (reflected, fr);
        } else {
            let contracted = if fr < vals[2] { along(-0.5) } else { along(0.5) };
            let fc = f(contracted);
            if fc < vals[2].min(fr) {
                (pts[2], vals[2]) = (contracted, fc);
            } else {
                for i in 1..3 {
                    pts[i] = [(pts[i][0] + pts[0][0]) / 2.0, (pts[i][1] + pts[0][1]) / 2.0];
                    vals[i] = f(pts[i]);
                }
            }
        }
    }
    let best = (0..3).min_by(|&a, &b| vals[a].total_cmp(&vals[b])).unwrap_or(0);
    pts[best]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fundamental_ignores_harmonics_and_the_mean() {
        // 3 cycles of a 1.7-amplitude sine plus a third harmonic and an offset, 20 samples a cycle.
        let y: Vec<f64> = (0..60)
            .map(|k| {
                let w = 2.0 * PI * k as f64 / 20.0;
                5.0 + 1.7 * (w + 0.3).sin() + 0.4 * (3.0 * w).cos()
            })
            .collect();
        assert!((fundamental_amplitude(&y, 3).unwrap() - 1.7).abs() < 1e-12);
        assert!(fundamental_amplitude(&y[..5], 3).is_err());
    }

    /// Samples of the continuous FOPDT response (the exact ZOH response to a step), computed here
    /// from the formula: the fit must return the model to optimiser precision.
    #[test]
    fn an_exact_fopdt_response_is_fitted_exactly() {
        for (k, tau, theta, ts) in [(0.76, 70.0, 46.0, 8.0), (2.16, 48.0, 30.0, 1.0), (-1.5, 5.0, 0.3, 0.1)] {
            let step = 5.0;
            let rest = 5;
            let y: Vec<f64> = (0..(6.0 * (tau + theta) / ts) as usize)
                .map(|i| {
                    let t = (i as f64 - rest as f64) * ts;
                    35.0 + if t > theta { k * step * (1.0 - (-(t - theta) / tau).exp()) } else { 0.0 }
                })
                .collect();
            let fit = fit_fopdt_step(&StepData { y: &y, ts, step, step_at: rest }).unwrap();
            let m = fit.model;
            assert!((m.gain - k).abs() < 1e-7 * k.abs(), "{m:?}");
            assert!((m.time_constant - tau).abs() < 1e-6 * tau, "{m:?}");
            assert!((m.dead_time - theta).abs() < 1e-6 * tau, "{m:?}");
            assert!((fit.y0 - 35.0).abs() < 1e-8 && fit.rms < 1e-8, "{fit:?}");
        }
    }

    #[test]
    fn responses_without_information_are_refused() {
        let flat = vec![1.0; 50];
        let data = |y: &[f64], step: f64| fit_fopdt_step(&StepData { y, ts: 1.0, step, step_at: 2 });
        assert!(data(&flat, 1.0).is_err());
        assert!(data(&flat[..9], 1.0).is_err());
        assert!(data(&flat, 0.0).is_err());
        let mut nan = flat.clone();
        nan[3] = f64::NAN;
        assert!(data(&nan, 1.0).is_err());
    }
}
