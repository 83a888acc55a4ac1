//! `mapc`: the multistep controller of Multistep Adaptive Predictive Control (thesis section
//! 4.4, Appendix 2C), on the prediction of the Kalman filter predictor (`kfp`).
//!
//! Each sample `kfp` gives the free response y°(t+j|t), j = N1..N2 (its `y_free`: the prediction
//! with the input held at U(t−1) from t on, eq. 4.4.6) and the step response s_1..s_N2 of its
//! current model (its `step`). With G[j − N1][m] = s_{j−m} the law is the first row of
//! eq. 4.4.12:
//!
//! ```text
//! ΔU(t) = k·(w − y°),   k = first row of (GᵀΓ_y G + Γ_u)⁻¹ GᵀΓ_y
//! U(t)  = clamp(U(t−1) + clamp(ΔU, −du_max, du_max), u_min, u_max)
//! ```
//!
//! with w the setpoint trajectory (the setpoint through the filter z^-lag R_n/R_d, run on with
//! the setpoint held). The gain row is recomputed every sample: the model adapts.
//!
//! U(t−1) must be the value y° holds: the held output (the default, when `kfp` reads this
//! controller's `u` through `delay = 1`), or with `track` the input `u_track` (wire the value
//! `kfp` reads, e.g. the plant's `valve_applied`: a limit downstream then cannot wind the
//! controller up). In manual the output is not written; back in auto the next increment starts
//! from the operator's value.
//!
//! Feedforward from a measured disturbance (section 4.4.2) needs nothing here: `kfp` models it
//! through its second input, and y° holds it at its current value, so the law acts on its
//! predicted effect before y shows it (docs/mapc.md, "Feedforward").
//!
//! While the predictor's `fault` flag is set the step fails with the reason: outputs held, the
//! loop in manual (docs/adaptive.md, "Faults").

#[cfg(test)]
mod tests;

use multicon_multistep::{Multistep, OUTPUTS, PARAMETERS, Sample, check_fault, fault_input, port_table};
use multicon_sdk::{Act, Log, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port};

const INPUTS: [PortSpec; 6] = [
    PortSpec::input("sp", Shape::scalar()).describe("setpoint, in the units of y"),
    PortSpec::input("y_free", Shape::vector(0))
        .describe("free response y°(t+j|t), j = n1..n2, from kfp (its n1, n2 must equal these)"),
    PortSpec::input("step", Shape::vector(0)).describe("step response s_1..s_n2 of the predictor's model, from kfp"),
    fault_input("the predictor's fault flag (kfp.fault): while set the step fails and the loop goes to manual"),
    PortSpec::input("u_track", Shape::scalar())
        .default(&[0.0])
        .describe("with track on: U(t-1), the value applied over the last period (what kfp reads)"),
    PortSpec::input("y", Shape::scalar())
        .default(&[0.0])
        .describe("measurement, read only with sp_track (the setpoint filter follows it in manual)"),
];

const OWN_PARAMETERS: [PortSpec; 1] = [PortSpec::parameter("track", Shape::flag())
    .default(&[0.0])
    .describe("start each increment from u_track instead of the held output (external reset)")];

const PORTS: [PortSpec; INPUTS.len() + OUTPUTS.len() + OWN_PARAMETERS.len() + PARAMETERS.len()] =
    port_table(INPUTS, [], OWN_PARAMETERS);

const IN_SP: usize = port(&PORTS, Role::Input, "sp");
const IN_Y_FREE: usize = port(&PORTS, Role::Input, "y_free");
const IN_STEP: usize = port(&PORTS, Role::Input, "step");
const IN_FAULT: usize = port(&PORTS, Role::Input, "fault");
const IN_U_TRACK: usize = port(&PORTS, Role::Input, "u_track");
const IN_Y: usize = port(&PORTS, Role::Input, "y");
const PORT_TRACK: usize = port(&PORTS, Role::Parameter, "track");

pub struct Mapc {
    law: Multistep,
    track: bool,
}

impl Act for Mapc {
    const INFO: PluginInfo = PluginInfo {
        name: "mapc",
        version: env!("CARGO_PKG_VERSION"),
        description: "Multistep controller of MAPC (eq. 4.4.12) on kfp's free and step responses: setpoint filter, limits, bumpless auto/manual",
        ports: &PORTS,
    };

    fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
        Ok(Mapc { law: Multistep::create(params)?, track: params.flag("track")? })
    }

    fn port_shape(&self, port: usize) -> Option<Shape> {
        let h = self.law.horizon();
        match Self::INFO.ports[port].name {
            "y_free" => Some(Shape::vector(h.outputs() as u32)),
            "step" => Some(Shape::vector(h.n2 as u32)),
            _ => self.law.port_shape(&Self::INFO.ports[port]),
        }
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        check_fault(ctx.input(IN_FAULT).flag(), "predictor (kfp)")?;
        let base = if self.track { ctx.scalar(IN_U_TRACK) } else { ctx.held(multicon_multistep::out::U) };
        let y = ctx.scalar(IN_Y);
        let sample = Sample {
            sp: ctx.scalar(IN_SP),
            measurement: y.is_finite().then_some(y),
            base,
            y_free: ctx.input(IN_Y_FREE).data,
            step: ctx.input(IN_STEP).data,
        };
        self.law.step(ctx, sample)
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        if port == PORT_TRACK {
            self.track = value.flag();
            return Ok(());
        }
        let name = Self::INFO.ports[port].name;
        self.law.set_param(name, value).unwrap_or_else(|| Err(format!("parameter '{name}' cannot be changed on line")))
    }

    fn save_state(&self) -> Vec<u8> {
        multicon_sdk::state_to_bytes(&self.law.save_state())
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        self.law.load_state(&multicon_sdk::state_from_bytes(bytes, "mapc")?)
    }
}

multicon_sdk::export_act!(Mapc);
