//! `rls`: the thesis's `parest` (sections 3.2–3.3, 3.5.5, 4.3; Appendix 2C), an on-line
//! estimator of the adaptive ACTs' model (docs/adaptive.md)
//!
//! ```text
//! A(z^-1) y(t) = z^-d B(z^-1) u(t) + z^-dv C(z^-1) v(t) + T(z^-1)/Δ e(t)      u(t) = U(t−1)
//! ```
//!
//! by recursive least squares on Δ/T-filtered data: y^f(t) = θᵀφ(t) + e(t) with
//! φ(t) = [−y^f(t−1…t−na), u^f(t−d…t−d−nb+1), v^f(t−dv…t−dv−nc+1)], θ = [a, b, c]. The
//! robustness features of the thesis, each switchable: the covariance in Bierman's UDU factors
//! (or plain), constant / Ydstie's variable (Σ) / constant-trace forgetting, a trace bound
//! (anti-windup), covariance resetting, Cluett's normalisation, the dead-zone with lower (noise)
//! and upper (outlier) bounds, outliers kept out of later regressors. The mathematics is
//! `multicon_control::estimation`; the user's page is docs/estimation.md.
//!
//! Faults (a non-finite input or regressor; a covariance no longer positive definite or with a
//! trace past `trace_fault`) set `fault` and freeze θ, latched until the loop goes to auto or
//! `estimate` is switched off and on; after a covariance fault the estimator restarts from P0.
//! Estimation goes on in manual: an operator's moves are excitation too.

#[cfg(test)]
mod tests;

use multicon_control::estimation::{
    ArxEstimator, ArxStructure, DEFAULT_LAMBDA_MIN, DEFAULT_TRACE_FAULT, DEFAULT_TRACE_MAX, DataFilter, DeadZone,
    Factorization, Fault, Forgetting, Outcome, RlsSettings,
};
use multicon_sdk::{Act, Log, Mode, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port};

