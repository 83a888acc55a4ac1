//! What the `mapc` and `gpc` ACTs share (this crate is a library, not a plugin): the multistep
//! law's parameters and outputs, the setpoint trajectory, output and rate limits, and the modes.
//! The mathematics is in `multicon-control` ([`MultistepLaw`], [`SetpointTrajectory`]); the two
//! ACTs differ only in where the free response y° and the step response come from (the Kalman
//! filter predictor's outputs for `mapc`, the CARIMA model's Diophantine identities for `gpc`).
//!
//! Each sample, given y° (j = N1..N2), the step response s_1..s_N2 and U(t−1):
//!
//! ```text
//! w(t+j)    = z^-lag R_n/R_d sp, run on with sp held (R = 1 with the filter off)
//! k         = first row of (GᵀΓ_y G + Γ_u)⁻¹ GᵀΓ_y,  G[j−N1][m] = s_{j−m}
//! ΔU        = clamp(k·(w − y°), −du_max, du_max)
//! U(t)      = clamp(U(t−1) + ΔU, u_min, u_max)
//! ```
//!
//! U(t−1) is the input actually applied over the last period, and y° holds the input at that same
//! value, so the controller cannot wind up: after a limit the next increment starts from what
//! was applied. In manual the output is not written (the operator owns it) and the next
//! increment in auto starts from the operator's value: bumpless by construction. With
//! `sp_track` the setpoint filter follows the measurement in manual, so that back in auto w moves
//! from y to sp through R.

#![forbid(unsafe_code)]

use multicon_control::{Horizon, MultistepLaw, SetpointTrajectory};
use multicon_sdk::{Kind, Mode, Params, PluginInfo, PortSpec, Shape, StepContext, ValueRef};

/// The outputs both ACTs have, first among their outputs (indices [`out`]).
pub const OUTPUTS: [PortSpec; 6] = [
    PortSpec::output("u", Shape::scalar())
        .describe("controller output U(t) = U(t-1) + dU within the limits; not written in manual"),
    PortSpec::output("du", Shape::scalar())
        .describe("increment applied this sample, u - U(t-1), after the limits (0 in manual)"),
    PortSpec::output("w", Shape::vector(0))
        .describe("setpoint trajectory w(t+j), j = n1..n2: the filtered setpoint run on with sp held"),
    PortSpec::output("moves", Shape::vector(0))
        .describe("the optimal plan dU(t)..dU(t+nu-1) before the limits; only the first is applied"),
    PortSpec::output("y_plan", Shape::vector(0))
        .describe("the output trajectory the plan predicts, y_free + G moves, j = n1..n2"),
    PortSpec::output("gain", Shape::vector(0))
        .describe("the gain row k of eq. 4.4.12: dU = k . (w - y_free), recomputed every sample"),
];

/// Indices of the shared outputs among an ACT's outputs.
pub mod out {
    pub const U: usize = 0;
    pub const DU: usize = 1;
    pub const W: usize = 2;
    pub const MOVES: usize = 3;
    pub const Y_PLAN: usize = 4;
    pub const GAIN: usize = 5;
}

