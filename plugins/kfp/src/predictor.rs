//! The kfp ACT's working parts, apart from the ABI: the orders checked at create, the filter in
//! its two modes (time-varying on the model read every sample; steady-state on a frozen model),
//! the latched fault, and the predictions the outputs carry.

use multicon_control::mkfp::{Mkfp, MkfpFault, MkfpModel, ResidualFilter};
use multicon_control::{Dare, step_response};

/// The structural sizes, fixed at create.
#[derive(Debug, Clone, Copy)]
pub struct Orders {
    pub na: usize,
    pub nb: usize,
    pub nc: usize,
    pub delay: usize,
    pub delay_v: usize,
    pub n1: usize,
    pub n2: usize,
}

impl Orders {
    /// Check the orders and horizons.
    pub fn check(&self) -> Result<(), String> {
        if self.nb == 0 {
            return Err("nb must be at least 1: B needs a coefficient".into());
        }
        if self.nc > 0 && self.delay_v < self.delay {
            return Err(format!(
                "delay_v = {} is less than delay = {}: feedforward needs the measured disturbance to reach y no \
                 sooner than u does (section 4.4.2)",
                self.delay_v, self.delay
            ));
        }
        if self.n1 == 0 || self.n2 < self.n1 {
            return Err(format!("the horizon needs 1 <= n1 <= n2, got n1 = {}, n2 = {}", self.n1, self.n2));
        }
        Ok(())
    }

    /// The model order n = max(na, nb, nc + delay_v − delay): A padded with zeros above na
    /// (section 4.5.2), the disturbance's extra delay as leading zeros of its column.
    pub fn n(&self) -> usize {
        let feedforward = if self.nc > 0 { self.nc + self.delay_v - self.delay } else { 0 };
        self.na.max(self.nb).max(feedforward).max(1)
    }

    /// The number of states N = n + d̂ + 1.
    pub fn states(&self) -> usize {
        self.n() + self.delay + 1
    }

    /// The longest prediction any output needs: N2, and d̂ + 1 for `y_pred`.
    pub fn max_horizon(&self) -> usize {
        self.n2.max(self.delay + 1)
    }
}

/// The on-line settings.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub r1: f64,
    pub r2: f64,
    pub p0: f64,
    pub adaptive: bool,
    pub feedforward: bool,
    /// 0: d̂ + 1.
    pub gf_horizon: usize,
}

/// Check a positive, finite setting.
pub fn positive(name: &str, v: f64) -> Result<f64, String> {
    if v > 0.0 && v.is_finite() { Ok(v) } else { Err(format!("{name} must be positive and finite, got {v}")) }
}

/// Check ξ: n finite numbers not summing to zero.
pub fn check_xi(xi: &[f64], n: usize) -> Result<(), String> {
    if xi.len() != n {
        return Err(format!("xi must hold n = {n} numbers (n = max(na, nb, ...)), got {}", xi.len()));
    }
    if !xi.iter().all(|v| v.is_finite()) {
        return Err("xi must hold finite numbers".into());
    }
    if xi.iter().sum::<f64>() == 0.0 {
        return Err("xi sums to zero: C(1) = 0, so the integrating disturbance x0 never shows in y and no \
             filter can estimate it (the Riccati equation has no stabilising solution)"
            .into());
    }
    Ok(())
}

/// Why the predictor's `fault` is latched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// u, y or v was not finite: the step was skipped.
    Input,
    /// a, b or c was not finite: the last good model was kept.
    Model,
    /// The filter's new state or covariance was refused.
    Filter(MkfpFault),
}

