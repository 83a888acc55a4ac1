//! `kfp`: the Modified Kalman Filter Predictor (thesis section 4.2, Appendices 1 and 2C), the
//! middle task of the adaptive loop `rls` → `kfp` → `mapc`.
//!
//! ```text
//! model      A y = z^-d̂ B u + z^-dv C v + z^-(d̂+1) Ξ(z^-1)/(A Δ) η1 + (A) η2      u(t) = U(t−1)
//! state      X = [x0, x1 … xn, x_{n+1} … x_{n+d̂}],  N = n + d̂ + 1,  n = max(na, nb, nc + dv − d̂)
//! filter     X̄(t) = Φ X̂(t−1) + Λ [u; v],  M = Φ P Φᵀ + Ξ R1 Ξᵀ,  L = M Hᵀ/(H M Hᵀ + R2),
//!            X̂(t) = X̄ + L (y − H X̄),  P = M − L H M                    (eqs. 4.2.4–4.2.8)
//! y_free     Ŷ(t+j|t), j = N1..N2, U(t+i) = U(t−1), v held          (the free response Y°, eq. 4.4.6)
//! step       s_1..s_N2: y(t+j) after a unit step of U from t        (the dynamic matrix of eq. 4.4.7)
//! y_pred     Ŷ(t+d̂+1|t), U(t) = U(t−1)                             (the Smith-predictor analogue)
//! gf         G_f = F_j/C',  C' = E_j AΔ + z^-j F_j,  C' = z^-N det(zI − Φ(I − LH))   (Appendix 1)
//! ```
//!
//! `adaptive` on: the model is read from `a`, `b` (and `c`) every sample (wired from the
//! estimator, or from `[variables]`) and the time-varying filter runs, exploiting Φ's sparse
//! structure so a step is O(N²) (section 4.5.2). Off: the model is frozen (the one read at the
//! first sample, or the last one in use) and the steady-state gain from the Riccati equation is
//! used; it is solved when adaptation goes off and when R1, R2 or ξ change, not in the step
//! (the first sample solves it when the run starts with adaptation off).
//!
//! The filter starts at rest at the first sample's u, v and y, and runs on the deviations from
//! them (x is zero at rest; see docs/mkfp.md, "Start"). The `fault`
//! flag is the estimator's `fault` input, or this task's own latched fault: a non-finite u, y, v
//! (the step is skipped), a non-finite model (the last good one is kept), a state or covariance
//! the filter refuses (the step is not kept). Bad inputs never reach the state. The operator's
//! auto clears the latch; after a filter fault the filter restarts at rest with P0. Details and
//! tuning: docs/mkfp.md.

mod predictor;
#[cfg(test)]
mod tests;

use multicon_sdk::{Act, Log, Mode, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port};
use predictor::{Inputs, Orders, Predictor, Settings, positive};

