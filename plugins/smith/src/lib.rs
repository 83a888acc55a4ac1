//! `smith`: Smith predictor with an exponential residual filter (thesis sections 2.2-2.3,
//! Appendix 2A eq. 4), for a model B̂(z^-1)/Â(z^-1) z^-d̂ of any order.
//!
//! ```text
//! r(t)          = y(t) - B̂/Â z^-d̂ u(t)                          residual (model with delay)
//! ŷ(t+d̂ | t)   = B̂/Â u(t) + G_f(z^-1) r(t)                      prediction, the controller's feedback
//! G_f(z^-1)     = (1 - kf)/(1 - kf z^-1),  0 <= kf < 1          eq. 2.3.1, unit steady-state gain
//! ```
//!
//! Eqs. 2.2.1 and Appendix 2A eq. 4 print the residual as Y(t) - B̂/Â z^-d̂ without its input
//! U(t); the residual is the measurement minus the model's response to u (docs/thesis-notes.md).
//!
//! With a perfect model the residual is zero and ŷ is the delay-free model output, so the delay
//! leaves the characteristic equation (eq. 2.2.3). kf trades speed of disturbance rejection
//! (small kf) for robustness to model mismatch (kf near 1). Feed `u` exactly as the plant
//! receives it (same alias delay), so that model and plant see the same input sequence.
//!
//! The model starts at rest at the first sample (output K̂ u(0), K̂ = B̂(1)/Â(1); an integrating
//! model starts at y(0)) and the residual filter at the first residual, so ŷ(0) = y(0). The
//! predictor runs in manual too: the model must follow the operator's moves for the return to
//! auto. With `enabled` off, ŷ = y (ordinary feedback); the model and filter keep running, so
//! switching on in a steady state is bumpless.
//!
//! The model delay d̂ can be changed on line (the thesis's `pd` was an on-line variable), up to
//! the fixed `max_delay`: the delay-free model's last `max_delay + 1` outputs are kept, so the
//! model with delay reads its true past at once. The residual then moves by the difference of
//! the two delayed model outputs, which G_f filters like any other residual change.

mod predictor;
#[cfg(test)]
mod tests;

use multicon_control::{Coefficients, Polynomial};
use multicon_sdk::{Act, Log, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port};
use predictor::SmithPredictor;

const PORTS: &[PortSpec] = &[
    PortSpec::input("u", Shape::scalar()).describe("process input (controller output) as the plant receives it"),
    PortSpec::input("y", Shape::scalar()).describe("measured process output"),
    PortSpec::output("y_pred", Shape::scalar())
        .unit("=y")
        .describe("prediction B/A u + G_f residual: the controller's feedback (y when disabled)"),
    PortSpec::output("residual", Shape::scalar())
        .unit("Δ=y")
        .describe("y - B/A z^-d u: measurement minus model with delay"),
    PortSpec::output("gf", Shape::transfer_function(1, 2))
        .describe("residual filter G_f(z^-1) = (1 - kf)/(1 - kf z^-1)"),
    PortSpec::z_numerator().describe("model numerator B(z^-1), ascending powers of z^-1 (order fixed)"),
    PortSpec::z_denominator()
        .describe("model denominator A(z^-1), ascending powers of z^-1; den[0] != 0 (order fixed)"),
    PortSpec::parameter("delay", Shape::scalar())
        .unit("samples")
        .default(&[0.0])
        .describe("model delay d in samples, changeable on line up to max_delay"),
    PortSpec::parameter("kf", Shape::scalar()).default(&[0.0]).describe("residual filter constant, 0 <= kf < 1"),
    PortSpec::parameter("enabled", Shape::flag()).default(&[1.0]).describe("off: y_pred = y"),
    PortSpec::parameter("max_delay", Shape::scalar())
        .unit("samples")
        .default(&[DEFAULT_MAX_DELAY])
        .fixed()
        .describe("largest model delay an on-line change may set (the delay line's length)"),
];

const IN_U: usize = port(PORTS, Role::Input, "u");
const IN_Y: usize = port(PORTS, Role::Input, "y");
const OUT_Y_PRED: usize = port(PORTS, Role::Output, "y_pred");
const OUT_RESIDUAL: usize = port(PORTS, Role::Output, "residual");
const OUT_GF: usize = port(PORTS, Role::Output, "gf");

const PORT_NUM: usize = port(PORTS, Role::Parameter, "num");
const PORT_DEN: usize = port(PORTS, Role::Parameter, "den");
const PORT_DELAY: usize = port(PORTS, Role::Parameter, "delay");
const PORT_KF: usize = port(PORTS, Role::Parameter, "kf");
const PORT_ENABLED: usize = port(PORTS, Role::Parameter, "enabled");

/// Room for thermocouple 3's 78 s at a 1 s sample time: a delay line of 129 numbers.
const DEFAULT_MAX_DELAY: f64 = 128.0;

pub struct Smith {
    predictor: SmithPredictor,
    /// The model as given, for changing one polynomial on line.
    model: Coefficients,
    enabled: bool,
}

impl Act for Smith {
    const INFO: PluginInfo = PluginInfo {
        name: "smith",
        version: env!("CARGO_PKG_VERSION"),
        description: "Smith predictor B/A z^-d with exponential residual filter (1-kf)/(1-kf z^-1)",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
        let (num, den) = (params.vector("num")?.to_vec(), params.vector("den")?.to_vec());
        let (delay, max_delay) = (params.count("delay")?, params.count("max_delay")?);
        let predictor = SmithPredictor::new(&num, &den, delay, max_delay, params.scalar("kf")?)?;
        Ok(Smith { predictor, model: Coefficients::new(&num, &den), enabled: params.flag("enabled")? })
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let (u, y) = (ctx.scalar(IN_U), ctx.scalar(IN_Y));
        if !(u.is_finite() && y.is_finite()) {
            return Err(format!("input u = {u} or y = {y} is not finite"));
        }
        let p = self.predictor.step(u, y);
        ctx.set(OUT_Y_PRED, if self.enabled { p.y_pred } else { y });
        ctx.set(OUT_RESIDUAL, p.residual);
        let (num, den) = predictor::residual_filter_coefficients(self.predictor.kf());
        let gf = [num[0], den[0], den[1], ctx.period];
        ctx.output(OUT_GF).copy_from_slice(&gf);
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        match port {
            PORT_NUM | PORT_DEN => {
                let which = if port == PORT_NUM { Polynomial::Num } else { Polynomial::Den };
                let model = self.model.replacing(which, value.as_slice());
                self.predictor.set_model(&model.num, &model.den)?;
                self.model = model;
                Ok(())
            }
            PORT_DELAY => {
                let d = value.scalar();
                if !(d >= 0.0 && d.fract() == 0.0) {
                    return Err(format!("delay must be a whole number of samples >= 0, got {d}"));
                }
                self.predictor.set_delay(d as usize)
            }
            PORT_KF => self.predictor.set_kf(value.scalar()),
            PORT_ENABLED => {
                self.enabled = value.flag();
                Ok(())
            }
            _ => Err(Self::INFO.not_changeable(port)),
        }
    }

    /// State: the predictor's numbers (see [`SmithPredictor::state`]) as little-endian f64.
    fn save_state(&self) -> Vec<u8> {
        multicon_sdk::state_to_bytes(&self.predictor.state())
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        self.predictor.set_state(&multicon_sdk::state_from_bytes(bytes, "smith")?)
    }
}

multicon_sdk::export_act!(Smith);
