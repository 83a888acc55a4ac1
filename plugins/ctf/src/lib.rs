//! `ctf`: a continuous-time plant, simulated exactly at the loop's sampling instants.
//!
//! y(t) = y0 + K·N(s)/D(s)·e^{−θs}·(u(t) − u0) + e(t)
//!
//! with N, D in descending powers of s, a dead time θ that need not be a multiple of the period,
//! an operating point (u0, y0), and white Gaussian measurement noise e of standard deviation
//! `noise_std` from a ChaCha8 generator seeded with `seed`.
//!
//! # Timing
//!
//! The measurement at t_k = kT can only depend on actuator values held before t_k, so the plant
//! runs first in its loop and reads the controller's output through a one-tick-delayed alias,
//! `u = { var = "u", delay = 1 }`: its input at tick k is the value held over [t_k−1, t_k), its
//! output the measurement at t_k. From the controller's side the loop then holds exactly the
//! zero-order-hold model G(z) published on `model` (the model a Smith predictor is given); the
//! plugin itself runs z·G(z) on its input. Before t = 0 the plant rests at (u0, y0): the input
//! read at tick 0 would describe the interval before the start, and is ignored.
//!
//! # Discretization
//!
//! At the first step, when the period is known, K·N/D·e^{−θs} is discretized with
//! `multicon_control`'s exact ZOH (modified z-transform, fractional delay kept), so the output
//! equals the continuous response at every sampling instant. If the loop's period ever changes the
//! plant is discretized again and restarts at rest at its last input and output (approximate).
//!
//! # The `model` output
//!
//! G(z) with the delay folded into the numerator as leading zeros. Its size depends on the period,
//! which the host gives at create time (the instance's loop period); the plugin refuses steps of
//! another period. Stepped at no fixed period (a device emulator in real time) it has no model
//! and the output holds 0/1.

use multicon_control::{ContinuousTf, MeasurementNoise};
use multicon_sdk::{Act, Log, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port, table_index};

mod sampled;
#[cfg(test)]
mod tests;

use sampled::{SampledPlant, folded_model};

const PORTS: &[PortSpec] = &[
    PortSpec::input("u", Shape::scalar())
        .describe("actuator value held over the last period (read the controller with delay = 1)"),
    PortSpec::output("y", Shape::scalar()).describe("measurement at this sampling instant, noise included"),
    PortSpec::output("model", Shape::transfer_function(0, 0))
        .describe("ZOH model G(z) from the controller's output to y, delay folded into the numerator"),
    PortSpec::parameter("num", Shape::vector(0))
        .default(&[1.0])
        .fixed()
        .describe("numerator N(s), descending powers of s"),
    PortSpec::parameter("den", Shape::vector(0))
        .default(&[1.0, 1.0])
        .fixed()
        .describe("denominator D(s), descending powers of s; deg N <= deg D"),
    PortSpec::parameter("gain", Shape::scalar()).default(&[1.0]).describe("gain K multiplying N(s)/D(s)"),
    PortSpec::parameter("dead_time", Shape::scalar())
        .unit("s")
        .default(&[0.0])
        .fixed()
        .describe("dead time θ, any non-negative value"),
    PortSpec::parameter("u0", Shape::scalar()).default(&[0.0]).describe("input at the operating point"),
    PortSpec::parameter("y0", Shape::scalar()).default(&[0.0]).describe("output at the operating point"),
    PortSpec::parameter("noise_std", Shape::scalar())
        .default(&[0.0])
        .describe("standard deviation of white Gaussian measurement noise"),
    PortSpec::parameter("seed", Shape::scalar()).default(&[0.0]).fixed().describe("noise generator seed"),
];

const IN_U: usize = port(PORTS, Role::Input, "u");
const OUT_Y: usize = port(PORTS, Role::Output, "y");
const OUT_MODEL: usize = port(PORTS, Role::Output, "model");

