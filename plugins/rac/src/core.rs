//! The RAC's sample: the augmented output and its filtered signals, the estimator, the control
//! law. Independent of the ABI, so the tests can drive it sample by sample.

use crate::history::History;
use crate::weights::{Filtering, Weightings};
use multicon_control::{DeadZone, Filter, Guard, ProjectionEstimator};

/// Samples kept beyond what the regressor and the filters need, replayed through new weightings
/// after an on-line change so that the filtered histories are those the new weightings would
/// have made (filters started at rest this many samples back).
pub const REPLAY: usize = 200;

/// What is fixed at create.
#[derive(Debug, Clone, PartialEq)]
pub struct Structure {
    /// k = d̂: the model delay counting the hold (the ACT's `delay` + 1).
    pub k: usize,
    /// Coefficients of F' (or of F without the integrator) and of G.
    pub nf: usize,
    pub ng: usize,
    /// The predictor's integrator F = F'Δ + T'(1) (eq. 3.5.15); off: F estimated whole (eq. 3.5.12).
    pub integrator: bool,
    /// Extra samples of positional data in the normaliser, beyond the regressor's span.
    pub norm_window: usize,
    /// Samples of initial identification in auto, and the step sequence's hold.
    pub ident_samples: usize,
}

/// What may change on line (besides the weightings).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tuning {
    pub dead_zone: DeadZone,
    /// c of eq. 3.5.22.
    pub norm_floor: f64,
    pub g0_min: f64,
    pub estimate: bool,
    pub ident_hold: usize,
    pub ident_amplitude: f64,
    pub u_min: f64,
    pub u_max: f64,
}

/// One sample's results.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sample {
    /// U(t); `None` in manual (the operator's).
    pub u: Option<f64>,
    pub z: f64,
    pub z_f: f64,
    /// R Ysp, the setpoint the law aims Z*(t+k) at (y while tracking).
    pub sp_filtered: f64,
    /// The a-priori normalised prediction error eⁿ.
    pub error: f64,
    pub norm: f64,
    pub in_dead_zone: bool,
    pub identifying: bool,
}

/// Why a sample failed: the estimator's kind makes the return to auto start afresh.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    Input(String),
    Estimator(String),
}

impl Fault {
    pub fn message(&self) -> &str {
        match self {
            Fault::Input(m) | Fault::Estimator(m) => m,
        }
    }
}

#[derive(Clone)]
struct Filters {
    /// Pn/Pd on y.
    p: Filter,
    /// Qn/Qd on the input read, U(t−1), delayed k − 1 more: Q U(t−k).
    q: Filter,
    /// 1/T' on Z and on U.
    z: Filter,
    u: Filter,
    /// Rn/Rd on the setpoint.
    r: Filter,
    filtering: Filtering,
}

impl Filters {
    fn all(&self) -> [&Filter; 5] {
        [&self.p, &self.q, &self.z, &self.u, &self.r]
    }

    fn all_mut(&mut self) -> [&mut Filter; 5] {
        [&mut self.p, &mut self.q, &mut self.z, &mut self.u, &mut self.r]
    }

    fn new(w: &Weightings, k: usize) -> Result<Filters, String> {
        let filtering = w.check()?;
        let make = |num: &[f64], den: &[f64], delay: usize| Filter::new(num, den, delay).map_err(|e| e.to_string());
        Ok(Filters {
            p: make(&w.p.num, &w.p.den, 0)?,
            q: make(&w.q.num, &w.q.den, k - 1)?,
            z: make(&filtering.td, &filtering.tn, 0)?,
            u: make(&filtering.td, &filtering.tn, 0)?,
            r: make(&w.r.num, &w.r.den, 0)?,
            filtering,
        })
    }

    /// Steady-state gain (every filter here is stable, so it exists).
    fn gain(f: &Filter) -> f64 {
        f.dc_gain().unwrap_or(1.0)
    }
}

