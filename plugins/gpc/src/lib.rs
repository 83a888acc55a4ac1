//! `gpc`: SISO Generalized Predictive Control (Clarke, Mohtadi and Tuffs 1987), one of
//! MULTICON's ACTs, on the CARIMA model with the T-filter:
//!
//! ```text
//! A(z^-1) y(t) = z^-d B(z^-1) u(t) + T(z^-1) ξ(t)/Δ,        u(t) = U(t−1) (docs/adaptive.md)
//! ```
//!
//! with A and B read every sample from the inputs `a`, `b` (an estimator's outputs, or
//! `[variables]` for a fixed model). The free response y°(t+j|t), j = N1..N2, comes from the two
//! Diophantine identities `T = E_j AΔ + z^-j F_j` and `E_j z^-d B = G_j T + z^-j Γ_j`:
//!
//! ```text
//! y°(t+j|t) = F_j y(t)/T + Γ_j ΔU(t−1)/T
//! ```
//!
//! recomputed for every j each sample without allocating ([`multicon_control::CarimaPredictor`]).
//! The law is the one `mapc` runs ([`multicon_multistep`]): ΔU(t) = k·(w − y°) with k the first
//! row of (GᵀΓ_y G + Γ_u)⁻¹GᵀΓ_y, G from the model's step response, then the rate and output
//! limits. U(t−1) is the input `u_applied`, the value applied over the last period (the adaptive
//! ACTs' `u`, docs/adaptive.md: here the output takes that name), so a limit anywhere downstream
//! cannot wind the controller up.
//!
//! With T equal to the innovations polynomial C′ of a steady-state Kalman filter predictor on the
//! same model (the denominator of `kfp`'s `gf`), GPC and MAPC compute the same control: section
//! 4.1's equivalence (docs/mapc.md).
//!
//! The predictor runs in manual too (its filters follow the operator's moves); at the first sample
//! and after a gap in the samples it starts at rest there. While the estimator's `fault` flag is
//! set the step fails with the reason (docs/adaptive.md, "Faults").

#[cfg(test)]
mod tests;

use multicon_control::{CarimaPredictor, step_response};
use multicon_multistep::{Multistep, OUTPUTS, PARAMETERS, Sample, check_fault, fault_input, port_table};
use multicon_sdk::{Act, Log, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port};

const INPUTS: [PortSpec; 6] = [
    PortSpec::input("u_applied", Shape::scalar())
        .describe("U(t-1): the input applied over the last period (the plant's valve_applied, or u through delay = 1)"),
    PortSpec::input("y", Shape::scalar()).describe("measurement y(t)"),
    PortSpec::input("sp", Shape::scalar()).describe("setpoint, in the units of y"),
    PortSpec::input("a", Shape::vector(0)).describe("model A = 1 + a1 z^-1 + ...: [a1..a_na], from rls or [variables]"),
    PortSpec::input("b", Shape::vector(0))
        .describe("model B = b1 + b2 z^-1 + ...: [b1..b_nb], from rls or [variables]"),
    fault_input("the estimator's fault flag (rls.fault): while set the step fails and the loop goes to manual"),
];

const OWN_OUTPUTS: [PortSpec; 1] = [PortSpec::output("y_free", Shape::vector(0))
    .describe("free response y°(t+j|t), j = n1..n2: the prediction with the input held at U(t-1)")];

const OWN_PARAMETERS: [PortSpec; 4] = [
    PortSpec::parameter("na", Shape::scalar()).default(&[1.0]).fixed().describe("order of A: length of input a"),
    PortSpec::parameter("nb", Shape::scalar())
        .default(&[1.0])
        .fixed()
        .describe("number of B coefficients: length of input b"),
    PortSpec::parameter("delay", Shape::scalar())
        .unit("samples")
        .default(&[0.0])
        .fixed()
        .describe("model delay d beyond the hold: y = z^-(d+1) B/A U"),
    PortSpec::parameter("t", Shape::vector(0))
        .default(&[1.0])
        .fixed()
        .describe("T-filter T(z^-1), ascending, t[0] != 0, stable (e.g. (1 - 0.8 z^-1)^2 = [1, -1.6, 0.64])"),
];

const PORTS: [PortSpec; INPUTS.len() + OUTPUTS.len() + OWN_OUTPUTS.len() + OWN_PARAMETERS.len() + PARAMETERS.len()] =
    port_table(INPUTS, OWN_OUTPUTS, OWN_PARAMETERS);

const IN_U: usize = port(&PORTS, Role::Input, "u_applied");
const IN_Y: usize = port(&PORTS, Role::Input, "y");
const IN_SP: usize = port(&PORTS, Role::Input, "sp");
const IN_A: usize = port(&PORTS, Role::Input, "a");
const IN_B: usize = port(&PORTS, Role::Input, "b");
const IN_FAULT: usize = port(&PORTS, Role::Input, "fault");
const OUT_Y_FREE: usize = port(&PORTS, Role::Output, "y_free");