impl Fault {
    pub fn reason(&self) -> &'static str {
        match self {
            Fault::Input => "an input (u, y or v) is not finite: the step was skipped",
            Fault::Model => "the model input (a, b or c) is not finite: the last good model is kept",
            Fault::Filter(MkfpFault::NonFiniteState) => "the state estimate would not be finite: the step was refused",
            Fault::Filter(MkfpFault::CovarianceNotPositiveDefinite) => {
                "the state covariance would not be positive semi-definite: the step was refused"
            }
        }
    }

    fn code(self) -> f64 {
        match self {
            Fault::Input => 1.0,
            Fault::Model => 2.0,
            Fault::Filter(MkfpFault::NonFiniteState) => 3.0,
            Fault::Filter(MkfpFault::CovarianceNotPositiveDefinite) => 4.0,
        }
    }

    fn from_code(code: f64) -> Option<Fault> {
        Some(match code as u8 {
            1 => Fault::Input,
            2 => Fault::Model,
            3 => Fault::Filter(MkfpFault::NonFiniteState),
            4 => Fault::Filter(MkfpFault::CovarianceNotPositiveDefinite),
            _ => return None,
        })
    }
}

/// One sample's inputs.
pub struct Inputs<'a> {
    pub u: f64,
    pub y: f64,
    pub v: f64,
    pub a: &'a [f64],
    pub b: &'a [f64],
    pub c: &'a [f64],
    pub estimator_fault: bool,
}

pub struct Predictor {
    orders: Orders,
    pub settings: Settings,
    filter: Mkfp,
    dare: Dare,
    gf: ResidualFilter,
    /// The steady mode's G_f must be computed again (its gain, model or horizon changed).
    gf_dirty: bool,
    /// Ŷ(t+j|t), j = 1..=max horizon, inputs held.
    pred: Vec<f64>,
    scratch: Vec<f64>,
    started: bool,
    /// The operating point (u, v, y) the filter started at rest at: the filter runs on the
    /// deviations from it, so that a change of the model moves the predictions by the change
    /// times the input's deviation from this point rather than times its absolute value.
    origin: [f64; 3],
    fault: Option<Fault>,
}

impl Predictor {
    /// A predictor with the model A = 1, B = 0 until the first step reads one.
    pub fn new(orders: Orders, settings: Settings, xi: Option<&[f64]>) -> Result<Predictor, String> {
        orders.check()?;
        let n = orders.n();
        let mut model = MkfpModel::new(n, orders.delay);
        if let Some(xi) = xi {
            check_xi(xi, n)?;
            model.set_xi(xi);
        }
        positive("r1", settings.r1)?;
        positive("r2", settings.r2)?;
        positive("p0", settings.p0)?;
        let predictor = Predictor {
            gf: ResidualFilter::new(&model, orders.max_horizon()).map_err(|e| e.to_string())?,
            dare: Dare::new(orders.states()),
            filter: Mkfp::new(model, settings.p0),
            pred: vec![0.0; orders.max_horizon()],
            scratch: vec![0.0; orders.states()],
            orders,
            settings,
            gf_dirty: true,
            started: false,
            origin: [0.0; 3],
            fault: None,
        };
        predictor.check_horizon(settings.gf_horizon)?;
        Ok(predictor)
    }

    pub fn orders(&self) -> &Orders {
        &self.orders
    }

    pub fn filter(&self) -> &Mkfp {
        &self.filter
    }