/// Port-table indices.
const PORT_MODEL: usize = table_index(PORTS, Role::Output, "model");
const PORT_GAIN: usize = port(PORTS, Role::Parameter, "gain");
const PORT_U0: usize = port(PORTS, Role::Parameter, "u0");
const PORT_Y0: usize = port(PORTS, Role::Parameter, "y0");
const PORT_NOISE: usize = port(PORTS, Role::Parameter, "noise_std");

/// Relative tolerance when comparing a step's period with the one given at create time.
const PERIOD_TOLERANCE: f64 = 1e-9;

pub struct Ctf {
    /// N(s) as given (K is applied separately so that it can change on line).
    num: Vec<f64>,
    den: Vec<f64>,
    gain: f64,
    dead_time: f64,
    u0: f64,
    y0: f64,
    noise: MeasurementNoise,
    /// The period given at create time, which the model output is sized for; `None`: no model.
    model_period: Option<f64>,
    /// Shape of the model output, fixed at create time.
    model_shape: Shape,
    /// Built at the first step.
    sampled: Option<SampledPlant>,
    /// The `model` output's value for the current period.
    model: Vec<f64>,
    /// Last input and output, in deviation from (u0, y0), noise excluded.
    last: (f64, f64),
}

impl Ctf {
    fn plant(&self, gain: f64) -> Result<ContinuousTf, String> {
        let num: Vec<f64> = self.num.iter().map(|c| gain * c).collect();
        ContinuousTf::new(&num, &self.den).map_err(|e| e.to_string())
    }

    fn sample_at(&self, period: f64) -> Result<SampledPlant, String> {
        if let Some(sized_for) = self.model_period
            && (period - sized_for).abs() > PERIOD_TOLERANCE * sized_for
        {
            return Err(format!(
                "created for a loop period of {sized_for} s (the model output is sized for it), stepped at {period} s"
            ));
        }
        SampledPlant::new(&self.plant(self.gain)?, self.dead_time, period)
    }

    fn model_value(&self, sampled: &SampledPlant) -> Vec<f64> {
        if self.model_period.is_some() {
            folded_model(sampled.model())
        } else {
            multicon_sdk::transfer_function_data(&[0.0], &[1.0], sampled.period())
        }
    }

    /// Build the sampled plant for `period`; at rest at the operating point on the first step,
    /// at the last input and output after a change of period.
    fn resample(&mut self, period: f64) -> Result<(), String> {
        let mut sampled = self.sample_at(period)?;
        if self.sampled.is_some() {
            sampled.rest_at(self.last.0, self.last.1);
        }
        self.model = self.model_value(&sampled);
        self.sampled = Some(sampled);
        Ok(())
    }
}

impl Act for Ctf {
    const INFO: PluginInfo = PluginInfo {
        name: "ctf",
        version: env!("CARGO_PKG_VERSION"),
        description: "Continuous plant y0 + K N(s)/D(s) e^{-θs} (u - u0) + noise, exact ZOH at the loop's period",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
        let dead_time = params.scalar("dead_time")?;
        if dead_time < 0.0 {
            return Err(format!("dead_time must be >= 0, got {dead_time}"));
        }
        let model_period = params.period();
        let mut ctf = Ctf {
            num: params.vector("num")?.to_vec(),
            den: params.vector("den")?.to_vec(),
            gain: params.scalar("gain")?,
            dead_time,
            u0: params.scalar("u0")?,
            y0: params.scalar("y0")?,
            noise: MeasurementNoise::new(params.scalar("noise_std")?, params.whole("seed")?, 0)
                .map_err(|e| format!("noise_std: {e}"))?,
            model_period,
            model_shape: Shape::transfer_function(1, 1),
            sampled: None,
            model: Vec::new(),
            last: (0.0, 0.0),
        };
        let plant = ctf.plant(ctf.gain)?;
        if dead_time == 0.0 && plant.num().len() == plant.den().len() {
            return Err("a biproper transfer function without dead time has direct feedthrough, which a sampled \
                 plant cannot have: add dead time or a lag"
                .into());
        }
        if let Some(period) = model_period {
            let model = folded_model(ctf.sample_at(period)?.model());
            let num_len = model.len() - plant.den().len() - 1;
            ctf.model_shape = Shape::transfer_function(num_len as u32, plant.den().len() as u32);
        }
        Ok(ctf)
    }

