//! The continuous plant sampled at one period: its ZOH model and the filter that simulates it.

use multicon_control::{ContinuousTf, DiscreteTf, Filter};

pub struct SampledPlant {
    /// G(z): from the controller's output at t_k (held over [t_k, t_k+1)) to the measurement.
    model: DiscreteTf,
    /// z·G(z), run on the plugin's input (the value held over the interval that just ended).
    filter: Filter,
}

impl SampledPlant {
    pub fn new(plant: &ContinuousTf, dead_time: f64, period: f64) -> Result<SampledPlant, String> {
        let model = plant.discretize_zoh(dead_time, period).map_err(|e| e.to_string())?;
        let filter = one_tick_ahead(&model)?;
        Ok(SampledPlant { model, filter })
    }

    pub fn period(&self) -> f64 {
        self.model.ts()
    }

    pub fn model(&self) -> &DiscreteTf {
        &self.model
    }

    /// Feed the input held over the interval that just ended; returns the output now.
    pub fn advance(&mut self, u: f64) -> f64 {
        self.filter.step(u)
    }

    /// Put the plant at rest: all past inputs `u`, all past outputs `y`.
    pub fn rest_at(&mut self, u: f64, y: f64) {
        self.filter.reset(u, y);
    }

    pub fn state(&self) -> Vec<f64> {
        self.filter.state()
    }

    pub fn state_len(&self) -> usize {
        self.filter.state_len()
    }

    pub fn set_state(&mut self, state: &[f64]) -> Result<(), String> {
        self.filter.set_state(state).map_err(|e| e.to_string())
    }
}

/// z·G(z): the response of G to an input that arrives one tick late. Realisable because the
/// measurement at t_k depends only on inputs held before t_k: either G has a whole sample of
/// delay to give back, or its leading numerator coefficient (the hold's lag) is zero.
fn one_tick_ahead(g: &DiscreteTf) -> Result<Filter, String> {
    let (num, den) = (g.num(), g.den());
    let filter = if g.delay() > 0 {
        Filter::new(num, den, g.delay() - 1)
    } else if num[0] == 0.0 {
        let rest = if num.len() > 1 { &num[1..] } else { &[0.0][..] };
        Filter::new(rest, den, 0)
    } else {
        return Err("the sampled plant has direct feedthrough (a biproper transfer function without dead time): \
             its output at t_k would depend on the input applied at t_k"
            .into());
    };
    filter.map_err(|e| e.to_string())
}

/// `g` as a transfer-function value: the delay folded into the numerator as leading zeros.
pub fn folded_model(g: &DiscreteTf) -> Vec<f64> {
    multicon_sdk::transfer_function_data(&g.folded_num(), g.den(), g.ts())
}