/// The parameters both ACTs have, last in their port tables.
pub const PARAMETERS: [PortSpec; 13] = [
    PortSpec::parameter("n1", Shape::scalar())
        .unit("samples")
        .default(&[1.0])
        .fixed()
        .describe("first point of the output horizon, >= 1 (thesis default 1)"),
    PortSpec::parameter("n2", Shape::scalar())
        .unit("samples")
        .default(&[10.0])
        .fixed()
        .describe("last point of the output horizon, >= n1; must exceed the delay (thesis default 10)"),
    PortSpec::parameter("nu", Shape::scalar())
        .default(&[1.0])
        .fixed()
        .describe("control horizon: number of moves, 1 <= nu <= n2 (thesis default 1)"),
    PortSpec::parameter("gamma_y", Shape::vector(0))
        .default(&[1.0])
        .describe("output weights: one for every point, or n2 - n1 + 1 of them (thesis default 1)"),
    PortSpec::parameter("gamma_u", Shape::vector(0))
        .default(&[0.0])
        .describe("move weights: one for every move, or nu of them (thesis default 0)"),
    PortSpec::parameter("sp_filter", Shape::flag())
        .default(&[0.0])
        .describe("setpoint filter R on (thesis spf); off: w = sp"),
    PortSpec::parameter("r_num", Shape::vector(0))
        .default(&[1.0])
        .describe("setpoint filter numerator R_n(z^-1), ascending; R_n(1) = R_d(1) (length fixed)"),
    PortSpec::parameter("r_den", Shape::vector(0))
        .default(&[1.0])
        .describe("setpoint filter denominator R_d(z^-1), ascending, stable (length fixed)"),
    PortSpec::parameter("r_lag", Shape::scalar())
        .unit("samples")
        .default(&[0.0])
        .fixed()
        .describe("setpoint filter delay (thesis Rlag)"),
    PortSpec::parameter("u_min", Shape::scalar())
        .default(&[f64::NEG_INFINITY])
        .non_finite()
        .describe("low output limit"),
    PortSpec::parameter("u_max", Shape::scalar()).default(&[f64::INFINITY]).non_finite().describe("high output limit"),
    PortSpec::parameter("du_max", Shape::scalar())
        .default(&[f64::INFINITY])
        .non_finite()
        .describe("rate limit: largest |u - U(t-1)| per sample, >= 0; inf: none"),
    PortSpec::parameter("sp_track", Shape::flag())
        .default(&[0.0])
        .describe("in manual the setpoint filter follows y, so back in auto w moves from y to sp"),
];

/// An ACT's port table: its `inputs`, the shared [`OUTPUTS`], its own `outputs` and `parameters`,
/// then the shared [`PARAMETERS`]. `N` must be the total, and the names distinct (the build
/// fails otherwise).
pub const fn port_table<const I: usize, const O: usize, const P: usize, const N: usize>(
    inputs: [PortSpec; I],
    outputs: [PortSpec; O],
    parameters: [PortSpec; P],
) -> [PortSpec; N] {
    assert!(N == I + OUTPUTS.len() + O + P + PARAMETERS.len(), "N is not the number of ports");
    let mut table = [PARAMETERS[0]; N];
    let mut n = 0;
    let mut i = 0;
    while i < I {
        table[n] = inputs[i];
        (n, i) = (n + 1, i + 1);
    }
    i = 0;
    while i < OUTPUTS.len() {
        table[n] = OUTPUTS[i];
        (n, i) = (n + 1, i + 1);
    }
    i = 0;
    while i < O {
        table[n] = outputs[i];
        (n, i) = (n + 1, i + 1);
    }
    i = 0;
    while i < P {
        table[n] = parameters[i];
        (n, i) = (n + 1, i + 1);
    }
    i = 0;
    while i < PARAMETERS.len() {
        table[n] = PARAMETERS[i];
        (n, i) = (n + 1, i + 1);
    }
    // The host refuses two ports of one name (config aliases name ports): refuse it here first.
    multicon_sdk::assert_unique_names(&table);
    table
}

/// The input port `fault` both ACTs have: the upstream estimator's or predictor's flag.
pub const fn fault_input(upstream: &'static str) -> PortSpec {
    PortSpec::input("fault", Shape::flag()).default(&[0.0]).describe(upstream)
}

/// While the upstream fault flag is set, the step fails with this reason (docs/adaptive.md,
/// "Faults"): outputs held, the loop in manual.
pub fn check_fault(fault: bool, upstream: &str) -> Result<(), String> {
    if fault {
        Err(format!(
            "input 'fault' is set: the {upstream} cannot be trusted; the loop stays in manual until it clears and the operator returns it to auto"
        ))
    } else {
        Ok(())
    }
}

/// Output and rate limits.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Limits {
    u_min: f64,
    u_max: f64,
    du_max: f64,
}

impl Limits {
    fn check(self) -> Result<Limits, String> {
        let Limits { u_min, u_max, du_max } = self;
        if u_min.is_nan() || u_max.is_nan() || u_min > u_max {
            return Err(format!("limits must satisfy u_min <= u_max, got u_min = {u_min}, u_max = {u_max}"));
        }
        if du_max.is_nan() || du_max < 0.0 {
            return Err(format!("the rate limit du_max must be >= 0, got {du_max}"));
        }
        Ok(self)
    }