const PORTS: &[PortSpec] = &[
    PortSpec::input("u", Shape::scalar())
        .describe("process input held over the last period, U(t-1): the plant's valve_applied (or a filter's output)"),
    PortSpec::input("y", Shape::scalar()).describe("measured process output (or a filter's output)"),
    PortSpec::input("v", Shape::scalar())
        .default(&[0.0])
        .describe("measured disturbance held over the last period (used when nc > 0)"),
    PortSpec::output("a", Shape::vector(0)).describe("estimated A(z^-1) = 1 + a1 z^-1 + ...: [a1, ..., a_na]"),
    PortSpec::output("b", Shape::vector(0)).describe("estimated B(z^-1) = b1 + b2 z^-1 + ...: [b1, ..., b_nb]"),
    PortSpec::output("c", Shape::vector(0))
        .describe("estimated disturbance polynomial C(z^-1) = c1 + c2 z^-1 + ...: [c1, ..., c_nc] ([0] when nc = 0)"),
    PortSpec::output("theta", Shape::vector(0)).describe("the estimate [a, b, c]"),
    PortSpec::output("model", Shape::transfer_function(0, 0))
        .describe("z^-(d+1) B/A from the controller's output U to y (as a plant's model output)"),
    PortSpec::output("error", Shape::scalar())
        .describe("a-priori prediction error of the filtered y (with T = 1: the one-step prediction error of y)"),
    PortSpec::output("trace", Shape::scalar()).describe("trace of the covariance P"),
    PortSpec::output("lambda", Shape::scalar()).describe("forgetting factor applied this sample (1: P not updated)"),
    PortSpec::output("dead_zone", Shape::flag()).describe("the dead-zone held this sample's update (either bound)"),
    PortSpec::output("outlier", Shape::flag())
        .describe("this sample was past db_h: not learnt from, kept out of the regressor"),
    PortSpec::output("estimating", Shape::flag()).describe("estimation on and no fault latched"),
    PortSpec::output("fault", Shape::flag())
        .describe("the estimate is frozen: bad data or covariance (cleared by auto)"),
    PortSpec::parameter("na", Shape::scalar()).default(&[1.0]).fixed().describe("number of a coefficients"),
    PortSpec::parameter("nb", Shape::scalar()).default(&[1.0]).fixed().describe("number of b coefficients"),
    PortSpec::parameter("delay", Shape::scalar())
        .unit("samples")
        .default(&[0.0])
        .fixed()
        .describe("d: dead time in samples beyond the hold's one"),
    PortSpec::parameter("nc", Shape::scalar())
        .default(&[0.0])
        .fixed()
        .describe("number of coefficients of the measured disturbance v (0: no v)"),
    PortSpec::parameter("delay_v", Shape::scalar())
        .unit("samples")
        .default(&[0.0])
        .fixed()
        .describe("dv: the disturbance's delay, as d for u"),
    PortSpec::parameter("a0", Shape::vector(0)).fixed().describe("initial a (na values; empty: zeros)"),
    PortSpec::parameter("b0", Shape::vector(0)).fixed().describe("initial b (nb values; empty: zeros)"),
    PortSpec::parameter("c0", Shape::vector(0)).fixed().describe("initial c (nc values; empty: zeros)"),
    PortSpec::parameter("p0", Shape::scalar())
        .default(&[10.0])
        .describe("P0 = p0 I: initial covariance, and what resets and covariance faults restart from (thesis 10)"),
    PortSpec::parameter("forgetting", Shape::scalar())
        .default(&[1.0])
        .describe("0: constant lambda_constant, 1: Ydstie's variable forgetting (sigma), 2: constant trace"),
    PortSpec::parameter("lambda_constant", Shape::scalar())
        .default(&[1.0])
        .describe("constant forgetting factor, 0 < lambda <= 1"),
    PortSpec::parameter("sigma", Shape::scalar())
        .default(&[100.0])
        .describe("Ydstie's Sigma: lambda = 1 - e^2/(sigma (1 + x'Px)) (thesis 100)"),
    PortSpec::parameter("lambda_min", Shape::scalar())
        .default(&[DEFAULT_LAMBDA_MIN])
        .describe("lower bound of the variable policies' lambda, 0 < lambda_min <= 1"),
    PortSpec::parameter("trace_target", Shape::scalar())
        .default(&[0.0])
        .describe("trace kept by constant-trace forgetting (0: trace P0)"),
    PortSpec::parameter("trace_max", Shape::scalar())
        .default(&[DEFAULT_TRACE_MAX])
        .describe("upper bound on trace P: forgetting is held back there (0: no bound)"),
    PortSpec::parameter("trace_reset", Shape::scalar())
        .default(&[0.0])
        .describe("covariance resetting: trace P below this -> P0 (0: off)"),
    PortSpec::parameter("trace_fault", Shape::scalar())
        .default(&[DEFAULT_TRACE_FAULT])
        .describe("a trace above this is a fault"),
    PortSpec::parameter("normalize", Shape::flag())
        .default(&[1.0])
        .describe("Cluett's normalisation: estimate on phi/n, n = max(max|phi_i|, norm_c)"),
    PortSpec::parameter("norm_c", Shape::scalar())
        .default(&[1.0])
        .describe("the normalisation's floor c > 0 (thesis 1)"),
    PortSpec::parameter("dead_zone_on", Shape::flag())
        .default(&[1.0])
        .describe("the dead-zone (db_l, db_h) on the normalised error"),
    PortSpec::parameter("db_l", Shape::scalar())
        .default(&[0.1])
        .describe("|e^n| <= db_l: no update, P untouched (thesis 0.1)"),
    PortSpec::parameter("db_h", Shape::scalar())
        .default(&[1000.0])
        .describe("|e^n| > db_h: an outlier, not learnt from (thesis 1000)"),
    PortSpec::parameter("outlier_limit", Shape::scalar())
        .default(&[3.0])
        .describe("consecutive outliers rejected before the next is taken for a real change"),
    PortSpec::parameter("udu", Shape::flag())
        .default(&[1.0])
        .fixed()
        .describe("covariance as Bierman's U D U' factors (off: the plain matrix)"),
    PortSpec::parameter("t_filter", Shape::vector(0))
        .default(&[1.0])
        .fixed()
        .describe("T(z^-1) of the data filter Delta/T, ascending powers of z^-1 ([1]: Delta only)"),
    PortSpec::parameter("prefiltered", Shape::flag())
        .default(&[0.0])
        .fixed()
        .describe("u, y and v are already Delta/T-filtered (filter instances): no filtering here"),
    PortSpec::parameter("estimate", Shape::flag())
        .default(&[1.0])
        .describe("estimation on; off then on clears a fault"),
];

