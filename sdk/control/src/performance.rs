//! Figures of merit of a recorded loop, the measures the thesis judges its experiments by:
//! integral of absolute error, RMS, offset, variance, overshoot and decay ratio of a step
//! response, settling time, the growth of an oscillation, the error left before each setpoint
//! change, the share of time an actuator spends on its limits and how far it travels.
//!
//! Every function takes the samples of one window of a signal (usually an error, y − sp) and
//! counts time in samples: IAE is Σ|e| (unit·samples), a settling time is a number of samples.
//! `multicon reproduce` and the scenario tests both judge the thesis's claims with these.

use std::fmt;

/// Why a measure has no value on a window.
#[derive(Debug, Clone, PartialEq)]
pub enum MeasureError {
    /// The window holds no sample.
    Empty,
    /// A sample is NaN or infinite (index in the window).
    NotFinite(usize),
    /// `constant`: the signal takes another value than its first (index, value).
    NotConstant {
        /// The first sample.
        first: f64,
        /// Index of the first sample that differs.
        at: usize,
        /// Its value.
        value: f64,
    },
    /// `settling`: the last sample of the window is still outside the band.
    NotSettled {
        /// The band's half-width.
        band: f64,
    },
    /// `overshoot`, `decay_ratio`: no half-cycle of the step's sign reaches the noise threshold.
    NoStep {
        /// The noise threshold a half-cycle had to reach.
        noise: f64,
    },
    /// `growth`: the window does not hold two chunks, or a chunk's RMS is 0.
    Growth(String),
    /// `settled`: the window is not whole chunks of at least `tail` samples.
    Chunks(String),
}

impl fmt::Display for MeasureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MeasureError::Empty => write!(f, "the window holds no sample"),
            MeasureError::NotFinite(k) => write!(f, "sample {k} of the window is not finite"),
            MeasureError::NotConstant { first, at, value } => {
                write!(f, "not constant: {first} at the window's start, {value} at its sample {at}")
            }
            MeasureError::NotSettled { band } => write!(f, "does not settle within ±{band} in the window"),
            MeasureError::NoStep { noise } => {
                write!(f, "no step: the first half-cycle is not the step's (threshold {noise})")
            }
            MeasureError::Growth(why) | MeasureError::Chunks(why) => write!(f, "{why}"),
        }
    }
}

impl std::error::Error for MeasureError {}

fn finite(x: &[f64]) -> Result<(), MeasureError> {
    if x.is_empty() {
        return Err(MeasureError::Empty);
    }
    match x.iter().position(|v| !v.is_finite()) {
        Some(k) => Err(MeasureError::NotFinite(k)),
        None => Ok(()),
    }
}

/// Integral of the absolute value, Σ|x| over the samples (unit·samples).
pub fn iae(x: &[f64]) -> Result<f64, MeasureError> {
    finite(x)?;
    Ok(x.iter().map(|v| v.abs()).sum())
}