pub struct Rac {
    pub structure: Structure,
    pub tuning: Tuning,
    weightings: Weightings,
    filters: Filters,
    /// Raw y (y[0] = Y(t)) and input read (u[0] = U(t−1)).
    y: History,
    u: History,
    /// Z, Z^f (newest Z(t)), U^f (newest U^f(t−1)).
    z: History,
    z_f: History,
    u_f: History,
    estimator: ProjectionEstimator,
    theta0: Vec<f64>,
    /// The normalised regressor (sized at create).
    x: Vec<f64>,
    last_tick: Option<u64>,
    /// Auto samples taken since create (or since a restart after an estimator fault).
    auto_samples: usize,
    ident_base: f64,
    /// The setpoint last fed to R (or y while tracking).
    last_sp: f64,
    /// Set by a failed sample; the return to auto clears it.
    pub fault: Option<Fault>,
}

impl Rac {
    pub fn new(structure: Structure, tuning: Tuning, weightings: Weightings, theta0: &[f64]) -> Result<Rac, String> {
        let Structure { k, nf, ng, .. } = structure;
        if k == 0 {
            return Err("the model delay k = d̂ must be at least 1".into());
        }
        if ng == 0 {
            return Err("G needs at least g0 (ng >= 1)".into());
        }
        if theta0.len() != nf + ng {
            return Err(format!("theta0 has {} values; nf + ng = {}", theta0.len(), nf + ng));
        }
        check_tuning(&tuning)?;
        let filters = Filters::new(&weightings, k)?;
        let guard = Guard { index: nf, min_abs: tuning.g0_min };
        let estimator =
            ProjectionEstimator::new(theta0, tuning.dead_zone, Some(guard)).map_err(|e| format!("theta0: {e}"))?;
        let len = history_len(&structure, &weightings, &filters.filtering);
        Ok(Rac {
            structure,
            tuning,
            weightings,
            filters,
            y: History::new(len, 0.0),
            u: History::new(len, 0.0),
            z: History::new(len, 0.0),
            z_f: History::new(len, 0.0),
            u_f: History::new(len, 0.0),
            estimator,
            theta0: theta0.to_vec(),
            x: vec![0.0; nf + ng],
            last_tick: None,
            auto_samples: 0,
            ident_base: 0.0,
            last_sp: 0.0,
            fault: None,
        })
    }

    pub fn theta(&self) -> &[f64] {
        self.estimator.theta()
    }

    pub fn weightings(&self) -> &Weightings {
        &self.weightings
    }

    /// New weightings: refused (nothing changed) unless every filter is stable. Once running,
    /// the filtered histories are rebuilt by replaying the raw ones through the new filters,
    /// so the law goes on from the state the new weightings would have; θ is kept (its size is
    /// fixed; the estimator adapts it to the new augmented process). Allocates.
    pub fn set_weightings(&mut self, weightings: Weightings) -> Result<(), String> {
        let mut filters = Filters::new(&weightings, self.structure.k)?;
        let needed = history_len(&self.structure, &weightings, &filters.filtering);
        if needed > self.y.len() {
            return Err(format!(
                "internal: the histories ({}) are shorter than the weightings need ({needed})",
                self.y.len()
            ));
        }
        if weightings.r == self.weightings.r {
            // The setpoint filter goes on as it was.
            filters.r = self.filters.r.clone();
        } else {
            // A new R starts at rest at the last setpoint: bumpless when the setpoint is steady.
            filters.r.reset(self.last_sp, self.last_sp * Filters::gain(&filters.r));
        }
        self.weightings = weightings;
        self.filters = filters;
        if self.last_tick.is_some() {
            self.replay();
        }
        Ok(())
    }

    pub fn set_tuning(&mut self, tuning: Tuning) -> Result<(), String> {
        check_tuning(&tuning)?;
        self.estimator.dead_zone = tuning.dead_zone;
        self.estimator.guard = Some(Guard { index: self.structure.nf, min_abs: tuning.g0_min });
        self.tuning = tuning;
        Ok(())
    }

    /// The operator's auto: after an estimator fault, start again from θ(0) with a new
    /// identification; after an input fault, go on. Either way the next sample restarts the
    /// signals at rest (the task was not stepped while faulted).
    pub fn return_to_auto(&mut self) {
        if matches!(self.fault.take(), Some(Fault::Estimator(_))) {
            self.estimator.set_theta(&self.theta0).expect("θ(0) was checked at create");
            self.auto_samples = 0;
        }
    }