const IN_U: usize = port(PORTS, Role::Input, "u");
const IN_Y: usize = port(PORTS, Role::Input, "y");
const IN_V: usize = port(PORTS, Role::Input, "v");
const OUT_A: usize = port(PORTS, Role::Output, "a");
const OUT_B: usize = port(PORTS, Role::Output, "b");
const OUT_C: usize = port(PORTS, Role::Output, "c");
const OUT_THETA: usize = port(PORTS, Role::Output, "theta");
const OUT_MODEL: usize = port(PORTS, Role::Output, "model");
const OUT_ERROR: usize = port(PORTS, Role::Output, "error");
const OUT_TRACE: usize = port(PORTS, Role::Output, "trace");
const OUT_LAMBDA: usize = port(PORTS, Role::Output, "lambda");
const OUT_DEAD_ZONE: usize = port(PORTS, Role::Output, "dead_zone");
const OUT_OUTLIER: usize = port(PORTS, Role::Output, "outlier");
const OUT_ESTIMATING: usize = port(PORTS, Role::Output, "estimating");
const OUT_FAULT: usize = port(PORTS, Role::Output, "fault");

/// Port-table indices, for `port_shape` (outputs) and `set_param` (parameters).
const PORT_A: usize = table_index(Role::Output, OUT_A);
const PORT_B: usize = table_index(Role::Output, OUT_B);
const PORT_C: usize = table_index(Role::Output, OUT_C);
const PORT_THETA: usize = table_index(Role::Output, OUT_THETA);
const PORT_MODEL: usize = table_index(Role::Output, OUT_MODEL);
const PORT_P0: usize = port(PORTS, Role::Parameter, "p0");
const PORT_FORGETTING: usize = port(PORTS, Role::Parameter, "forgetting");
const PORT_LAMBDA: usize = port(PORTS, Role::Parameter, "lambda_constant");
const PORT_SIGMA: usize = port(PORTS, Role::Parameter, "sigma");
const PORT_LAMBDA_MIN: usize = port(PORTS, Role::Parameter, "lambda_min");
const PORT_TRACE_TARGET: usize = port(PORTS, Role::Parameter, "trace_target");
const PORT_TRACE_MAX: usize = port(PORTS, Role::Parameter, "trace_max");
const PORT_TRACE_RESET: usize = port(PORTS, Role::Parameter, "trace_reset");
const PORT_TRACE_FAULT: usize = port(PORTS, Role::Parameter, "trace_fault");
const PORT_NORMALIZE: usize = port(PORTS, Role::Parameter, "normalize");
const PORT_NORM_C: usize = port(PORTS, Role::Parameter, "norm_c");
const PORT_DEAD_ZONE: usize = port(PORTS, Role::Parameter, "dead_zone_on");
const PORT_DB_L: usize = port(PORTS, Role::Parameter, "db_l");
const PORT_DB_H: usize = port(PORTS, Role::Parameter, "db_h");
const PORT_OUTLIER_LIMIT: usize = port(PORTS, Role::Parameter, "outlier_limit");
const PORT_ESTIMATE: usize = port(PORTS, Role::Parameter, "estimate");

