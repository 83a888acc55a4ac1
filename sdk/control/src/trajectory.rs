//! The setpoint trajectory of a multistep controller (MAPC, GPC): the filtered setpoint
//!
//! ```text
//! w(t) = z^-lag R_n(z^-1)/R_d(z^-1) sp(t)          R_n(1) = R_d(1): unit steady-state gain
//! ```
//!
//! (Appendix 2C's setpoint filter: flag `spf`, polynomials `Rn`, `Rd`, delay `Rlag`), and its
//! projection over the output horizon: the cost compares y(t+j) with w(t+j), the filter's output
//! j samples on if the setpoint stays at sp(t) (a setpoint's future is not known; held is the
//! natural guess, and it makes w settle at sp). With the filter off, w(t+j) = sp(t).
//!
//! Unit gain is required, or the loop would track R(1)·sp instead of sp; the filter must be
//! stable, or w would run away.

use crate::error::ControlError;
use crate::filter::Filter;
use crate::poly;

/// How far R_n(1)/R_d(1) may be from 1: coefficients typed to 7 significant digits.
const GAIN_TOLERANCE: f64 = 1e-6;

/// w(t) and w(t+j) for the output horizon, with the filter on or off. Allocates only in
/// [`new`](Self::new).
#[derive(Debug, Clone)]
pub struct SetpointTrajectory {
    /// z^-lag R_n/R_d, driven by sp every sample.
    filter: Filter,
    /// A copy run ahead of `filter` with sp held, for the projection.
    ahead: Filter,
    enabled: bool,
    /// False until the first sample after creation or a restart: the filter then starts at rest
    /// at `start` (or at that sample's setpoint when `None`).
    started: bool,
    start: Option<f64>,
}

/// Check R: unit steady-state gain, poles inside the unit circle.
fn check_filter(num: &[f64], den: &[f64]) -> Result<(), ControlError> {
    let (n1, d1) = (poly::at_one(num), poly::at_one(den));
    let gain = n1 / d1;
    if (gain - 1.0).abs().partial_cmp(&GAIN_TOLERANCE) != Some(std::cmp::Ordering::Less) {
        return Err(ControlError::InvalidParameter {
            name: "setpoint filter R",
            value: gain,
            reason: "R_n(1)/R_d(1) must be 1 (sum of r_num = sum of r_den), or w settles away from sp",
        });
    }
    let largest = poly::roots(den)?.iter().map(|r| r.norm()).fold(0.0f64, f64::max);
    if largest >= 1.0 {
        return Err(ControlError::InvalidParameter {
            name: "r_den",
            value: largest,
            reason: "the setpoint filter must be stable: the roots of R_d lie inside the unit circle",
        });
    }
    Ok(())
}

impl SetpointTrajectory {
    /// The filter `z^-lag num/den` (ascending powers of z^-1), on or off.
    pub fn new(num: &[f64], den: &[f64], lag: usize, enabled: bool) -> Result<SetpointTrajectory, ControlError> {
        let filter = Filter::new(num, den, lag)?;
        check_filter(num, den)?;
        Ok(SetpointTrajectory { ahead: filter.clone(), filter, enabled, started: false, start: None })
    }

    /// Whether the filter is on.
    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// Switch the filter on or off. Switching on starts it at rest at the next setpoint, so w
    /// goes on from sp, where it was.
    pub fn set_enabled(&mut self, enabled: bool) {
        if enabled && !self.enabled {
            self.restart_at(None);
        }
        self.enabled = enabled;
    }

    /// New coefficients of the same orders (checked as in [`new`](Self::new)), going on from the
    /// filter's histories. On error nothing changes.
    pub fn set_coefficients(&mut self, num: &[f64], den: &[f64]) -> Result<(), ControlError> {
        check_filter(num, den)?;
        let filter = self.filter.with_coefficients(num, den)?;
        self.ahead = filter.clone();
        self.filter = filter;
        Ok(())
    }

    /// Start again at rest at `value` at the next sample (`None`: at that sample's setpoint).
    /// Setpoint tracking in manual restarts at the measurement, so that back in auto w moves
    /// from y to sp through R rather than jumping.
    pub fn restart_at(&mut self, value: Option<f64>) {
        self.started = false;
        self.start = value;
    }

    /// The state a snapshot keeps, `[started (0 or 1), start (NaN: none), filter...]`: with it a
    /// trajectory made with the same settings continues exactly.
    pub fn save(&self) -> Vec<f64> {
        let mut s = vec![if self.started { 1.0 } else { 0.0 }, self.start.unwrap_or(f64::NAN)];
        s.extend(self.filter.state());
        s
    }

    /// Restore what [`save`](Self::save) wrote; on an error nothing changes.
    pub fn load(&mut self, s: &[f64]) -> Result<(), ControlError> {
        let expected = 2 + self.filter.state_len();
        if s.len() != expected {
            return Err(ControlError::StateLength { expected, got: s.len() });
        }
        self.filter.set_state(&s[2..])?;
        self.started = s[0] != 0.0;
        self.start = if s[1].is_nan() { None } else { Some(s[1]) };
        Ok(())
    }

