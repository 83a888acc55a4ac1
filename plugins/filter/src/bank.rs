//! n copies of one rational filter, one per element of a vector signal.

use multicon_control::Filter;

fn control_error(e: multicon_control::ControlError) -> String {
    e.to_string()
}

#[derive(Debug, Clone)]
pub struct FilterBank {
    filters: Vec<Filter>,
    /// False until the first sample, which starts every element at rest.
    started: bool,
}

impl FilterBank {
    pub fn new(num: &[f64], den: &[f64], delay: usize, n: usize) -> Result<FilterBank, String> {
        let filter = Filter::new(num, den, delay).map_err(control_error)?;
        // Each element keeps its own histories and coefficients.
        let per_filter = 2 * (delay + num.len() + den.len()) + size_of::<Filter>() / size_of::<f64>();
        multicon_sdk::limits::check_values(&format!("n = {n} filters"), n.saturating_mul(per_filter))?;
        Ok(FilterBank { filters: vec![filter; n], started: false })
    }

    /// The filter every element runs (its coefficients are normalised by den[0]).
    pub fn prototype(&self) -> &Filter {
        &self.filters[0]
    }

    pub fn len(&self) -> usize {
        self.filters.len()
    }

    /// Each element at rest at its first input: output K u(0), K = N(1)/D(1). An integrating
    /// filter has no rest at u(0) != 0 and starts from zero.
    fn start_at_rest(&mut self, u: &[f64]) {
        for (f, &ui) in self.filters.iter_mut().zip(u) {
            if let Some(gain) = f.dc_gain() {
                f.reset(ui, gain * ui);
            }
        }
        self.started = true;
    }

    pub fn step(&mut self, u: &[f64], y: &mut [f64]) {
        if !self.started {
            self.start_at_rest(u);
        }
        for ((f, &ui), yi) in self.filters.iter_mut().zip(u).zip(y) {
            *yi = f.step(ui);
        }
    }

    /// Put each element at rest with output `held[i]`, so that filtering resumes from the held
    /// output: input held/K, or 0 for an integrating filter. A filter with K = 0 cannot rest at
    /// a non-zero output; it rests at the current input `u[i]` (output 0).
    pub fn hold_at(&mut self, held: &[f64], u: &[f64]) {
        for ((f, &yi), &ui) in self.filters.iter_mut().zip(held).zip(u) {
            match f.dc_gain() {
                Some(gain) if gain != 0.0 && (yi / gain).is_finite() => f.reset(yi / gain, yi),
                Some(_) => f.reset(ui, 0.0),
                None => f.reset(0.0, yi),
            }
        }
        self.started = true;
    }

    /// New coefficients of the same orders, every element keeping its histories.
    pub fn set_coefficients(&mut self, num: &[f64], den: &[f64]) -> Result<(), String> {
        let filters = self.filters.iter().map(|f| f.with_coefficients(num, den)).collect::<Result<_, _>>();
        self.filters = filters.map_err(control_error)?;
        Ok(())
    }

    /// [started, element 0's state, element 1's state, ...].
    pub fn state(&self) -> Vec<f64> {
        let mut s = vec![if self.started { 1.0 } else { 0.0 }];
        for f in &self.filters {
            s.extend(f.state());
        }
        s
    }

    pub fn set_state(&mut self, s: &[f64]) -> Result<(), String> {
        let per = self.prototype().state_len();
        let expected = 1 + per * self.filters.len();
        if s.len() != expected {
            return Err(format!("filter state holds {expected} numbers, got {}", s.len()));
        }
        let mut next = self.clone();
        for (f, chunk) in next.filters.iter_mut().zip(s[1..].chunks_exact(per)) {
            f.set_state(chunk).map_err(control_error)?;
        }
        next.started = s[0] != 0.0;
        *self = next;
        Ok(())
    }
}