/// The index in the whole port table of the `k`-th port of `role`.
const fn table_index(role: Role, k: usize) -> usize {
    let mut i = 0;
    let mut seen = 0;
    while i < PORTS.len() {
        if PORTS[i].role as u32 == role as u32 {
            if seen == k {
                return i;
            }
            seen += 1;
        }
        i += 1;
    }
    panic!("no such port")
}

/// The knobs as given (parameter values), from which the estimator's settings are built.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Knobs {
    p0: f64,
    forgetting: f64,
    lambda: f64,
    sigma: f64,
    lambda_min: f64,
    trace_target: f64,
    trace_max: f64,
    trace_reset: f64,
    trace_fault: f64,
    normalize: bool,
    norm_c: f64,
    dead_zone: bool,
    db_l: f64,
    db_h: f64,
    udu: bool,
}

impl Knobs {
    fn from_params(params: &Params<'_>) -> Result<Knobs, String> {
        Ok(Knobs {
            p0: params.scalar("p0")?,
            forgetting: params.scalar("forgetting")?,
            lambda: params.scalar("lambda_constant")?,
            sigma: params.scalar("sigma")?,
            lambda_min: params.scalar("lambda_min")?,
            trace_target: params.scalar("trace_target")?,
            trace_max: params.scalar("trace_max")?,
            trace_reset: params.scalar("trace_reset")?,
            trace_fault: params.get("trace_fault")?.scalar(),
            normalize: params.flag("normalize")?,
            norm_c: params.scalar("norm_c")?,
            dead_zone: params.flag("dead_zone_on")?,
            db_l: params.scalar("db_l")?,
            db_h: params.get("db_h")?.scalar(),
            udu: params.flag("udu")?,
        })
    }

    /// The settings for `n` parameters, checked; the error names the parameter.
    fn settings(&self, n: usize) -> Result<RlsSettings, String> {
        let off_if_zero = |v: f64| (v != 0.0).then_some(v);
        let forgetting = match self.forgetting {
            0.0 => Forgetting::Constant { lambda: self.lambda },
            1.0 => Forgetting::Ydstie { sigma: self.sigma, lambda_min: self.lambda_min },
            2.0 => Forgetting::ConstantTrace {
                target: if self.trace_target == 0.0 { n as f64 * self.p0 } else { self.trace_target },
                lambda_min: self.lambda_min,
            },
            other => {
                return Err(format!(
                    "forgetting must be 0 (constant), 1 (Ydstie's variable) or 2 (constant trace), got {other}"
                ));
            }
        };
        let settings = RlsSettings {
            p0: self.p0,
            factorization: if self.udu { Factorization::Udu } else { Factorization::Plain },
            forgetting,
            trace_max: off_if_zero(self.trace_max),
            trace_reset: off_if_zero(self.trace_reset),
            trace_fault: self.trace_fault,
            normalization: self.normalize.then_some(self.norm_c),
            dead_zone: self.dead_zone.then_some(DeadZone { lower: self.db_l, upper: self.db_h }),
        };
        settings.check(n).map_err(|e| e.to_string())?;
        Ok(settings)
    }
}

pub struct Rls {
    est: ArxEstimator,
    knobs: Knobs,
    estimate: bool,
    /// The fault already reported, so a latched fault is logged once.
    reported: Option<Fault>,
}

/// An initial part of θ: `len` values, or zeros when the parameter is empty.
fn initial(params: &Params<'_>, name: &str, len: usize) -> Result<Vec<f64>, String> {
    match params.vector(name)? {
        [] => Ok(vec![0.0; len]),
        v if v.len() == len => Ok(v.to_vec()),
        v => Err(format!("{name} needs {len} values (the order given), got {}", v.len())),
    }
}