    /// The state a snapshot keeps: `[last tick (NaN: none), auto samples, identification base,
    /// last setpoint, fault (0 none, 1 input, 2 estimator), θ, the raw and filtered histories
    /// (oldest first), the filters' states]`. With it an instance made with the same parameters
    /// (weightings and tuning as they are now) continues exactly.
    pub fn save(&self) -> Vec<f64> {
        let fault = match self.fault {
            None => 0.0,
            Some(Fault::Input(_)) => 1.0,
            Some(Fault::Estimator(_)) => 2.0,
        };
        let mut s = vec![
            self.last_tick.map_or(f64::NAN, |t| t as f64),
            self.auto_samples as f64,
            self.ident_base,
            self.last_sp,
            fault,
        ];
        s.extend_from_slice(self.estimator.theta());
        for h in self.histories() {
            s.extend(h.oldest_first());
        }
        for f in self.filters.all() {
            s.extend(f.state());
        }
        s
    }

    /// Restore what [`save`](Self::save) wrote; on an error nothing changes.
    pub fn load(&mut self, s: &[f64]) -> Result<(), String> {
        let n_theta = self.estimator.theta().len();
        let n_hist = self.y.len();
        let filter_lens: Vec<usize> = self.filters.all().iter().map(|f| f.state_len()).collect();
        let expected = 5 + n_theta + 5 * n_hist + filter_lens.iter().sum::<usize>();
        if s.len() != expected {
            return Err(format!("a rac state of these parameters has {expected} numbers, got {}", s.len()));
        }
        let fault = match s[4] {
            0.0 => None,
            1.0 => Some(Fault::Input("an input fault, restored from a saved state".into())),
            2.0 => Some(Fault::Estimator("an estimator fault, restored from a saved state".into())),
            other => return Err(format!("fault code {other} in a rac state")),
        };
        let mut filters = self.filters.clone();
        let mut at = 5 + n_theta + 5 * n_hist;
        for (f, len) in filters.all_mut().into_iter().zip(&filter_lens) {
            f.set_state(&s[at..at + len]).map_err(|e| format!("rac filter state: {e}"))?;
            at += len;
        }
        let mut estimator = self.estimator.clone();
        estimator.set_theta(&s[5..5 + n_theta]).map_err(|e| format!("rac θ: {e}"))?;
        let hist = &s[5 + n_theta..5 + n_theta + 5 * n_hist];
        if hist.iter().any(|v| !v.is_finite()) {
            return Err("a rac state's histories must be finite".into());
        }
        (self.filters, self.estimator, self.fault) = (filters, estimator, fault);
        for (h, values) in self.histories_mut().into_iter().zip(hist.chunks_exact(n_hist)) {
            h.set_oldest_first(values);
        }
        self.last_tick = if s[0].is_nan() { None } else { Some(s[0] as u64) };
        (self.auto_samples, self.ident_base, self.last_sp) = (s[1] as usize, s[2], s[3]);
        Ok(())
    }

    fn histories(&self) -> [&History; 5] {
        [&self.y, &self.u, &self.z, &self.z_f, &self.u_f]
    }

    fn histories_mut(&mut self) -> [&mut History; 5] {
        [&mut self.y, &mut self.u, &mut self.z, &mut self.z_f, &mut self.u_f]
    }

    /// One sample: `y` = Y(t), `u` = U(t−1) as applied, `sp` the setpoint, `auto` the loop's mode.
    /// Does not allocate.
    pub fn step(&mut self, y: f64, u: f64, sp: f64, auto: bool, tick: u64) -> Result<Sample, Fault> {
        let result = self.sample(y, u, sp, auto, tick);
        if let Err(f) = &result {
            self.fault = Some(f.clone());
        }
        result
    }

