//! The exit pipe as a transport delay: the tank temperature's recent history, from which the
//! temperature of the water passing any thermocouple is read.
//!
//! The history is kept as the intervals over which the tank's inputs were held (with the tank
//! temperature at each interval's start), so the temperature at any past instant, on a sampling
//! instant or between two, is exact, and intervals of different lengths (a change of period)
//! need no special case.

use crate::tank::Tank;
use std::collections::VecDeque;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Tank temperature at the interval's start, °C.
    pub start: f64,
    /// Valve opening held over the interval, %.
    pub valve: f64,
    /// Inlet flow held over the interval, cm³/s.
    pub flow: f64,
    /// Inlet water temperature over the interval, °C: a later change of it must not rewrite the
    /// water already in the pipe.
    pub inlet: f64,
    /// s.
    pub duration: f64,
}

pub struct TankAndPipe {
    pub tank: Tank,
    /// Oldest first.
    history: VecDeque<Interval>,
    /// Total duration of `history`.
    span: f64,
    /// Longest lag ever asked for (the farthest thermocouple): older history is dropped.
    horizon: f64,
    /// The temperature the tank rested at before the history starts.
    rest: f64,
}

impl TankAndPipe {
    pub fn at_rest(tank: Tank, temperature: f64, horizon: f64) -> TankAndPipe {
        TankAndPipe { tank, history: VecDeque::new(), span: 0.0, horizon, rest: temperature }
    }

    /// The tank temperature now.
    pub fn temperature(&self) -> f64 {
        self.temperature_ago(0.0)
    }

    /// The tank temperature `lag` seconds ago (0 <= lag <= horizon).
    pub fn temperature_ago(&self, lag: f64) -> f64 {
        let mut end_ago = 0.0;
        for interval in self.history.iter().rev() {
            let start_ago = end_ago + interval.duration;
            if lag <= start_ago {
                let into = interval.duration - (lag - end_ago);
                let Interval { start, valve, flow, inlet, .. } = *interval;
                return self.tank.evolve_with_inlet(start, valve, flow, inlet, into);
            }
            end_ago = start_ago;
        }
        self.rest
    }

    /// Hold `valve` and `flow` for `duration` seconds.
    pub fn advance(&mut self, valve: f64, flow: f64, duration: f64) {
        let (start, inlet) = (self.temperature(), self.tank.inlet_temperature);
        self.history.push_back(Interval { start, valve, flow, inlet, duration });
        self.span += duration;
        while let Some(oldest) = self.history.front() {
            if self.span - oldest.duration <= self.horizon {
                break;
            }
            self.span -= oldest.duration;
            self.history.pop_front();
        }
    }

    /// The history, oldest first, and the rest temperature before it (for saving).
    pub fn history(&self) -> (f64, impl Iterator<Item = &Interval>) {
        (self.rest, self.history.iter())
    }

    pub fn restore(&mut self, rest: f64, history: impl IntoIterator<Item = Interval>) {
        self.rest = rest;
        self.history.clear();
        self.history.extend(history);
        self.span = self.history.iter().map(|i| i.duration).sum();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tank::OperatingPoint;

    fn line() -> TankAndPipe {
        let op = OperatingPoint {
            gain: 0.76,
            time_constant: 70.0,
            valve: 50.0,
            flow: 50.0,
            temperature: 35.0,
            inlet_temperature: 5.0,
        };
        TankAndPipe::at_rest(Tank::identified(&op).unwrap(), 35.0, 78.0)
    }

    #[test]
    fn past_temperatures_are_the_tank_trajectory_between_samples_too() {
        let mut p = line();
        for _ in 0..20 {
            p.advance(60.0, 50.0, 8.0);
        }
        // 7.6 degC more at steady state, time constant 70 s, step at t = 0; now t = 160 s.
        let exact = |t: f64| 35.0 + 7.6 * (1.0 - (-t / 70.0).exp());
        for lag in [0.0, 3.0, 8.0, 46.0, 77.9, 78.0] {
            let got = p.temperature_ago(lag);
            assert!((got - exact(160.0 - lag)).abs() < 1e-12, "lag {lag}: {got}");
        }
    }

    #[test]
    fn before_the_history_the_tank_was_at_rest_and_old_history_is_dropped() {
        let mut p = line();
        p.advance(60.0, 50.0, 8.0);
        assert_eq!(p.temperature_ago(20.0), 35.0);
        for _ in 0..100 {
            p.advance(60.0, 50.0, 8.0);
        }
        // 78 s of 8 s intervals: 10 cover it; one more may straddle the horizon.
        assert!(p.history.len() <= 11, "{}", p.history.len());
        assert!(p.span >= 78.0);
    }

    #[test]
    fn an_inlet_temperature_change_leaves_the_water_already_in_the_pipe_alone() {
        let mut p = line();
        for _ in 0..20 {
            p.advance(50.0, 50.0, 8.0);
        }
        let before: Vec<f64> = [0.0, 8.0, 46.0].iter().map(|&lag| p.temperature_ago(lag)).collect();
        p.tank.inlet_temperature = 10.0;
        let after: Vec<f64> = [0.0, 8.0, 46.0].iter().map(|&lag| p.temperature_ago(lag)).collect();
        assert_eq!(before, after);
        // From now on it acts: 5 degC more at steady state, time constant 70 s.
        p.advance(50.0, 50.0, 8.0);
        let expected = 35.0 + 5.0 * (1.0 - (-8.0f64 / 70.0).exp());
        assert!((p.temperature() - expected).abs() < 1e-12, "{}", p.temperature());
        assert_eq!(p.temperature_ago(8.0), 35.0);
    }
}
