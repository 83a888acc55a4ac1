//! The Smith predictor's arithmetic: delay-free model, model delay, residual filter.

use multicon_control::Filter;
use std::collections::VecDeque;

/// One sample's results.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// ŷ(t + d̂ | t) = B̂/Â u(t) + G_f r(t).
    pub y_pred: f64,
    /// r(t) = y(t) - B̂/Â z^-d̂ u(t).
    pub residual: f64,
}

/// The exponential residual filter G_f = (1 - kf)/(1 - kf z^-1) as (num, den).
pub fn residual_filter_coefficients(kf: f64) -> ([f64; 1], [f64; 2]) {
    ([1.0 - kf], [1.0, -kf])
}

pub fn check_kf(kf: f64) -> Result<(), String> {
    if (0.0..1.0).contains(&kf) { Ok(()) } else { Err(format!("kf must satisfy 0 <= kf < 1, got {kf}")) }
}

/// z^-d on a signal, with d changeable up to a fixed maximum: the last `max + 1` values are
/// kept, so a new d reads the signal's true past at once.
#[derive(Debug, Clone)]
pub struct DelayLine {
    /// Oldest first; always `max + 1` values, the newest last.
    past: VecDeque<f64>,
    delay: usize,
}

impl DelayLine {
    pub fn new(delay: usize, max: usize) -> Result<DelayLine, String> {
        check_delay(delay, max)?;
        multicon_sdk::limits::check_values(&format!("max_delay = {max} samples"), max.saturating_add(1))?;
        Ok(DelayLine { past: VecDeque::from(vec![0.0; max + 1]), delay })
    }

    pub fn max(&self) -> usize {
        self.past.len() - 1
    }

    pub fn set_delay(&mut self, delay: usize) -> Result<(), String> {
        check_delay(delay, self.max())?;
        self.delay = delay;
        Ok(())
    }

    /// A signal that has been `value` for ever.
    pub fn reset(&mut self, value: f64) {
        self.past.iter_mut().for_each(|v| *v = value);
    }

    /// Take this sample's value; return the one `delay` samples ago.
    pub fn step(&mut self, x: f64) -> f64 {
        self.past.pop_front();
        self.past.push_back(x);
        self.past[self.past.len() - 1 - self.delay]
    }
}

fn check_delay(delay: usize, max: usize) -> Result<(), String> {
    if delay <= max { Ok(()) } else { Err(format!("delay {delay} exceeds max_delay {max}")) }
}

#[derive(Debug, Clone)]
pub struct SmithPredictor {
    /// B̂/Â without delay: its output now is the prediction of y d̂ samples ahead.
    model: Filter,
    /// z^-d̂ applied to the model output: the model with delay, what y should be now.
    model_delay: DelayLine,
    residual_filter: Filter,
    kf: f64,
    /// False until the first sample, which starts everything at rest.
    started: bool,
}

fn control_error(e: multicon_control::ControlError) -> String {
    e.to_string()
}

impl SmithPredictor {
    /// `max_delay`: the largest model delay `set_delay` may set later.
    pub fn new(num: &[f64], den: &[f64], delay: usize, max_delay: usize, kf: f64) -> Result<SmithPredictor, String> {
        check_kf(kf)?;
        let (gf_num, gf_den) = residual_filter_coefficients(kf);
        Ok(SmithPredictor {
            model: Filter::new(num, den, 0).map_err(control_error)?,
            model_delay: DelayLine::new(delay, max_delay)?,
            residual_filter: Filter::new(&gf_num, &gf_den, 0).map_err(control_error)?,
            kf,
            started: false,
        })
    }

    pub fn kf(&self) -> f64 {
        self.kf
    }

    /// Put the model at the steady state of the first input u0 (output K̂ u0, or y0 for an
    /// integrating model) and the residual filter at the first residual, so that the first
    /// prediction equals the first measurement.
    fn start_at_rest(&mut self, u0: f64, y0: f64) {
        let y_model = self.model.dc_gain().map_or(y0, |gain| gain * u0);
        self.model.reset(u0, y_model);
        self.model_delay.reset(y_model);
        let r0 = y0 - y_model;
        self.residual_filter.reset(r0, r0);
        self.started = true;
    }

    pub fn step(&mut self, u: f64, y: f64) -> Prediction {
        if !self.started {
            self.start_at_rest(u, y);
        }
        let y_free = self.model.step(u);
        let residual = y - self.model_delay.step(y_free);
        let y_pred = y_free + self.residual_filter.step(residual);
        Prediction { y_pred, residual }
    }

    /// Change kf on line; the filter keeps its last residual and output, so the filtered
    /// residual moves on continuously.
    pub fn set_kf(&mut self, kf: f64) -> Result<(), String> {
        check_kf(kf)?;
        let (num, den) = residual_filter_coefficients(kf);
        let mut filter = Filter::new(&num, &den, 0).map_err(control_error)?;
        filter.set_state(&self.residual_filter.state()).map_err(control_error)?;
        self.residual_filter = filter;
        self.kf = kf;
        Ok(())
    }

    /// Change the model's coefficients (same orders) on line, keeping its histories.
    pub fn set_model(&mut self, num: &[f64], den: &[f64]) -> Result<(), String> {
        self.model = self.model.with_coefficients(num, den).map_err(control_error)?;
        Ok(())
    }

    /// Change the model delay on line (the thesis's `pd`): the model with delay reads the
    /// delay-free model output `delay` samples back, which the delay line holds.
    pub fn set_delay(&mut self, delay: usize) -> Result<(), String> {
        self.model_delay.set_delay(delay)
    }

    /// [started, model state, the delay-free model's last max_delay + 1 outputs, residual
    /// filter state].
    pub fn state(&self) -> Vec<f64> {
        let mut s = vec![if self.started { 1.0 } else { 0.0 }];
        s.extend(self.model.state());
        s.extend(self.model_delay.past.iter());
        s.extend(self.residual_filter.state());
        s
    }

    pub fn set_state(&mut self, s: &[f64]) -> Result<(), String> {
        let (n_model, n_delay) = (self.model.state_len(), self.model_delay.past.len());
        let expected = 1 + n_model + n_delay + self.residual_filter.state_len();
        if s.len() != expected {
            return Err(format!("smith state holds {expected} numbers, got {}", s.len()));
        }
        let (model, rest) = s[1..].split_at(n_model);
        let (delay, gf) = rest.split_at(n_delay);
        let mut next = self.clone();
        next.model.set_state(model).map_err(control_error)?;
        next.model_delay.past = delay.iter().copied().collect();
        next.residual_filter.set_state(gf).map_err(control_error)?;
        next.started = s[0] != 0.0;
        *self = next;
        Ok(())
    }
}