    fn sample(&mut self, y: f64, u: f64, sp: f64, auto: bool, tick: u64) -> Result<Sample, Fault> {
        if !(y.is_finite() && u.is_finite() && sp.is_finite()) {
            return Err(Fault::Input(format!("input y = {y}, u = {u} or sp = {sp} is not finite")));
        }
        let consecutive = self.last_tick.and_then(|t| t.checked_add(1)) == Some(tick);
        self.last_tick = Some(tick);
        if consecutive {
            self.advance(y, u);
        } else {
            // The first sample, or the first after a gap (the task was held): at rest here.
            self.rest_at(y, u);
        }
        let mut out = Sample { z: self.z.get(0), z_f: self.z_f.get(0), ..Sample::default() };
        self.estimate(&mut out)?;
        if !auto {
            self.track(y, &mut out);
            return Ok(out);
        }
        self.auto_samples = self.auto_samples.saturating_add(1);
        if self.auto_samples <= self.structure.ident_samples {
            if self.auto_samples == 1 {
                self.ident_base = u;
            }
            self.track(y, &mut out);
            out.identifying = true;
            out.u = Some(self.identification_input());
            return Ok(out);
        }
        out.sp_filtered = self.filters.r.step(sp);
        self.last_sp = sp;
        out.u = Some(self.control(out.sp_filtered)?);
        Ok(out)
    }

    /// Setpoint tracking: the setpoint filter rests at y, so the law starts from there.
    fn track(&mut self, y: f64, out: &mut Sample) {
        self.filters.r.reset(y, y * Filters::gain(&self.filters.r));
        self.last_sp = y;
        out.sp_filtered = y;
    }

    /// The identification sequence: steps of ±amplitude about the input at its start, each
    /// held `ident_hold` samples (Appendix 2B section 2.4).
    fn identification_input(&self) -> f64 {
        let level = (self.auto_samples - 1) / self.tuning.ident_hold.max(1);
        let sign = if level.is_multiple_of(2) { 1.0 } else { -1.0 };
        (self.ident_base + sign * self.tuning.ident_amplitude).clamp(self.tuning.u_min, self.tuning.u_max)
    }

    /// New samples in: Y(t) and U(t−1), and the signals made of them.
    fn advance(&mut self, y: f64, u: f64) {
        self.y.push(y);
        self.u.push(u);
        let f = &mut self.filters;
        self.u_f.push(f.u.step(u));
        let z = f.p.step(y) + f.q.step(u);
        self.z.push(z);
        self.z_f.push(f.z.step(z));
    }

    /// Every history and filter at rest at (y, u).
    fn rest_at(&mut self, y: f64, u: f64) {
        self.y.fill(y);
        self.u.fill(u);
        let f = &mut self.filters;
        let (p, q, t1) = (Filters::gain(&f.p), Filters::gain(&f.q), f.filtering.t1);
        f.p.reset(y, p * y);
        f.q.reset(u, q * u);
        let z = p * y + q * u;
        f.z.reset(z, z / t1);
        f.u.reset(u, u / t1);
        self.z.fill(z);
        self.z_f.fill(z / t1);
        self.u_f.fill(u / t1);
    }

    /// Rebuild Z, Z^f and U^f from the raw histories through the current filters, started at
    /// rest at the oldest raw samples.
    fn replay(&mut self) {
        let (ys, us): (Vec<f64>, Vec<f64>) = (self.y.oldest_first().collect(), self.u.oldest_first().collect());
        self.rest_at(ys[0], us[0]);
        // rest_at filled y and u with the oldest values: put the raw samples back as they come.
        for (&y, &u) in ys.iter().zip(&us).skip(1) {
            self.advance(y, u);
        }
    }

