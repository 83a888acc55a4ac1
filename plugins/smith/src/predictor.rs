//! The Smith predictor's arithmetic: delay-free model, model delay, residual filter.

use multicon_control::Filter;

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

#[derive(Debug, Clone)]
pub struct SmithPredictor {
    /// B̂/Â without delay: its output now is the prediction of y d̂ samples ahead.
    model: Filter,
    /// z^-d̂ applied to the model output: the model with delay, what y should be now.
    model_delay: Filter,
    residual_filter: Filter,
    kf: f64,
    /// False until the first sample, which starts everything at rest.
    started: bool,
}

fn control_error(e: multicon_control::ControlError) -> String {
    e.to_string()
}

impl SmithPredictor {
    pub fn new(num: &[f64], den: &[f64], delay: usize, kf: f64) -> Result<SmithPredictor, String> {
        check_kf(kf)?;
        let (gf_num, gf_den) = residual_filter_coefficients(kf);
        Ok(SmithPredictor {
            model: Filter::new(num, den, 0).map_err(control_error)?,
            model_delay: Filter::new(&[1.0], &[1.0], delay).map_err(control_error)?,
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
        self.model_delay.reset(y_model, y_model);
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

    /// [started, model state, delay line state, residual filter state].
    pub fn state(&self) -> Vec<f64> {
        let mut s = vec![if self.started { 1.0 } else { 0.0 }];
        s.extend(self.model.state());
        s.extend(self.model_delay.state());
        s.extend(self.residual_filter.state());
        s
    }

    pub fn set_state(&mut self, s: &[f64]) -> Result<(), String> {
        let (n_model, n_delay) = (self.model.state_len(), self.model_delay.state_len());
        let expected = 1 + n_model + n_delay + self.residual_filter.state_len();
        if s.len() != expected {
            return Err(format!("smith state holds {expected} numbers, got {}", s.len()));
        }
        let (model, rest) = s[1..].split_at(n_model);
        let (delay, gf) = rest.split_at(n_delay);
        let mut next = self.clone();
        next.model.set_state(model).map_err(control_error)?;
        next.model_delay.set_state(delay).map_err(control_error)?;
        next.residual_filter.set_state(gf).map_err(control_error)?;
        next.started = s[0] != 0.0;
        *self = next;
        Ok(())
    }
}