/// Root mean square, √(Σx²/N).
pub fn rms(x: &[f64]) -> Result<f64, MeasureError> {
    finite(x)?;
    Ok((x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt())
}

/// The mean, Σx/N: of an error signal, its offset.
pub fn mean(x: &[f64]) -> Result<f64, MeasureError> {
    finite(x)?;
    Ok(x.iter().sum::<f64>() / x.len() as f64)
}

/// The variance about the mean, Σ(x − x̄)²/N (as the thesis's var(·) of a prediction error).
pub fn variance(x: &[f64]) -> Result<f64, MeasureError> {
    let m = mean(x)?;
    Ok(x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / x.len() as f64)
}

/// The largest absolute value.
pub fn peak(x: &[f64]) -> Result<f64, MeasureError> {
    finite(x)?;
    Ok(x.iter().fold(0.0, |m, v| m.max(v.abs())))
}

/// The largest value.
pub fn max(x: &[f64]) -> Result<f64, MeasureError> {
    finite(x)?;
    Ok(x.iter().copied().fold(f64::NEG_INFINITY, f64::max))
}

/// The smallest value.
pub fn min(x: &[f64]) -> Result<f64, MeasureError> {
    finite(x)?;
    Ok(x.iter().copied().fold(f64::INFINITY, f64::min))
}

/// The value of a signal that keeps one value over the window (a schedule's setting, a switch):
/// an error names the first sample that differs.
pub fn constant(x: &[f64]) -> Result<f64, MeasureError> {
    finite(x)?;
    let first = x[0];
    match x.iter().position(|&v| v != first) {
        Some(at) => Err(MeasureError::NotConstant { first, at, value: x[at] }),
        None => Ok(first),
    }
}

/// The extreme of each half-cycle of `e`: runs of one sign whose extreme reaches `noise` in
/// magnitude, neighbouring runs of the same sign merged (noise splits a run near zero).
pub fn half_cycle_extremes(e: &[f64], noise: f64) -> Vec<f64> {
    fn close(run_extreme: f64, noise: f64, extremes: &mut Vec<f64>) {
        if run_extreme.abs() < noise {
            return;
        }
        match extremes.last_mut() {
            Some(last) if last.signum() == run_extreme.signum() => {
                if run_extreme.abs() > last.abs() {
                    *last = run_extreme;
                }
            }
            _ => extremes.push(run_extreme),
        }
    }
    let mut extremes = Vec::new();
    let mut run_extreme = 0.0f64;
    for &v in e {
        if v.signum() != run_extreme.signum() && run_extreme != 0.0 {
            close(run_extreme, noise, &mut extremes);
            run_extreme = 0.0;
        }
        if v.abs() > run_extreme.abs() {
            run_extreme = v;
        }
    }
    close(run_extreme, noise, &mut extremes);
    extremes
}

/// The response of a loop to a setpoint step of size `step`, from its error e = y − sp over a
/// window that starts at the step: e's first half-cycle is the step itself (e ≈ −step), the
/// second the first overshoot, the fourth the second overshoot, one period later. Half-cycles
/// smaller than `noise` are not counted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResponse {
    /// The first overshoot over the step, in percent; 0 when the response never crosses.
    pub overshoot_percent: f64,
    /// The second overshoot over the first; 0 when the response does not swing back twice.
    pub decay_ratio: f64,
}

/// See [`StepResponse`]. `step` is signed (a down step is negative).
pub fn step_response(e: &[f64], step: f64, noise: f64) -> Result<StepResponse, MeasureError> {
    finite(e)?;
    let x = half_cycle_extremes(e, noise);
    // e = y - sp starts at -step: the first half-cycle must have the opposite sign of the step.
    if x.first().is_none_or(|first| first.signum() == step.signum()) {
        return Err(MeasureError::NoStep { noise });
    }
    let overshoot_percent = x.get(1).map_or(0.0, |v| 100.0 * v / step);
    let decay_ratio = match (x.get(1), x.get(3)) {
        (Some(first), Some(second)) => second / first,
        _ => 0.0,
    };
    Ok(StepResponse { overshoot_percent, decay_ratio })
}

/// Samples from the window's start until |x| stays within `band` to the window's end (0 when
/// it is within from the start).
pub fn settling_time(x: &[f64], band: f64) -> Result<usize, MeasureError> {
    finite(x)?;
    match x.iter().rposition(|v| v.abs() > band) {
        None => Ok(0),
        Some(last) if last + 1 == x.len() => Err(MeasureError::NotSettled { band }),
        Some(last) => Ok(last + 1),
    }
}

/// How an oscillation grows: the window cut into chunks of `chunk` samples, the smallest ratio of
/// one chunk's RMS to the previous one's (above 1: every chunk larger than the one before).
pub fn growth(x: &[f64], chunk: usize) -> Result<f64, MeasureError> {
    finite(x)?;
    if chunk == 0 || x.len() < 2 * chunk || !x.len().is_multiple_of(chunk) {
        return Err(MeasureError::Growth(format!(
            "a window of {} samples is not two or more chunks of {chunk}",
            x.len()
        )));
    }
    let chunks: Vec<f64> = x.chunks(chunk).map(|c| rms(c).expect("finite, not empty")).collect();
    if let Some(k) = chunks.iter().position(|&r| r == 0.0) {
        return Err(MeasureError::Growth(format!("chunk {k} is all zero")));
    }
    Ok(chunks.windows(2).map(|w| w[1] / w[0]).fold(f64::INFINITY, f64::min))
}

/// The largest |x| over the last `tail` samples of each `chunk`-sample segment of the window:
/// with a setpoint that moves every `chunk` samples from the window's start, the error still left
/// when it next moves.
pub fn settled(x: &[f64], chunk: usize, tail: usize) -> Result<f64, MeasureError> {
    finite(x)?;
    if chunk == 0 || tail == 0 || tail > chunk || !x.len().is_multiple_of(chunk) {
        return Err(MeasureError::Chunks(format!(
            "a window of {} samples is not whole chunks of {chunk} with a tail of {tail} (1 to {chunk})",
            x.len()
        )));
    }
    Ok(x.chunks(chunk).map(|c| peak(&c[chunk - tail..]).expect("finite, not empty")).fold(0.0, f64::max))
}