pub struct Gpc {
    law: Multistep,
    predictor: CarimaPredictor,
    delay: usize,
    na: usize,
    nb: usize,
    y_free: Vec<f64>,
    step: Vec<f64>,
    /// Tick of the last step; any other next tick than the following one restarts at rest.
    last_tick: Option<u64>,
}

impl Act for Gpc {
    const INFO: PluginInfo = PluginInfo {
        name: "gpc",
        version: env!("CARGO_PKG_VERSION"),
        description: "SISO GPC (Clarke et al. 1987): CARIMA model from inputs a, b with the T-filter, the multistep law of mapc",
        ports: &PORTS,
    };

    fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
        let law = Multistep::create(params)?;
        let (na, nb, delay) = (params.count("na")?, params.count("nb")?, params.count("delay")?);
        if nb == 0 {
            return Err("nb must be at least 1".into());
        }
        // The predictor keeps F_j and Γ_j for every j of the output horizon.
        let outputs = law.horizon().outputs();
        let per_j =
            na.saturating_add(nb).saturating_add(delay).saturating_add(params.vector("t")?.len()).saturating_add(4);
        multicon_sdk::limits::check_values(
            &format!("the predictor over {outputs} outputs"),
            outputs.saturating_mul(per_j).saturating_mul(2),
        )?;
        let predictor = CarimaPredictor::new(na, nb, delay, params.vector("t")?, law.horizon())
            .map_err(|e| format!("T-filter: {e}"))?;
        let h = law.horizon();
        Ok(Gpc {
            predictor,
            delay,
            na,
            nb,
            y_free: vec![0.0; h.outputs()],
            step: vec![0.0; h.n2],
            last_tick: None,
            law,
        })
    }

    fn port_shape(&self, port: usize) -> Option<Shape> {
        let spec = &Self::INFO.ports[port];
        match spec.name {
            "a" => Some(Shape::vector(self.na as u32)),
            "b" => Some(Shape::vector(self.nb as u32)),
            "y_free" => Some(Shape::vector(self.y_free.len() as u32)),
            _ => self.law.port_shape(spec),
        }
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        check_fault(ctx.input(IN_FAULT).flag(), "estimator (rls)")?;
        let (u, y) = (ctx.scalar(IN_U), ctx.scalar(IN_Y));
        if !(u.is_finite() && y.is_finite()) {
            return Err(format!("input u = {u} or y = {y} is not finite"));
        }
        let (a, b) = (ctx.input(IN_A).data, ctx.input(IN_B).data);
        self.predictor.set_model(a, b).map_err(|e| format!("model a, b: {e}"))?;
        if self.last_tick.and_then(|t| t.checked_add(1)) != Some(ctx.tick) {
            self.predictor.restart();
        }
        self.last_tick = Some(ctx.tick);
        self.predictor.observe(u, y);
        self.predictor.free_response(&mut self.y_free);
        step_response(a, b, self.delay, &mut self.step);
        let sample =
            Sample { sp: ctx.scalar(IN_SP), measurement: Some(y), base: u, y_free: &self.y_free, step: &self.step };
        self.law.step(ctx, sample)?;
        ctx.output(OUT_Y_FREE).copy_from_slice(&self.y_free);
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        let name = Self::INFO.ports[port].name;
        self.law.set_param(name, value).unwrap_or_else(|| Err(format!("parameter '{name}' cannot be changed on line")))
    }

    /// `[last tick (NaN: none), the law's length, the law's state, the predictor's state]`.
    fn save_state(&self) -> Vec<u8> {
        let law = self.law.save_state();
        let mut s = vec![self.last_tick.map_or(f64::NAN, |t| t as f64), law.len() as f64];
        s.extend(law);
        s.extend(self.predictor.save());
        multicon_sdk::state_to_bytes(&s)
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let s = multicon_sdk::state_from_bytes(bytes, "gpc")?;
        let law_len = match s.get(1) {
            Some(&n) if n >= 0.0 && n.fract() == 0.0 && 2 + n as usize <= s.len() => n as usize,
            _ => return Err(format!("gpc state of {} numbers is not one this version wrote", s.len())),
        };
        let (law, predictor) = s[2..].split_at(law_len);
        let mut restored = self.predictor.clone();
        restored.load(predictor).map_err(|e| format!("gpc predictor state: {e}"))?;
        self.law.load_state(law)?;
        self.predictor = restored;
        self.last_tick = if s[0].is_nan() { None } else { Some(s[0] as u64) };
        Ok(())
    }
}

multicon_sdk::export_act!(Gpc);