const PORTS: &[PortSpec] = &[
    PortSpec::input("u", Shape::scalar())
        .describe("U(t-1): the input applied over the last period (the plant's valve_applied, or u with delay = 1)"),
    PortSpec::input("y", Shape::scalar()).describe("measured process output y(t)"),
    PortSpec::input("a", Shape::vector(0)).describe("A's coefficients [a1..a_na] (rls.a, or a [variables] entry)"),
    PortSpec::input("b", Shape::vector(0)).describe("B's coefficients [b1..b_nb] (rls.b, or a [variables] entry)"),
    PortSpec::input("v", Shape::scalar()).describe(
        "measured disturbance as rls reads it: A y = z^-d B u + z^-dv C v (used when nc > 0 and feedforward)",
    ),
    PortSpec::input("c", Shape::vector(0))
        .describe("the disturbance's polynomial [c1..c_nc] (one ignored number when nc = 0)"),
    PortSpec::input("estimator_fault", Shape::flag())
        .describe("the estimator's fault (rls.fault): keep the last good model"),
    PortSpec::output("x", Shape::vector(0)).describe(
        "state estimate X(t|t) in deviations from the first sample's u, v, y; N = n + delay + 1 numbers, x0 first",
    ),
    PortSpec::output("gain", Shape::vector(0)).describe("Kalman gain L (N numbers)"),
    PortSpec::output("y_free", Shape::vector(0))
        .describe("free response Y(t+j|t), j = n1..n2, future U held at U(t-1) and v held"),
    PortSpec::output("step", Shape::vector(0)).describe("step response s_1..s_n2 of the model in use (from U(t))"),
    PortSpec::output("y_pred", Shape::scalar())
        .describe("Y(t+delay+1|t) with U(t) = U(t-1): the Smith-predictor analogue"),
    PortSpec::output("innovation", Shape::scalar()).describe("y(t) - H X(t|t-1)"),
    PortSpec::output("gf", Shape::transfer_function(0, 0))
        .describe("residual filter G_f = F_j/C' for horizon gf_horizon; G_f(1) = 1"),
    PortSpec::output("model", Shape::transfer_function(0, 0)).describe("z^-(delay+1) B/A in use, from U to y"),
    PortSpec::output("fault", Shape::flag()).describe("the estimator's fault, or this filter's latched one"),
    PortSpec::parameter("na", Shape::scalar())
        .default(&[1.0])
        .fixed()
        .describe("number of a coefficients (may be < nb)"),
    PortSpec::parameter("nb", Shape::scalar()).default(&[1.0]).fixed().describe("number of b coefficients, >= 1"),
    PortSpec::parameter("delay", Shape::scalar())
        .unit("samples")
        .default(&[0.0])
        .fixed()
        .describe("model delay d beyond the hold: y = z^-(d+1) B/A U"),
    PortSpec::parameter("nc", Shape::scalar())
        .default(&[0.0])
        .fixed()
        .describe("number of c coefficients (0: no feedforward input)"),
    PortSpec::parameter("delay_v", Shape::scalar())
        .unit("samples")
        .default(&[0.0])
        .fixed()
        .describe("delay of v in the model (>= delay when nc > 0)"),
    PortSpec::parameter("xi", Shape::vector(0))
        .describe("noise vector xi (n numbers, not summing to 0); default [0, .., 0, 1]: disturbance 1/(A Delta)"),
    PortSpec::parameter("r1", Shape::scalar()).default(&[0.001]).describe("variance R1 of the disturbance noise eta1"),
    PortSpec::parameter("r2", Shape::scalar()).default(&[1.0]).describe("variance R2 of the measurement noise eta2"),
    PortSpec::parameter("p0", Shape::scalar())
        .default(&[3.0])
        .describe("initial covariance P0 = p0 I (at start and restart)"),
    PortSpec::parameter("adaptive", Shape::flag())
        .default(&[1.0])
        .describe("on: model from a, b every sample, time-varying filter; off: frozen model, steady-state gain"),
    PortSpec::parameter("n1", Shape::scalar())
        .default(&[1.0])
        .fixed()
        .describe("first point of the prediction horizon, >= 1"),
    PortSpec::parameter("n2", Shape::scalar())
        .default(&[10.0])
        .fixed()
        .describe("last point of the prediction horizon, >= n1"),
    PortSpec::parameter("gf_horizon", Shape::scalar())
        .default(&[0.0])
        .describe("horizon j of the gf output, 1..max(n2, delay + 1); 0: delay + 1"),
    PortSpec::parameter("feedforward", Shape::flag()).default(&[0.0]).describe("off: v and c are ignored"),
];