    /// One sample with setpoint `sp`: returns w(t), and writes w(t+j) for j = n1..n1 + len − 1
    /// into `out`, the setpoint held at sp. Does not allocate.
    pub fn next(&mut self, sp: f64, n1: usize, out: &mut [f64]) -> f64 {
        if !self.enabled {
            out.fill(sp);
            return sp;
        }
        if !self.started {
            let rest = self.start.unwrap_or(sp);
            self.filter.reset(rest, rest);
            self.started = true;
        }
        let now = self.filter.step(sp);
        self.ahead.copy_histories_from(&self.filter).expect("the projection is a copy of the filter");
        let last = n1 + out.len() - 1;
        for j in 1..=last {
            let w = self.ahead.step(sp);
            if j >= n1 {
                out[j - n1] = w;
            }
        }
        if n1 == 0
            && let Some(first) = out.first_mut()
        {
            *first = now;
        }
        now
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// w of z^-lag r_n/r_d for the setpoint sequence `sp`, by the difference equation written out
    /// (from rest at sp[0]).
    fn simulate(num: &[f64], den: &[f64], lag: usize, sp: &[f64]) -> Vec<f64> {
        let mut w: Vec<f64> = Vec::new();
        let at = |v: &[f64], k: isize| if k < 0 { v[0] } else { v[k as usize] };
        for t in 0..sp.len() as isize {
            let mut acc = 0.0;
            for (i, n) in num.iter().enumerate() {
                acc += n * at(sp, t - lag as isize - i as isize);
            }
            for (j, d) in den.iter().enumerate().skip(1) {
                let past = if t - (j as isize) < 0 { sp[0] } else { w[(t - j as isize) as usize] };
                acc -= d * past;
            }
            w.push(acc / den[0]);
        }
        w
    }

    #[test]
    fn the_projection_is_the_filter_run_on_with_the_setpoint_held() {
        // Second order, unit gain: (0.1 + 0.05 z^-1) / (1 - 1.1 z^-1 + 0.25 z^-1^2), lag 2.
        let (num, den, lag) = ([0.1, 0.05], [1.0, -1.1, 0.25], 2);
        let mut r = SetpointTrajectory::new(&num, &den, lag, true).unwrap();
        let sp: Vec<f64> = (0..30)
            .map(|t| {
                if t < 5 {
                    35.0
                } else if t < 18 {
                    37.0
                } else {
                    36.0
                }
            })
            .collect();
        let n1 = 2;
        let mut out = [0.0; 8];
        for t in 0..sp.len() {
            let now = r.next(sp[t], n1, &mut out);
            let mut held = sp[..=t].to_vec();
            held.extend(std::iter::repeat_n(sp[t], n1 + out.len()));
            let w = simulate(&num, &den, lag, &held);
            assert!((now - w[t]).abs() < 1e-12, "t = {t}: w(t) = {now}, simulated {}", w[t]);
            for (i, o) in out.iter().enumerate() {
                let j = n1 + i;
                assert!((o - w[t + j]).abs() < 1e-12, "t = {t}, j = {j}: {o} vs {}", w[t + j]);
            }
        }
        // Unit gain: held long enough, w reaches the setpoint.
        let mut far = [0.0; 1];
        r.next(36.0, 200, &mut far);
        assert!((far[0] - 36.0).abs() < 1e-9);
    }

    #[test]
    fn off_the_trajectory_is_the_setpoint_and_switching_on_starts_from_it() {
        let mut r = SetpointTrajectory::new(&[0.3], &[1.0, -0.7], 0, false).unwrap();
        let mut out = [0.0; 4];
        assert_eq!(r.next(2.0, 1, &mut out), 2.0);
        assert_eq!(out, [2.0; 4]);
        r.set_enabled(true);
        // At rest at the setpoint when switched on: nothing moves while sp stays.
        assert_eq!(r.next(2.0, 1, &mut out), 2.0);
        assert!(out.iter().all(|&w| (w - 2.0).abs() < 1e-15));
        // A step then goes through R: w(t) = 0.3 · 3 + 0.7 · 2.
        let now = r.next(5.0, 1, &mut out);
        assert!((now - 2.9).abs() < 1e-12);
        assert!((out[0] - (0.3 * 5.0 + 0.7 * 2.9)).abs() < 1e-12);
    }

    #[test]
    fn a_restart_at_the_measurement_moves_w_from_there() {
        let mut r = SetpointTrajectory::new(&[0.5], &[1.0, -0.5], 0, true).unwrap();
        let mut out = [0.0; 2];
        r.next(10.0, 1, &mut out);
        r.restart_at(Some(4.0));
        let now = r.next(10.0, 1, &mut out);
        assert!((now - 7.0).abs() < 1e-12, "from rest at 4 toward 10: {now}");
    }

    #[test]
    fn a_filter_with_offset_or_unstable_is_refused() {
        let err = SetpointTrajectory::new(&[0.2], &[1.0, -0.7], 0, true).unwrap_err();
        assert!(err.to_string().contains("R_n(1)/R_d(1) must be 1"), "{err}");
        // 1 - 1.5 z^-1 + 0 ... : gain (-0.5)/(-0.5) = 1 but a pole at 1.5.
        let err = SetpointTrajectory::new(&[-0.5], &[1.0, -1.5], 0, true).unwrap_err();
        assert!(err.to_string().contains("stable"), "{err}");
        assert!(SetpointTrajectory::new(&[1.0], &[0.0, 1.0], 0, true).is_err());
        let mut r = SetpointTrajectory::new(&[0.3], &[1.0, -0.7], 1, true).unwrap();
        assert!(r.set_coefficients(&[0.3], &[1.0, -0.6]).is_err());
        assert!(r.set_coefficients(&[0.3, 0.0], &[1.0, -0.7]).is_err(), "another order");
        r.set_coefficients(&[0.4], &[1.0, -0.6]).unwrap();
    }
}