    fn port_shape(&self, port: usize) -> Option<Shape> {
        (port == PORT_MODEL).then_some(self.model_shape)
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let u = ctx.scalar(IN_U) - self.u0;
        if !u.is_finite() {
            return Err(format!("input u is not finite: {}", ctx.scalar(IN_U)));
        }
        let first = self.sampled.is_none();
        if self.sampled.as_ref().is_none_or(|s| s.period() != ctx.period) {
            self.resample(ctx.period)?;
        }
        let sampled = self.sampled.as_mut().expect("sampled at this period above");
        // The first input describes the time before the start, when the plant rested at (u0, y0).
        let y = if first {
            0.0
        } else {
            let y = sampled.advance(u);
            self.last = (u, y);
            y
        };
        ctx.set(OUT_Y, self.y0 + y + self.noise.sample());
        ctx.output(OUT_MODEL).copy_from_slice(&self.model);
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        let v = value.scalar();
        let name = Self::INFO.ports[port].name;
        if !v.is_finite() {
            return Err(format!("{name} must be finite, got {v}"));
        }
        match port {
            PORT_GAIN => {
                // Past inputs and outputs are kept: the new gain acts on inputs from now on.
                if let Some(old) = &self.sampled {
                    let mut sampled = SampledPlant::new(&self.plant(v)?, self.dead_time, old.period())?;
                    sampled.set_state(&old.state())?;
                    self.model = self.model_value(&sampled);
                    self.sampled = Some(sampled);
                }
                self.gain = v;
            }
            PORT_U0 => self.u0 = v,
            PORT_Y0 => self.y0 = v,
            PORT_NOISE => self.noise.set_std(v).map_err(|e| format!("noise_std: {e}"))?,
            _ => return Err(Self::INFO.not_changeable(port)),
        }
        Ok(())
    }

    /// State: the period sampled at (NaN before the first step), the generator's position, the
    /// last input and output, then the filter's histories.
    fn save_state(&self) -> Vec<u8> {
        let period = self.sampled.as_ref().map_or(f64::NAN, |s| s.period());
        let mut bytes = Vec::new();
        bytes.extend_from_slice(&period.to_le_bytes());
        bytes.extend_from_slice(&self.noise.position().to_le_bytes());
        for v in [self.last.0, self.last.1].into_iter().chain(self.sampled.iter().flat_map(|s| s.state())) {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        bytes
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        const HEADER: usize = 8 + 16 + 16;
        if bytes.len() < HEADER || !(bytes.len() - HEADER).is_multiple_of(8) {
            return Err(format!("not a ctf state: {} bytes", bytes.len()));
        }
        let f64_at = |i: usize| f64::from_le_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
        let period = f64_at(0);
        let position = u128::from_le_bytes(bytes[8..24].try_into().expect("16 bytes"));
        let last = (f64_at(24), f64_at(32));
        let history: Vec<f64> = (HEADER..bytes.len()).step_by(8).map(f64_at).collect();
        let sampled = if period.is_nan() {
            if !history.is_empty() {
                return Err("state of a plant not yet started holds filter histories".into());
            }
            None
        } else {
            let mut sampled = self.sample_at(period)?;
            if history.len() != sampled.state_len() {
                return Err(format!("state holds {} values, this plant needs {}", history.len(), sampled.state_len()));
            }
            sampled.set_state(&history)?;
            Some(sampled)
        };
        self.model = sampled.as_ref().map(|s| self.model_value(s)).unwrap_or_default();
        self.sampled = sampled;
        self.last = last;
        self.noise.seek(position);
        Ok(())
    }
}

multicon_sdk::export_act!(Ctf);