const IN_U: usize = port(PORTS, Role::Input, "u");
const IN_Y: usize = port(PORTS, Role::Input, "y");
const IN_A: usize = port(PORTS, Role::Input, "a");
const IN_B: usize = port(PORTS, Role::Input, "b");
const IN_V: usize = port(PORTS, Role::Input, "v");
const IN_C: usize = port(PORTS, Role::Input, "c");
const IN_ESTIMATOR_FAULT: usize = port(PORTS, Role::Input, "estimator_fault");
const OUT_X: usize = port(PORTS, Role::Output, "x");
const OUT_GAIN: usize = port(PORTS, Role::Output, "gain");
const OUT_Y_FREE: usize = port(PORTS, Role::Output, "y_free");
const OUT_STEP: usize = port(PORTS, Role::Output, "step");
const OUT_Y_PRED: usize = port(PORTS, Role::Output, "y_pred");
const OUT_INNOVATION: usize = port(PORTS, Role::Output, "innovation");
const OUT_GF: usize = port(PORTS, Role::Output, "gf");
const OUT_MODEL: usize = port(PORTS, Role::Output, "model");
const OUT_FAULT: usize = port(PORTS, Role::Output, "fault");
/// The table lists the inputs, then the outputs, then the parameters (checked below), so an
/// input's table index is its input index and an output's is `FIRST_OUTPUT` + its output index.
const FIRST_OUTPUT: usize = IN_ESTIMATOR_FAULT + 1;
const _: () = {
    let mut i = 0;
    while i < PORTS.len() {
        let expected = if i < FIRST_OUTPUT {
            Role::Input
        } else if i <= FIRST_OUTPUT + OUT_FAULT {
            Role::Output
        } else {
            Role::Parameter
        };
        assert!(PORTS[i].role as u32 == expected as u32, "kfp's port table: inputs, outputs, parameters");
        i += 1;
    }
};
const PARAM_XI: usize = port(PORTS, Role::Parameter, "xi");
const PARAM_R1: usize = port(PORTS, Role::Parameter, "r1");
const PARAM_R2: usize = port(PORTS, Role::Parameter, "r2");
const PARAM_P0: usize = port(PORTS, Role::Parameter, "p0");
const PARAM_ADAPTIVE: usize = port(PORTS, Role::Parameter, "adaptive");
const PARAM_GF_HORIZON: usize = port(PORTS, Role::Parameter, "gf_horizon");
const PARAM_FEEDFORWARD: usize = port(PORTS, Role::Parameter, "feedforward");

pub struct Kfp {
    predictor: Predictor,
    /// The `xi` parameter was given (an empty one keeps the default and its length).
    xi_given: bool,
}

impl Kfp {
    fn gf_shape(&self) -> Shape {
        let (num, den) = self.predictor.residual_filter_shape();
        Shape::transfer_function(num as u32, den as u32)
    }

    fn model_shape(&self) -> Shape {
        let o = self.predictor.orders();
        Shape::transfer_function((o.delay + 1 + o.nb) as u32, (o.na + 1) as u32)
    }

    fn write_outputs(&mut self, ctx: &mut StepContext<'_>) {
        let p = &self.predictor;
        let o = *p.orders();
        ctx.output(OUT_X).copy_from_slice(p.filter().state());
        ctx.output(OUT_GAIN).copy_from_slice(p.filter().gain());
        let pred = p.predictions();
        ctx.output(OUT_Y_FREE).copy_from_slice(&pred[o.n1 - 1..o.n2]);
        ctx.set(OUT_Y_PRED, pred[o.delay]);
        ctx.set(OUT_INNOVATION, p.filter().innovation());
        p.step_response(ctx.output(OUT_STEP));
        let period = ctx.period;
        let (num, den) = p.residual_filter();
        let gf = ctx.output(OUT_GF);
        gf[..num.len()].copy_from_slice(num);
        gf[num.len()..num.len() + den.len()].copy_from_slice(den);
        gf[num.len() + den.len()] = period;
        let m = p.filter().model();
        let model = ctx.output(OUT_MODEL);
        let (lead, nb) = (o.delay + 1, o.nb);
        model[..lead].fill(0.0);
        model[lead..lead + nb].copy_from_slice(&m.b()[..nb]);
        model[lead + nb] = 1.0;
        model[lead + nb + 1..lead + nb + 1 + o.na].copy_from_slice(&m.a()[..o.na]);
        model[lead + nb + 1 + o.na] = period;
    }
}

impl Act for Kfp {
    const INFO: PluginInfo = PluginInfo {
        name: "kfp",
        version: env!("CARGO_PKG_VERSION"),
        description: "Modified Kalman Filter Predictor: state, gain, free response, step response, residual filter G_f",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
        let orders = Orders {
            na: params.count("na")?,
            nb: params.count("nb")?,
            nc: params.count("nc")?,
            delay: params.count("delay")?,
            delay_v: params.count("delay_v")?,
            n1: params.count("n1")?,
            n2: params.count("n2")?,
        };
        // The covariance is N × N with N = n + delay + 1 (n the larger order), the horizon n2 long.
        let states =
            orders.na.max(orders.nb).max(orders.nc).saturating_add(orders.delay.max(orders.delay_v)).saturating_add(1);
        multicon_sdk::limits::check_values(
            &format!("{states} states' covariance"),
            states.saturating_mul(states).saturating_mul(8),
        )?;
        multicon_sdk::limits::check_values(
            &format!("n2 = {} samples of prediction", orders.n2),
            orders.n2.saturating_mul(states),
        )?;
        let settings = Settings {
            r1: positive("r1", params.scalar("r1")?)?,
            r2: positive("r2", params.scalar("r2")?)?,
            p0: positive("p0", params.scalar("p0")?)?,
            adaptive: params.flag("adaptive")?,
            feedforward: params.flag("feedforward")?,
            gf_horizon: params.count("gf_horizon")?,
        };
        let xi = params.vector("xi")?;
        let xi_given = !xi.is_empty();
        let predictor = Predictor::new(orders, settings, xi_given.then_some(xi))?;
        Ok(Kfp { predictor, xi_given })
    }