impl Act for Rls {
    const INFO: PluginInfo = PluginInfo {
        name: "rls",
        version: env!("CARGO_PKG_VERSION"),
        description: "Recursive least-squares estimator of A y = z^-d B u + z^-dv C v on Delta/T data (thesis parest): \
                      UDU, forgetting policies, trace bound, normalisation, dead-zone, outlier guard, faults",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
        let structure = ArxStructure {
            na: params.count("na")?,
            nb: params.count("nb")?,
            delay: params.count("delay")?,
            nc: params.count("nc")?,
            delay_v: params.count("delay_v")?,
        };
        if structure.nb == 0 {
            return Err("nb must be at least 1: the model needs an input".into());
        }
        // P is n × n for n = na + nb + nc parameters (a few copies); the histories span the delays.
        let n = structure.na.saturating_add(structure.nb).saturating_add(structure.nc);
        multicon_sdk::limits::check_values(
            &format!("{n} parameters' covariance"),
            n.saturating_mul(n).saturating_mul(8),
        )?;
        let span = structure.delay.max(structure.delay_v).saturating_add(n);
        multicon_sdk::limits::check_values(&format!("a history of {span} samples"), span.saturating_mul(16))?;
        let theta0 = [
            initial(params, "a0", structure.na)?,
            initial(params, "b0", structure.nb)?,
            initial(params, "c0", structure.nc)?,
        ]
        .concat();
        let knobs = Knobs::from_params(params)?;
        let settings = knobs.settings(structure.len())?;
        let filter = if params.flag("prefiltered")? {
            DataFilter::None
        } else {
            DataFilter::BandPass(params.vector("t_filter")?.to_vec())
        };
        let limit = outlier_limit(params.get("outlier_limit")?.scalar())?;
        let est = ArxEstimator::new(structure, filter, &theta0, settings, limit).map_err(|e| e.to_string())?;
        Ok(Rls { est, knobs, estimate: params.flag("estimate")?, reported: None })
    }

    fn port_shape(&self, port: usize) -> Option<Shape> {
        let s = self.est.structure();
        let len = |n: usize| Shape::vector(n as u32);
        match port {
            PORT_A => Some(len(s.na)),
            PORT_B => Some(len(s.nb)),
            // A vector port has at least one element: nc = 0 shows [0].
            PORT_C => Some(len(s.nc.max(1))),
            PORT_THETA => Some(len(s.len())),
            PORT_MODEL => Some(Shape::transfer_function((s.delay + 1 + s.nb) as u32, (s.na + 1) as u32)),
            _ => None,
        }
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let (u, y) = (ctx.scalar(IN_U), ctx.scalar(IN_Y));
        let v = if self.est.structure().nc > 0 { ctx.scalar(IN_V) } else { 0.0 };
        let update = self.est.step(y, u, v, self.estimate);
        let fault = self.est.fault();
        if fault.is_some() && fault != self.reported {
            let reason = fault.map(|f| f.to_string()).unwrap_or_default();
            ctx.log.warn(&format!("estimate frozen: {reason} (inputs u = {u}, y = {y}, v = {v}); auto clears it"));
        }
        self.reported = fault;
        self.write_estimate(ctx);
        if update.error.is_finite() {
            ctx.set(OUT_ERROR, update.error);
        }
        ctx.set(OUT_TRACE, self.est.rls().trace());
        ctx.set(OUT_LAMBDA, update.lambda);
        let flag = |b: bool| f64::from(u8::from(b));
        ctx.set(OUT_DEAD_ZONE, flag(matches!(update.outcome, Outcome::DeadZone | Outcome::Outlier)));
        ctx.set(OUT_OUTLIER, flag(update.outcome == Outcome::Outlier));
        ctx.set(OUT_ESTIMATING, flag(self.estimate && fault.is_none()));
        ctx.set(OUT_FAULT, flag(fault.is_some()));
        Ok(())
    }