    /// The latched fault, if any.
    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }

    fn latch(&mut self, fault: Fault) {
        self.fault.get_or_insert(fault);
    }

    /// The horizon j of the G_f output.
    pub fn gf_horizon(&self) -> usize {
        if self.settings.gf_horizon == 0 { self.orders.delay + 1 } else { self.settings.gf_horizon }
    }

    pub fn check_horizon(&self, j: usize) -> Result<(), String> {
        let max = self.orders.max_horizon();
        if j > max {
            return Err(format!("gf_horizon = {j} is beyond max(n2, delay + 1) = {max} (0 means delay + 1)"));
        }
        Ok(())
    }

    /// One sample. `Err` only when the steady-state filter cannot be solved at the first step (a
    /// configuration the filter cannot run with); every other problem latches the fault.
    pub fn step(&mut self, inputs: &Inputs<'_>) -> Result<(), String> {
        if (self.settings.adaptive || !self.started) && !inputs.estimator_fault {
            self.read_model(inputs);
        }
        let v = if self.feeds_forward() { inputs.v } else { 0.0 };
        if !(inputs.u.is_finite() && inputs.y.is_finite() && v.is_finite()) {
            self.latch(Fault::Input);
            return Ok(());
        }
        if !self.started {
            // Start at rest at the first sample's u, v and y, P = p0 I (Σξ ≠ 0 was checked): in
            // deviations from them, the rest state is zero.
            self.origin = [inputs.u, v, inputs.y];
            self.filter.start_at_rest(0.0, 0.0, 0.0);
            self.filter.reset_covariance(self.settings.p0);
            if !self.settings.adaptive {
                self.solve_steady().map_err(|e| format!("the steady-state filter: {e}"))?;
            }
            self.started = true;
        }
        let s = self.settings;
        let [u0, v0, y0] = self.origin;
        let (u, v, y) = (inputs.u - u0, v - v0, inputs.y - y0);
        let result = if s.adaptive { self.filter.step(u, v, y, s.r1, s.r2) } else { self.filter.step_steady(u, v, y) };
        if let Err(fault) = result {
            self.latch(Fault::Filter(fault));
        }
        self.filter.predict_held(u, v, &mut self.scratch, &mut self.pred);
        self.pred.iter_mut().for_each(|p| *p += y0);
        if s.adaptive || self.gf_dirty {
            let j = self.gf_horizon();
            // The horizon is within the division's range (checked), the orders fixed.
            self.gf.compute(self.filter.model(), self.filter.gain(), j).map_err(|e| e.to_string())?;
            self.gf_dirty = false;
        }
        Ok(())
    }

    fn feeds_forward(&self) -> bool {
        self.settings.feedforward && self.orders.nc > 0
    }

    /// Take a, b (and c) into the model when all are finite; otherwise latch the fault.
    fn read_model(&mut self, inputs: &Inputs<'_>) {
        let o = self.orders;
        let (a, b, c) = (&inputs.a[..o.na], &inputs.b[..o.nb], &inputs.c[..o.nc]);
        if !a.iter().chain(b).chain(c).all(|v| v.is_finite()) {
            self.latch(Fault::Model);
            return;
        }
        let model = self.filter.model_mut();
        model.set_a(a);
        model.set_b(b);
        model.set_c(c, o.delay_v.saturating_sub(o.delay));
    }

    /// The steady-state filter of the model in use (allocation-free).
    fn solve_steady(&mut self) -> Result<(), String> {
        let s = self.settings;
        self.filter.use_steady_state(&mut self.dare, s.r1, s.r2).map_err(|e| e.to_string())?;
        self.gf_dirty = true;
        Ok(())
    }

    /// Apply new settings: in the steady mode (once started) the Riccati equation is solved
    /// again first, and the change is refused, nothing changed, when it has no solution.
    pub fn apply(&mut self, settings: Settings) -> Result<(), String> {
        positive("r1", settings.r1)?;
        positive("r2", settings.r2)?;
        positive("p0", settings.p0)?;
        self.check_horizon(settings.gf_horizon)?;
        let old = self.settings;
        self.settings = settings;
        let needs_solve =
            !settings.adaptive && self.started && (old.adaptive || old.r1 != settings.r1 || old.r2 != settings.r2);
        if needs_solve && let Err(e) = self.solve_steady() {
            self.settings = old;
            return Err(format!("the steady-state filter: {e}"));
        }
        if old.gf_horizon != settings.gf_horizon {
            self.gf_dirty = true;
        }
        Ok(())
    }

    /// A new ξ (checked); solved again at once in the steady mode, refused when that fails.
    pub fn set_xi(&mut self, xi: &[f64]) -> Result<(), String> {
        check_xi(xi, self.orders.n())?;
        let old = self.filter.model().xi().to_vec();
        self.filter.model_mut().set_xi(xi);
        if !self.settings.adaptive
            && self.started
            && let Err(e) = self.solve_steady()
        {
            self.filter.model_mut().set_xi(&old);
            return Err(format!("the steady-state filter: {e}"));
        }
        Ok(())
    }

    /// The operator's auto: clear a latched fault; after a filter fault, restart at rest with
    /// P0 at the next sample.
    pub fn clear_fault(&mut self) {
        if let Some(Fault::Filter(_)) = self.fault.take() {
            self.started = false;
        }
    }

    /// Ŷ(t+j|t) for j = 1..=max horizon, future inputs held at u(t) = U(t−1) (and v).
    pub fn predictions(&self) -> &[f64] {
        &self.pred
    }

    /// The step response s_1..s_len of the model in use into `out`.
    pub fn step_response(&self, out: &mut [f64]) {
        let m = self.filter.model();
        step_response(m.a(), m.b(), self.orders.delay, out);
    }

    /// G_f's numerator F_j and denominator C'.
    pub fn residual_filter(&self) -> (&[f64], &[f64]) {
        (self.gf.numerator(), self.gf.c_prime())
    }

    /// The lengths of G_f's numerator and denominator (fixed by the orders).
    pub fn residual_filter_shape(&self) -> (usize, usize) {
        (self.gf.numerator().len(), self.gf.c_prime().len())
    }

    /// The state to save: started, fault code, the model's a, b, c, ξ (n each), X̂ (N), P's UD
    /// factors packed in N² numbers (D on the diagonal, U above it: a restored filter goes on
    /// bit for bit; a saved P of an earlier build is read right when diagonal, refused
    /// otherwise), the gain (N), the operating point (u, v, y).
    pub fn save(&self) -> Vec<f64> {
        let m = self.filter.model();
        let mut out = vec![f64::from(u8::from(self.started)), self.fault.map_or(0.0, Fault::code)];
        let big_n = self.orders.states();
        let mut factors = vec![0.0; big_n * big_n];
        self.filter.packed_factors(&mut factors);
        for part in [m.a(), m.b(), m.c(), m.xi(), self.filter.state(), &factors, self.filter.gain(), &self.origin] {
            out.extend_from_slice(part);
        }
        out
    }

    pub fn load(&mut self, state: &[f64]) -> Result<(), String> {
        let (n, big_n) = (self.orders.n(), self.orders.states());
        let want = 2 + 4 * n + 2 * big_n + big_n * big_n + 3;
        if state.len() != want {
            return Err(format!("a kfp state of this instance's orders holds {want} numbers, got {}", state.len()));
        }
        if !state.iter().all(|v| v.is_finite()) {
            return Err("the kfp state holds a number that is not finite".into());
        }
        let fault = match state[1] {
            0.0 => None,
            code => Some(Fault::from_code(code).ok_or_else(|| format!("unknown kfp fault code {code}"))?),
        };
        let mut rest = &state[2..];
        let mut take = |k: usize| {
            let (head, tail) = rest.split_at(k);
            rest = tail;
            head
        };
        let (a, b, c, xi) = (take(n), take(n), take(n), take(n));
        let (x, factors, gain) = (take(big_n), take(big_n * big_n), take(big_n));
        let origin = take(3);
        // The one check that can still refuse, before anything changes.
        self.filter.restore(x, factors, gain).map_err(|e| {
            format!("the kfp state's covariance factors (D on the diagonal, U above it, zeros below) are not a covariance's: {e}")
        })?;
        let model = self.filter.model_mut();
        model.set_a(a);
        model.set_b(b);
        model.set_c(c, 0);
        model.set_xi(xi);
        self.origin.copy_from_slice(origin);
        self.started = state[0] != 0.0;
        self.fault = fault;
        self.gf_dirty = true;
        Ok(())
    }
}