    fn port_shape(&self, port: usize) -> Option<Shape> {
        let o = self.predictor.orders();
        let vector = |len: usize| Some(Shape::vector(len.max(1) as u32));
        const X: usize = FIRST_OUTPUT + OUT_X;
        const GAIN: usize = FIRST_OUTPUT + OUT_GAIN;
        const Y_FREE: usize = FIRST_OUTPUT + OUT_Y_FREE;
        const STEP: usize = FIRST_OUTPUT + OUT_STEP;
        const GF: usize = FIRST_OUTPUT + OUT_GF;
        const MODEL: usize = FIRST_OUTPUT + OUT_MODEL;
        match port {
            IN_A => vector(o.na),
            IN_B => vector(o.nb),
            IN_C => vector(o.nc),
            X | GAIN => vector(o.states()),
            Y_FREE => vector(o.n2 - o.n1 + 1),
            STEP => vector(o.n2),
            GF => Some(self.gf_shape()),
            MODEL => Some(self.model_shape()),
            _ => None,
        }
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let was_faulted = self.predictor.fault().is_some();
        let inputs = Inputs {
            u: ctx.scalar(IN_U),
            y: ctx.scalar(IN_Y),
            v: ctx.scalar(IN_V),
            a: ctx.input(IN_A).as_slice(),
            b: ctx.input(IN_B).as_slice(),
            c: ctx.input(IN_C).as_slice(),
            estimator_fault: ctx.input(IN_ESTIMATOR_FAULT).flag(),
        };
        let estimator_fault = inputs.estimator_fault;
        self.predictor.step(&inputs)?;
        if let Some(fault) = self.predictor.fault() {
            if !was_faulted {
                ctx.log.warn(fault.reason());
            }
            if fault == predictor::Fault::Input {
                // The step was skipped: the outputs hold.
                ctx.set(OUT_FAULT, 1.0);
                return Ok(());
            }
        }
        self.write_outputs(ctx);
        let faulted = estimator_fault || self.predictor.fault().is_some();
        ctx.set(OUT_FAULT, f64::from(u8::from(faulted)));
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        let mut s = self.predictor.settings;
        let v = value.scalar();
        match port {
            PARAM_XI => {
                if !self.xi_given {
                    return Err("xi was not given at create (the default [0, .., 0, 1] is used): give it in the \
                         config to change it on line"
                        .into());
                }
                return self.predictor.set_xi(value.as_slice());
            }
            PARAM_R1 => s.r1 = positive("r1", v)?,
            PARAM_R2 => s.r2 = positive("r2", v)?,
            PARAM_P0 => s.p0 = positive("p0", v)?,
            PARAM_ADAPTIVE => s.adaptive = value.flag(),
            PARAM_FEEDFORWARD => s.feedforward = value.flag(),
            PARAM_GF_HORIZON => {
                if !(v >= 0.0 && v.fract() == 0.0) {
                    return Err(format!("gf_horizon must be a whole number >= 0, got {v}"));
                }
                s.gf_horizon = v as usize;
            }
            _ => return Err(format!("parameter '{}' cannot be changed on line", PORTS[port].name)),
        }
        self.predictor.apply(s)
    }

    fn set_mode(&mut self, mode: Mode, _ctx: &mut StepContext<'_>) -> Result<(), String> {
        if mode == Mode::Auto {
            self.predictor.clear_fault();
        }
        Ok(())
    }

    /// State: see [`Predictor::save`], as little-endian f64.
    fn save_state(&self) -> Vec<u8> {
        multicon_sdk::state_to_bytes(&self.predictor.save())
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        self.predictor.load(&multicon_sdk::state_from_bytes(bytes, "kfp")?)
    }
}

multicon_sdk::export_act!(Kfp);