    /// Auto clears a latched fault (docs/adaptive.md, "Faults").
    fn set_mode(&mut self, mode: Mode, ctx: &mut StepContext<'_>) -> Result<(), String> {
        if mode == Mode::Auto && self.est.fault().is_some() {
            self.est.clear_fault();
            self.reported = None;
            ctx.log.info("fault cleared by auto: estimating again");
        }
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        let v = value.scalar();
        let mut knobs = self.knobs;
        match port {
            PORT_P0 => knobs.p0 = v,
            PORT_FORGETTING => knobs.forgetting = v,
            PORT_LAMBDA => knobs.lambda = v,
            PORT_SIGMA => knobs.sigma = v,
            PORT_LAMBDA_MIN => knobs.lambda_min = v,
            PORT_TRACE_TARGET => knobs.trace_target = v,
            PORT_TRACE_MAX => knobs.trace_max = v,
            PORT_TRACE_RESET => knobs.trace_reset = v,
            PORT_TRACE_FAULT => knobs.trace_fault = v,
            PORT_NORMALIZE => knobs.normalize = value.flag(),
            PORT_NORM_C => knobs.norm_c = v,
            PORT_DEAD_ZONE => knobs.dead_zone = value.flag(),
            PORT_DB_L => knobs.db_l = v,
            PORT_DB_H => knobs.db_h = v,
            PORT_OUTLIER_LIMIT => {
                self.est.set_outlier_limit(outlier_limit(v)?);
                return Ok(());
            }
            PORT_ESTIMATE => {
                let on = value.flag();
                if on && !self.estimate {
                    self.est.clear_fault();
                    self.reported = None;
                }
                self.estimate = on;
                return Ok(());
            }
            _ => return Err(format!("parameter '{}' cannot be changed on line", PORTS[port].name)),
        }
        let settings = knobs.settings(self.est.theta().len())?;
        self.est.set_settings(settings).map_err(|e| e.to_string())?;
        self.knobs = knobs;
        Ok(())
    }

    /// State: [`ArxEstimator::state`] (θ, U and D or P, the filter and regressor histories, the
    /// outlier run, the fault) as little-endian f64.
    fn save_state(&self) -> Vec<u8> {
        multicon_sdk::state_to_bytes(&self.est.state())
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let state = multicon_sdk::state_from_bytes(bytes, "rls")?;
        self.est.set_state(&state).map_err(|e| format!("rls state: {e}"))?;
        self.reported = self.est.fault();
        Ok(())
    }
}

impl Rls {
    /// a, b, c, θ and the model z^-(d+1) B/A (numerator [0; d+1] ++ b, denominator [1] ++ a).
    fn write_estimate(&self, ctx: &mut StepContext<'_>) {
        let (a, b, c) = self.est.coefficients();
        ctx.output(OUT_A).copy_from_slice(a);
        ctx.output(OUT_B).copy_from_slice(b);
        if !c.is_empty() {
            ctx.output(OUT_C).copy_from_slice(c);
        }
        ctx.output(OUT_THETA).copy_from_slice(self.est.theta());
        let lead = self.est.structure().delay + 1;
        let period = ctx.period;
        let model = ctx.output(OUT_MODEL);
        let (num, rest) = model.split_at_mut(lead + b.len());
        num[..lead].fill(0.0);
        num[lead..].copy_from_slice(b);
        rest[0] = 1.0;
        rest[1..=a.len()].copy_from_slice(a);
        rest[a.len() + 1] = period;
    }
}

/// A count of consecutive outliers, 0..=1000.
fn outlier_limit(v: f64) -> Result<usize, String> {
    if (0.0..=1000.0).contains(&v) && v.fract() == 0.0 {
        Ok(v as usize)
    } else {
        Err(format!("outlier_limit must be a whole number from 0 to 1000, got {v}"))
    }
}

multicon_sdk::export_act!(Rls);