    /// U(t) from U(t−1) and the unconstrained ΔU: the move limited first, then the level.
    fn apply(&self, base: f64, du: f64) -> f64 {
        (base + du.clamp(-self.du_max, self.du_max)).clamp(self.u_min, self.u_max)
    }
}

/// One sample's data, wherever it came from.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// The setpoint sp(t).
    pub sp: f64,
    /// The measurement y(t), for setpoint tracking in manual (`None`: not available).
    pub measurement: Option<f64>,
    /// U(t−1): the input applied over the last period, which y° holds.
    pub base: f64,
    /// The free response y°(t+j|t), j = N1..N2.
    pub y_free: &'a [f64],
    /// The step response s_1..s_N2 of the current model.
    pub step: &'a [f64],
}

/// The multistep controller as both ACTs run it. Allocates only in [`create`](Self::create).
pub struct Multistep {
    horizon: Horizon,
    law: MultistepLaw,
    trajectory: SetpointTrajectory,
    limits: Limits,
    sp_track: bool,
    /// The weights and filter as given, for changing one of a pair on line.
    gamma_y: Vec<f64>,
    gamma_u: Vec<f64>,
    r_num: Vec<f64>,
    r_den: Vec<f64>,
    w: Vec<f64>,
    moves: Vec<f64>,
    y_plan: Vec<f64>,
}

fn whole(params: &Params<'_>, name: &str) -> Result<usize, String> {
    params.count(name)
}

impl Multistep {
    /// From the shared parameters.
    pub fn create(params: &Params<'_>) -> Result<Multistep, String> {
        let horizon = Horizon::new(whole(params, "n1")?, whole(params, "n2")?, whole(params, "nu")?)
            .map_err(|e| e.to_string())?;
        // The law keeps matrices of the control horizon by the output horizon.
        let (outputs, nu) = (horizon.outputs(), horizon.nu);
        multicon_sdk::limits::check_values(
            &format!("horizons of {outputs} outputs and {nu} moves"),
            outputs.saturating_add(nu).saturating_mul(nu).saturating_mul(4).saturating_add(outputs.saturating_mul(8)),
        )?;
        let (gamma_y, gamma_u) = (params.vector("gamma_y")?, params.vector("gamma_u")?);
        let law = MultistepLaw::new(horizon, gamma_y, gamma_u).map_err(|e| e.to_string())?;
        let (r_num, r_den) = (params.vector("r_num")?, params.vector("r_den")?);
        let trajectory = SetpointTrajectory::new(r_num, r_den, whole(params, "r_lag")?, params.flag("sp_filter")?)
            .map_err(|e| format!("setpoint filter: {e}"))?;
        let limits = Limits {
            u_min: params.get("u_min")?.scalar(),
            u_max: params.get("u_max")?.scalar(),
            du_max: params.get("du_max")?.scalar(),
        }
        .check()?;
        let ny = horizon.outputs();
        Ok(Multistep {
            horizon,
            law,
            trajectory,
            limits,
            sp_track: params.flag("sp_track")?,
            gamma_y: gamma_y.to_vec(),
            gamma_u: gamma_u.to_vec(),
            r_num: r_num.to_vec(),
            r_den: r_den.to_vec(),
            w: vec![0.0; ny],
            moves: vec![0.0; horizon.nu],
            y_plan: vec![0.0; ny],
        })
    }

    /// The horizons.
    pub fn horizon(&self) -> Horizon {
        self.horizon
    }

    /// The shapes of the shared outputs, and of an ACT's own vectors over the output horizon
    /// (`outputs` long) or the horizon's end (`n2` long), by name.
    pub fn port_shape(&self, port: &PortSpec) -> Option<Shape> {
        let len = match port.name {
            "w" | "y_plan" | "gain" => self.horizon.outputs(),
            "moves" => self.horizon.nu,
            _ => return None,
        };
        Some(Shape::vector(len as u32))
    }

