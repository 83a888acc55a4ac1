//! `{{name}}`: a proportional controller with a bias (manual reset), the starting point that
//! `multicon new plugin` writes. Replace the law with yours and keep the shape.
//!
//! ```text
//! e(t) = sp(t) - y(t)
//! u(t) = clamp(bias + kc e(t), u_min, u_max)
//! ```
//!
//! - Manual: the operator owns `u`; the bias follows it (bias = u - kc e), so the return to auto
//!   starts where the operator left `u`: no bump.
//! - An on-line change of `kc` moves the bias by (kc_old - kc_new) e, so `u` does not jump.
//! - State: the bias and the last error, for snapshots and hot swap.

#[cfg(test)]
mod tests;

use multicon_sdk::{
    Act, Log, Mode, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port, state_from_bytes,
    state_to_bytes,
};

/// The port table: inputs, outputs (a scalar, a vector, a transfer function) and parameters
/// (each with a range the SDK enforces before `create` and `set_param` see a value).
const PORTS: &[PortSpec] = &[
    PortSpec::input("sp", Shape::scalar()).describe("setpoint, in the units of y"),
    PortSpec::input("y", Shape::scalar()).describe("measurement"),
    PortSpec::output("u", Shape::scalar()).describe("manipulated variable, within [u_min, u_max]; not written in manual"),
    PortSpec::output("terms", Shape::vector(2)).describe("the two parts of u: [kc e, bias]"),
    PortSpec::output("model", Shape::transfer_function(1, 1)).describe("C(z^-1) = kc, from e to u"),
    PortSpec::parameter("kc", Shape::scalar())
        .default(&[1.0])
        .range(0.0, 100.0)
        .describe("proportional gain (u per unit of e), 0-100"),
    PortSpec::parameter("bias", Shape::scalar())
        .default(&[0.0])
        .range(-1e6, 1e6)
        .describe("u at zero error; follows u in manual"),
    PortSpec::parameter("u_min", Shape::scalar()).default(&[0.0]).range(-1e6, 1e6).describe("low output limit"),
    PortSpec::parameter("u_max", Shape::scalar()).default(&[100.0]).range(-1e6, 1e6).describe("high output limit"),
];

// Indices by name, checked when the plugin compiles: a misspelt name stops the build.
const IN_SP: usize = port(PORTS, Role::Input, "sp");
const IN_Y: usize = port(PORTS, Role::Input, "y");
const OUT_U: usize = port(PORTS, Role::Output, "u");
const OUT_TERMS: usize = port(PORTS, Role::Output, "terms");
const OUT_MODEL: usize = port(PORTS, Role::Output, "model");
const PORT_KC: usize = port(PORTS, Role::Parameter, "kc");
const PORT_BIAS: usize = port(PORTS, Role::Parameter, "bias");
const PORT_U_MIN: usize = port(PORTS, Role::Parameter, "u_min");
const PORT_U_MAX: usize = port(PORTS, Role::Parameter, "u_max");

/// One instance: what a config's `[[instance]]` with `plugin = "{{name}}"` creates.
pub struct {{Type}} {
    kc: f64,
    bias: f64,
    u_min: f64,
    u_max: f64,
    /// The error at the last step (`None` before the first), for a bumpless change of `kc`.
    last_error: Option<f64>,
}

/// Limits must leave room for the output: u_min < u_max.
fn check_limits(u_min: f64, u_max: f64) -> Result<(), String> {
    if u_min < u_max {
        Ok(())
    } else {
        Err(format!("limits must satisfy u_min < u_max, got u_min = {u_min}, u_max = {u_max}"))
    }
}

impl Act for {{Type}} {
    const INFO: PluginInfo = PluginInfo {
        name: "{{name}}",
        version: env!("CARGO_PKG_VERSION"),
        description: "Proportional controller with bias: u = clamp(bias + kc (sp - y), u_min, u_max), bumpless",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, log: &Log<'_>) -> Result<Self, String> {
        let (u_min, u_max) = (params.scalar("u_min")?, params.scalar("u_max")?);
        check_limits(u_min, u_max)?;
        let kc = params.scalar("kc")?;
        if kc == 0.0 {
            log.warn("kc = 0: u stays at the bias");
        }
        Ok({{Type}} { kc, bias: params.scalar("bias")?, u_min, u_max, last_error: None })
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let (sp, y) = (ctx.scalar(IN_SP), ctx.scalar(IN_Y));
        if !(sp.is_finite() && y.is_finite()) {
            // An error holds the outputs and puts the loop in manual: the safe side.
            return Err(format!("setpoint {sp} or measurement {y} is not finite"));
        }
        let e = sp - y;
        if ctx.mode == Mode::Auto {
            ctx.set(OUT_U, (self.bias + self.kc * e).clamp(self.u_min, self.u_max));
        } else {
            // The operator owns u (the host pre-fills it): follow it.
            self.bias = ctx.held(OUT_U) - self.kc * e;
        }
        self.last_error = Some(e);
        ctx.output(OUT_TERMS).copy_from_slice(&[self.kc * e, self.bias]);
        let model = [self.kc, 1.0, ctx.period]; // numerator [kc], denominator [1], sample time
        ctx.output(OUT_MODEL).copy_from_slice(&model);
        Ok(())
    }

    /// Into auto: align the bias with the output as it is now (the operator may have moved it
    /// since the last step), so the first step in auto does not move it.
    fn set_mode(&mut self, mode: Mode, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let e = ctx.scalar(IN_SP) - ctx.scalar(IN_Y);
        if mode == Mode::Auto && e.is_finite() {
            self.bias = ctx.held(OUT_U) - self.kc * e;
            self.last_error = Some(e);
        }
        Ok(())
    }

    /// Ranges are checked before this is called; what is left are the checks across parameters.
    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        let v = value.scalar();
        match port {
            PORT_KC => {
                // Bumpless: at the same error, bias + kc e stays what it was.
                if let Some(e) = self.last_error {
                    self.bias += (self.kc - v) * e;
                }
                self.kc = v;
            }
            PORT_BIAS => self.bias = v,
            PORT_U_MIN | PORT_U_MAX => {
                let (lo, hi) = if port == PORT_U_MIN { (v, self.u_max) } else { (self.u_min, v) };
                check_limits(lo, hi)?;
                (self.u_min, self.u_max) = (lo, hi);
            }
            _ => return Err(Self::INFO.not_changeable(port)),
        }
        Ok(())
    }

    /// State: the bias and the last error (NaN before the first step), as little-endian f64s.
    fn save_state(&self) -> Vec<u8> {
        state_to_bytes(&[self.bias, self.last_error.unwrap_or(f64::NAN)])
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let state = state_from_bytes(bytes, "{{name}}")?;
        let [bias, last_error] = state[..] else {
            return Err(format!("{{name}} state is 2 numbers, got {}", state.len()));
        };
        if !bias.is_finite() {
            return Err(format!("{{name}} state: bias {bias} is not finite"));
        }
        (self.bias, self.last_error) = (bias, last_error.is_finite().then_some(last_error));
        Ok(())
    }
}

multicon_sdk::export_act!({{Type}});