/// The share of the samples at or beyond either limit (x <= `low` or x >= `high`): how much of
/// the time an actuator sits on its limits.
pub fn saturated(x: &[f64], low: f64, high: f64) -> Result<f64, MeasureError> {
    finite(x)?;
    Ok(x.iter().filter(|&&v| v <= low || v >= high).count() as f64 / x.len() as f64)
}

/// The largest value less the smallest (peak to peak).
pub fn range(x: &[f64]) -> Result<f64, MeasureError> {
    Ok(max(x)? - min(x)?)
}

/// Σ|x(k) − x(k−1)|: how far a signal travels (an actuator's wear); 0 for one sample.
pub fn travel(x: &[f64]) -> Result<f64, MeasureError> {
    finite(x)?;
    Ok(x.windows(2).map(|w| (w[1] - w[0]).abs()).sum())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A step response whose error is e(k) = −step·r^k·cos(πk/P): its half-cycles peak exactly
    /// at k = nP with e(nP) = −step·(−r^P)^n (the sample before a peak is smaller as long as
    /// cos(π/P) < r, and the one after as long as r·cos(π/P) < 1), so the first overshoot is r^P of
    /// the step and the decay ratio e(3P)/e(P) = r^{2P}.
    fn damped(step: f64, r: f64, p: usize, n: usize) -> Vec<f64> {
        (0..n).map(|k| -step * r.powi(k as i32) * (std::f64::consts::PI * k as f64 / p as f64).cos()).collect()
    }

    #[test]
    fn overshoot_and_decay_ratio_of_a_damped_oscillation_are_its_envelope_at_its_peaks() {
        let (step, r, p) = (2.0, 0.98, 12);
        let e = damped(step, r, p, 100);
        let s = step_response(&e, step, 0.01).unwrap();
        let (overshoot, decay) = (100.0 * r.powi(p as i32), r.powi(2 * p as i32));
        assert!((s.overshoot_percent - overshoot).abs() < 1e-9, "{s:?} vs {overshoot}");
        assert!((s.decay_ratio - decay).abs() < 1e-12, "{s:?} vs {decay}");
        // A down step: the same shape mirrored gives the same figures.
        let down: Vec<f64> = e.iter().map(|v| -v).collect();
        assert_eq!(step_response(&down, -step, 0.01).unwrap(), s);
        // A growing oscillation has a decay ratio above 1.
        let grows = step_response(&damped(step, 1.01, p, 100), step, 0.01).unwrap();
        assert!((grows.decay_ratio - 1.01f64.powi(2 * p as i32)).abs() < 1e-12);
    }

    #[test]
    fn a_response_without_overshoot_has_none_and_a_window_without_the_step_is_refused() {
        // First order: e = −step·a^k never crosses zero.
        let e: Vec<f64> = (0..50).map(|k| -2.0 * 0.8f64.powi(k)).collect();
        assert_eq!(step_response(&e, 2.0, 0.1).unwrap(), StepResponse { overshoot_percent: 0.0, decay_ratio: 0.0 });
        // Half-cycles under the noise threshold do not count: one of 0.05 with a threshold of 0.1.
        let mut small = e.clone();
        small.extend([0.05, 0.04, -0.01]);
        assert_eq!(step_response(&small, 2.0, 0.1).unwrap().overshoot_percent, 0.0);
        assert!(step_response(&small, 2.0, 0.01).unwrap().overshoot_percent > 2.4);
        // A window that starts after the step (e already positive) is not a step response.
        assert_eq!(step_response(&[0.5, 0.3], 2.0, 0.1), Err(MeasureError::NoStep { noise: 0.1 }));
        assert_eq!(step_response(&[0.0, 0.01], 2.0, 0.1), Err(MeasureError::NoStep { noise: 0.1 }));
    }

    #[test]
    fn settling_time_is_the_first_sample_after_which_the_signal_stays_in_the_band() {
        // e = −2·0.8^k: |e| <= 0.1 once 0.8^k <= 0.05, k >= ln 0.05/ln 0.8 = 13.4, so from k = 14.
        let e: Vec<f64> = (0..40).map(|k| -2.0 * 0.8f64.powi(k)).collect();
        let expected = (0.05f64.ln() / 0.8f64.ln()).ceil() as usize;
        assert_eq!(settling_time(&e, 0.1), Ok(expected));
        assert_eq!(expected, 14);
        assert_eq!(settling_time(&e[20..], 0.1), Ok(0));
        assert_eq!(settling_time(&e[..10], 0.1), Err(MeasureError::NotSettled { band: 0.1 }));
    }

    #[test]
    fn sums_and_moments_match_their_closed_forms() {
        // Geometric error −2·0.9^k, k < 30: IAE = 2 (1 − 0.9^30)/(1 − 0.9).
        let e: Vec<f64> = (0..30).map(|k| -2.0 * 0.9f64.powi(k)).collect();
        assert!((iae(&e).unwrap() - 2.0 * (1.0 - 0.9f64.powi(30)) / 0.1).abs() < 1e-12);
        // A square wave ±a around m: mean m, variance a², RMS √(m² + a²), peak |m| + a.
        let (m, a) = (0.3, 1.5);
        let x: Vec<f64> = (0..40).map(|k| if k % 2 == 0 { m + a } else { m - a }).collect();
        assert!((mean(&x).unwrap() - m).abs() < 1e-12);
        assert!((variance(&x).unwrap() - a * a).abs() < 1e-12);
        assert!((rms(&x).unwrap() - (m * m + a * a).sqrt()).abs() < 1e-12);
        assert_eq!((peak(&x).unwrap(), max(&x).unwrap(), min(&x).unwrap()), (m + a, m + a, m - a));
    }

    #[test]
    fn growth_is_the_smallest_ratio_of_successive_chunks() {
        // x = g^k·(±1): each chunk of c samples is g^c times the one before.
        let (g, c) = (1.02f64, 10);
        let x: Vec<f64> = (0..50).map(|k| g.powi(k) * if k % 2 == 0 { 1.0 } else { -1.0 }).collect();
        assert!((growth(&x, c).unwrap() - g.powi(c as i32)).abs() < 1e-12);
        // One chunk that does not grow sets the figure.
        let mut flat = x.clone();
        flat[40..].copy_from_slice(&x[30..40]);
        assert!((growth(&flat, c).unwrap() - 1.0).abs() < 1e-12);
        assert!(matches!(growth(&x[..45], c), Err(MeasureError::Growth(_))));
        assert!(matches!(growth(&x[..10], c), Err(MeasureError::Growth(_))));
    }

    #[test]
    fn constant_names_the_first_sample_that_differs_and_non_finite_data_is_refused() {
        assert_eq!(constant(&[2.0, 2.0, 2.0]), Ok(2.0));
        assert_eq!(constant(&[2.0, 2.0, 3.0]), Err(MeasureError::NotConstant { first: 2.0, at: 2, value: 3.0 }));
        assert_eq!(rms(&[1.0, f64::NAN]), Err(MeasureError::NotFinite(1)));
        assert_eq!(iae(&[]), Err(MeasureError::Empty));
    }

    #[test]
    fn settled_is_the_worst_tail_of_the_chunks() {
        // Three chunks of 4 decaying from a step: 1, 0.5, 0.25, 0.125, then scaled by 2 and 3;
        // the last two samples of each: 0.125·3 = 0.375 is the worst.
        let x: Vec<f64> = [1.0, 2.0, 3.0].iter().flat_map(|s| [1.0, -0.5, 0.25, -0.125].map(|v| s * v)).collect();
        assert_eq!(settled(&x, 4, 2), Ok(0.75));
        assert_eq!(settled(&x, 4, 1), Ok(0.375));
        assert_eq!(settled(&x, 12, 12), Ok(3.0));
        for (chunk, tail) in [(5, 1), (4, 5), (4, 0), (0, 1)] {
            assert!(matches!(settled(&x, chunk, tail), Err(MeasureError::Chunks(_))), "{chunk} {tail}");
        }
    }

    #[test]
    fn saturation_range_and_travel_count_what_they_say() {
        let u = [0.0, 50.0, 100.0, 100.0, 20.0];
        assert_eq!(saturated(&u, 0.0, 100.0), Ok(0.6));
        assert_eq!(saturated(&u, -1.0, 101.0), Ok(0.0));
        assert_eq!(range(&u), Ok(100.0));
        // 50 + 50 + 0 + 80.
        assert_eq!(travel(&u), Ok(180.0));
        assert_eq!(travel(&[3.0]), Ok(0.0));
        assert_eq!(saturated(&[], 0.0, 1.0), Err(MeasureError::Empty));
    }
}