    /// An on-line change of a shared parameter (`None`: `name` is not one of them).
    pub fn set_param(&mut self, name: &str, value: ValueRef<'_>) -> Option<Result<(), String>> {
        let v = value.scalar();
        let limits = |l: Limits| l.check();
        let result = match name {
            "gamma_y" | "gamma_u" => {
                let (gy, gu) = if name == "gamma_y" {
                    (value.as_slice(), &self.gamma_u[..])
                } else {
                    (&self.gamma_y[..], value.as_slice())
                };
                self.law.set_weights(gy, gu).map_err(|e| e.to_string()).map(|()| {
                    let mine = if name == "gamma_y" { &mut self.gamma_y } else { &mut self.gamma_u };
                    mine.copy_from_slice(value.as_slice());
                })
            }
            "r_num" | "r_den" => {
                let (num, den) = if name == "r_num" {
                    (value.as_slice(), &self.r_den[..])
                } else {
                    (&self.r_num[..], value.as_slice())
                };
                self.trajectory.set_coefficients(num, den).map_err(|e| format!("setpoint filter: {e}")).map(|()| {
                    let mine = if name == "r_num" { &mut self.r_num } else { &mut self.r_den };
                    mine.copy_from_slice(value.as_slice());
                })
            }
            "sp_filter" => {
                self.trajectory.set_enabled(value.flag());
                Ok(())
            }
            "sp_track" => {
                self.sp_track = value.flag();
                Ok(())
            }
            "u_min" => limits(Limits { u_min: v, ..self.limits }).map(|l| self.limits = l),
            "u_max" => limits(Limits { u_max: v, ..self.limits }).map(|l| self.limits = l),
            "du_max" => limits(Limits { du_max: v, ..self.limits }).map(|l| self.limits = l),
            _ => return None,
        };
        Some(result)
    }

    /// The state a snapshot keeps: the setpoint trajectory's (the gain row, the plan and the
    /// outputs are computed afresh every sample; the parameters are the instance's own).
    pub fn save_state(&self) -> Vec<f64> {
        self.trajectory.save()
    }

    /// Restore what [`save_state`](Self::save_state) wrote.
    pub fn load_state(&mut self, state: &[f64]) -> Result<(), String> {
        self.trajectory.load(state).map_err(|e| format!("setpoint trajectory: {e}"))
    }

    /// One sample: the gain row from the step response, the setpoint trajectory, the plan, and in
    /// auto the output. Writes the shared outputs ([`out`]). Does not allocate.
    pub fn step(&mut self, ctx: &mut StepContext<'_>, sample: Sample<'_>) -> Result<(), String> {
        let Sample { sp, measurement, base, y_free, step } = sample;
        if !sp.is_finite() {
            return Err(format!("setpoint {sp} is not finite"));
        }
        if !base.is_finite() {
            return Err(format!("the last applied input U(t-1) = {base} is not finite"));
        }
        if let Some(bad) = y_free.iter().find(|y| !y.is_finite()) {
            return Err(format!("the free response y_free holds {bad}"));
        }
        self.law.update(step).map_err(|e| format!("the model's step response: {e}"))?;
        if ctx.mode == Mode::Manual
            && self.sp_track
            && let Some(y) = measurement
        {
            self.trajectory.restart_at(Some(y));
        }
        self.trajectory.next(sp, self.horizon.n1, &mut self.w);
        self.law.plan(&self.w, y_free, &mut self.moves);
        self.law.predicted(y_free, &self.moves, &mut self.y_plan);
        let du = if ctx.mode == Mode::Auto {
            let u = self.limits.apply(base, self.moves[0]);
            ctx.set(out::U, u);
            u - base
        } else {
            0.0
        };
        ctx.set(out::DU, du);
        ctx.output(out::W).copy_from_slice(&self.w);
        ctx.output(out::MOVES).copy_from_slice(&self.moves);
        ctx.output(out::Y_PLAN).copy_from_slice(&self.y_plan);
        ctx.output(out::GAIN).copy_from_slice(self.law.gain());
        Ok(())
    }
}

/// `info`'s defaults with `values` given by name, each in the shape its port declares (a vector
/// as long as its value): for tests and benchmarks that drive an ACT directly.
///
/// # Panics
/// On a name `info` has no parameter of.
pub fn params_with<'a>(info: &'static PluginInfo, values: &[(&str, &'a [f64])]) -> Params<'a> {
    values.iter().fold(Params::defaults(info), |p, &(name, value)| {
        let index = info.port_index(name).unwrap_or_else(|| panic!("{} has no port '{name}'", info.name));
        let shape = match info.ports[index].shape.kind {
            Kind::Vector => Shape::vector(value.len() as u32),
            _ => info.ports[index].shape,
        };
        p.with(name, shape, value)
    })
}