    /// The estimator's update from ψ(t) and φ(t−k) (eq. 3.5.19), normalised (eqs. 3.5.20-22).
    fn estimate(&mut self, out: &mut Sample) -> Result<(), Fault> {
        let Structure { k, nf, ng, integrator, norm_window, .. } = self.structure;
        let t1 = self.filters.filtering.t1;
        let psi = if integrator { self.z.get(0) - t1 * self.z_f.get(k) } else { self.z.get(0) };
        for i in 0..nf {
            self.x[i] = if integrator { self.z_f.delta(k + i) } else { self.z_f.get(k + i) };
        }
        for i in 0..ng {
            // ΔU^f(t−k−i); u_f holds U^f(t−1) at age 0.
            self.x[nf + i] = self.u_f.delta(k + i - 1);
        }
        let z_span = k + nf + norm_window;
        let u_span = k + ng + norm_window;
        let mut n = self.tuning.norm_floor;
        for age in 0..=z_span {
            n = n.max(self.z.get(age).abs());
        }
        for age in 0..u_span {
            n = n.max(self.u.get(age).abs());
        }
        for v in &mut self.x {
            *v /= n;
        }
        out.norm = n;
        if !self.tuning.estimate {
            out.error = psi / n - self.estimator.predict(&self.x);
            out.in_dead_zone = true;
            return Ok(());
        }
        let update =
            self.estimator.update(psi / n, &self.x).map_err(|e| Fault::Estimator(format!("estimator: {e}")))?;
        out.error = update.error;
        out.in_dead_zone = update.zeta2 == 0.0;
        Ok(())
    }

    /// Eq. 3.5.18 solved for ΔU^f(t), then U(t) = T' U^f(t), clamped.
    fn control(&mut self, r: f64) -> Result<f64, Fault> {
        let Structure { nf, integrator, .. } = self.structure;
        let theta = self.estimator.theta();
        let (f, g) = theta.split_at(nf);
        let Filtering { tn, td, t1 } = &self.filters.filtering;
        let mut rest = if integrator { t1 * self.z_f.get(0) } else { 0.0 };
        for (i, fi) in f.iter().enumerate() {
            rest += fi * if integrator { self.z_f.delta(i) } else { self.z_f.get(i) };
        }
        for (i, gi) in g.iter().enumerate().skip(1) {
            // ΔU^f(t−i) = U^f(t−i) − U^f(t−i−1), ages i − 1 and i.
            rest += gi * self.u_f.delta(i - 1);
        }
        let g0 = g[0];
        if g0.is_nan() || g0.abs() < self.tuning.g0_min {
            return Err(Fault::Estimator(format!(
                "g0 = {g0} is below g0_min = {}: the control law cannot divide by it",
                self.tuning.g0_min
            )));
        }
        let uf_now = self.u_f.get(0) + (r - rest) / g0;
        let mut acc = tn[0] * uf_now;
        for (i, c) in tn.iter().enumerate().skip(1) {
            acc += c * self.u_f.get(i - 1);
        }
        for (i, c) in td.iter().enumerate().skip(1) {
            acc -= c * self.u.get(i - 1);
        }
        let u = acc / td[0];
        if !u.is_finite() {
            return Err(Fault::Estimator(format!("the control law gave U = {u} (g0 = {g0})")));
        }
        Ok(u.clamp(self.tuning.u_min, self.tuning.u_max))
    }
}

fn check_tuning(t: &Tuning) -> Result<(), String> {
    t.dead_zone.check().map_err(|e| e.to_string())?;
    if !(t.norm_floor.is_finite() && t.norm_floor > 0.0) {
        return Err(format!("norm_floor (c of eq. 3.5.22) must be positive and finite, got {}", t.norm_floor));
    }
    if !(t.g0_min.is_finite() && t.g0_min >= 0.0) {
        return Err(format!("g0_min must be finite and >= 0, got {}", t.g0_min));
    }
    if !t.ident_amplitude.is_finite() || t.ident_hold == 0 {
        return Err("ident_amplitude must be finite and ident_hold at least 1".into());
    }
    if t.u_min.is_nan() || t.u_max.is_nan() || t.u_min > t.u_max {
        return Err(format!("limits must satisfy u_min <= u_max, got u_min = {}, u_max = {}", t.u_min, t.u_max));
    }
    Ok(())
}

/// Samples every history keeps: the regressor's and the normaliser's span, the filters' orders,
/// and the replay.
fn history_len(s: &Structure, w: &Weightings, f: &Filtering) -> usize {
    let span = s.k + s.nf.max(s.ng) + s.norm_window + 2;
    let orders = [w.p.num.len(), w.p.den.len(), w.q.num.len() + s.k, w.q.den.len(), f.tn.len(), f.td.len()];
    span.max(orders.into_iter().max().unwrap_or(1)) + REPLAY
}
