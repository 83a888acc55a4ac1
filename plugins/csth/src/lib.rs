//! `csth`: the continuous stirred tank heater of thesis section 5.5 (Table 5.1).
//!
//! Steam valve (%) → exit water temperature (°C) at thermocouple 1, 2 or 3, with the inlet water
//! flow (cm³/s) as the disturbance. One tank model ([`tank`]) feeds a transport delay, the exit
//! pipe ([`pipe`]), tapped at the three thermocouples ([`thermocouples`]). The thermocouple is an
//! input: switching it reads another point of the same pipe, which is how the thesis changed the
//! process delay on line, and it is bumpless in the sense that matters — the reading jumps only by
//! what really differs between the two points at that instant.
//!
//! At the nominal point (50 % steam, 50 cm³/s at 5 °C, 35 °C in the tank) each thermocouple's
//! steam response is exactly Table 5.1's FOPDT (#1: 0.76 °C/%, 70 s, 8 s; #2: 0.76, 70, 46;
//! #3: 0.75, 70 (the table says 68), 78); away from it the energy balance makes gain and time
//! constant depend on the flow, as the thesis remarks. The valve is limited to 0–100 %; boiling
//! is not modelled (at the nominal flow the valve's range spans 5–73 °C). The tank's level, and
//! with it the pipe's delays, are taken as constant.
//!
//! # Timing
//!
//! As for every sampled plant here: run it first in the loop and read the valve (and the inlet
//! flow) with `delay = 1`, so its inputs at tick k are the values held over [t_k−1, t_k) and its
//! outputs the measurements at t_k. The controller then sees exactly the ZOH model on `model`.
//! Before t = 0 the heater rests at the nominal point; inputs read at tick 0 are ignored.

use multicon_control::MeasurementNoise;
use multicon_sdk::{Act, Log, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port, table_index};

pub mod pipe;
pub mod tank;
#[cfg(test)]
mod tests;
pub mod thermocouples;

use pipe::{Interval, TankAndPipe};
use tank::{OperatingPoint, Tank};
use thermocouples::{Thermocouples, model_values};

const PORTS: &[PortSpec] = &[
    PortSpec::input("valve", Shape::scalar())
        .unit("%")
        .default(&[50.0])
        .describe("steam valve opening held over the last period (read with delay = 1); limited to 0-100"),
    PortSpec::input("inlet_flow", Shape::scalar())
        .unit("cm3/s")
        .default(&[50.0])
        .describe("inlet water flow held over the last period (the disturbance)"),
    PortSpec::input("thermocouple", Shape::scalar())
        .unit("#")
        .default(&[1.0])
        .describe("which thermocouple along the exit pipe is read: 1, 2 or 3"),
    PortSpec::output("temperature", Shape::scalar())
        .unit("degC")
        .describe("exit water temperature at the selected thermocouple, noise included"),
    PortSpec::output("flow", Shape::scalar())
        .unit("cm3/s")
        .describe("measured inlet flow over the last period, noise included"),
    PortSpec::output("valve_applied", Shape::scalar())
        .unit("%")
        .describe("valve opening actually held over the last period, after the 0-100 % limits"),
    PortSpec::output("model", Shape::transfer_function(0, 0)).describe(
        "selected thermocouple's FOPDT as ZOH model from the controller's output, delay folded \
         into the numerator, padded to the longest thermocouple's length",
    ),
    PortSpec::parameter("gains", Shape::vector(3))
        .unit("degC/%")
        .default(&[0.76, 0.76, 0.75])
        .fixed()
        .describe("steam gain at thermocouples 1-3 at the nominal point (Table 5.1)"),
    PortSpec::parameter("time_constant", Shape::scalar())
        .unit("s")
        .default(&[70.0])
        .fixed()
        .describe("tank time constant at the nominal flow (Table 5.1, #1 and #2)"),
    PortSpec::parameter("dead_times", Shape::vector(3))
        .unit("s")
        .default(&[8.0, 46.0, 78.0])
        .fixed()
        .describe("transport delay from the tank to thermocouples 1-3 (Table 5.1)"),
    PortSpec::parameter("operating_valve", Shape::scalar())
        .unit("%")
        .default(&[50.0])
        .fixed()
        .describe("steam valve opening at the nominal point"),
    PortSpec::parameter("operating_temperature", Shape::scalar())
        .unit("degC")
        .default(&[35.0])
        .fixed()
        .describe("tank (thermocouple 1) temperature at the nominal point"),
    PortSpec::parameter("nominal_flow", Shape::scalar())
        .unit("cm3/s")
        .default(&[50.0])
        .fixed()
        .describe("inlet flow at the nominal point"),
    PortSpec::parameter("inlet_temperature", Shape::scalar())
        .unit("degC")
        .default(&[5.0])
        .describe("inlet water temperature"),
    PortSpec::parameter("ambient_temperature", Shape::scalar())
        .unit("degC")
        .default(&[20.0])
        .fixed()
        .describe("room temperature the exit pipe loses heat to"),
    PortSpec::parameter("noise_std", Shape::scalar())
        .unit("degC")
        .default(&[0.0])
        .describe("standard deviation of white temperature measurement noise"),
    PortSpec::parameter("flow_noise_std", Shape::scalar())
        .unit("cm3/s")
        .default(&[0.0])
        .describe("standard deviation of white flow measurement noise"),
    PortSpec::parameter("seed", Shape::scalar()).default(&[0.0]).fixed().describe("noise generator seed"),
];

const IN_VALVE: usize = port(PORTS, Role::Input, "valve");
const IN_FLOW: usize = port(PORTS, Role::Input, "inlet_flow");
const IN_THERMOCOUPLE: usize = port(PORTS, Role::Input, "thermocouple");
const OUT_TEMPERATURE: usize = port(PORTS, Role::Output, "temperature");
const OUT_FLOW: usize = port(PORTS, Role::Output, "flow");
const OUT_VALVE: usize = port(PORTS, Role::Output, "valve_applied");
const OUT_MODEL: usize = port(PORTS, Role::Output, "model");

/// Port-table indices.
const PORT_MODEL: usize = table_index(PORTS, Role::Output, "model");
const PORT_INLET_TEMPERATURE: usize = port(PORTS, Role::Parameter, "inlet_temperature");
const PORT_NOISE: usize = port(PORTS, Role::Parameter, "noise_std");
const PORT_FLOW_NOISE: usize = port(PORTS, Role::Parameter, "flow_noise_std");

const VALVE_MIN: f64 = 0.0;
const VALVE_MAX: f64 = 100.0;
/// Relative tolerance when comparing a step's period with the one given at create time.
const PERIOD_TOLERANCE: f64 = 1e-9;

pub struct Csth {
    line: TankAndPipe,
    thermocouples: Thermocouples,
    nominal: OperatingPoint,
    temperature_noise: MeasurementNoise,
    flow_noise: MeasurementNoise,
    /// The period given at create time, which the model output is sized for; `None`: no model.
    model_period: Option<f64>,
    model_shape: Shape,
    /// Each thermocouple's model value at `models_period`.
    models: Vec<Vec<f64>>,
    models_period: f64,
    /// False until the first step (whose inputs describe the time before the start).
    started: bool,
    /// Valve and flow held over the last interval.
    applied: (f64, f64),
}

impl Csth {
    fn check_period(&self, period: f64) -> Result<(), String> {
        if !(period.is_finite() && period > 0.0) {
            return Err(format!("the loop's period must be positive, got {period}"));
        }
        if let Some(sized_for) = self.model_period
            && (period - sized_for).abs() > PERIOD_TOLERANCE * sized_for
        {
            return Err(format!(
                "created for a loop period of {sized_for} s (the model output is sized for it), stepped at {period} s"
            ));
        }
        Ok(())
    }

    /// Every thermocouple's model value at `period`.
    fn model_values_at(&self, period: f64) -> Result<Vec<Vec<f64>>, String> {
        if self.model_period.is_none() {
            let none = multicon_sdk::transfer_function_data(&[0.0], &[1.0], period);
            return Ok(vec![none; thermocouples::COUNT]);
        }
        let models = (0..thermocouples::COUNT)
            .map(|k| self.thermocouples.model(k, self.nominal.time_constant, period))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(model_values(&models))
    }
}

impl Act for Csth {
    const INFO: PluginInfo = PluginInfo {
        name: "csth",
        version: env!("CARGO_PKG_VERSION"),
        description: "Continuous stirred tank heater (Lau 1990, Table 5.1): steam valve -> exit temperature at \
                      thermocouple 1, 2 or 3; inlet-flow disturbance",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
        let gains = params.vector("gains")?;
        let nominal = OperatingPoint {
            gain: gains.first().copied().unwrap_or(0.0),
            time_constant: params.scalar("time_constant")?,
            valve: params.scalar("operating_valve")?,
            flow: params.scalar("nominal_flow")?,
            temperature: params.scalar("operating_temperature")?,
            inlet_temperature: params.scalar("inlet_temperature")?,
        };
        let thermocouples =
            Thermocouples::new(gains, params.vector("dead_times")?, params.scalar("ambient_temperature")?)?;
        let model_period = params.period();
        let seed = params.whole("seed")?;
        let line =
            TankAndPipe::at_rest(Tank::identified(&nominal)?, nominal.temperature, thermocouples.longest_dead_time());
        let mut csth = Csth {
            line,
            thermocouples,
            nominal,
            temperature_noise: MeasurementNoise::new(params.scalar("noise_std")?, seed, 0)
                .map_err(|e| format!("noise_std: {e}"))?,
            flow_noise: MeasurementNoise::new(params.scalar("flow_noise_std")?, seed, 1)
                .map_err(|e| format!("flow_noise_std: {e}"))?,
            model_period,
            model_shape: Shape::transfer_function(1, 1),
            models: Vec::new(),
            models_period: f64::NAN,
            started: false,
            applied: (nominal.valve, nominal.flow),
        };
        if let Some(period) = model_period {
            // The pipe keeps one interval per period over the longest dead time.
            let longest = csth.thermocouples.longest_dead_time();
            let intervals = (longest / period).ceil() as usize; // saturating
            multicon_sdk::limits::check_bytes(
                &format!("the exit pipe's history ({longest} s of dead time in periods of {period} s)"),
                intervals.saturating_add(2).saturating_mul(size_of::<Interval>()),
            )?;
            let models = csth.model_values_at(period)?;
            csth.model_shape = Shape::transfer_function((models[0].len() - 3) as u32, 2);
        }
        Ok(csth)
    }

    fn port_shape(&self, port: usize) -> Option<Shape> {
        (port == PORT_MODEL).then_some(self.model_shape)
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let (valve, flow) = (ctx.scalar(IN_VALVE), ctx.scalar(IN_FLOW));
        if !(valve.is_finite() && flow.is_finite()) {
            return Err(format!("inputs must be finite: valve {valve}, inlet_flow {flow}"));
        }
        let k = Thermocouples::select(ctx.scalar(IN_THERMOCOUPLE))?;
        if ctx.period != self.models_period {
            self.check_period(ctx.period)?;
            self.models = self.model_values_at(ctx.period)?;
            self.models_period = ctx.period;
        }
        // The first step's inputs describe the time before the start, when the heater rested at
        // the nominal point: nothing to advance.
        if self.started {
            // Water cannot flow backwards; the valve stops at its ends.
            self.applied = (valve.clamp(VALVE_MIN, VALVE_MAX), flow.max(0.0));
            self.line.advance(self.applied.0, self.applied.1, ctx.period);
        }
        self.started = true;
        let temperature = self.thermocouples.reading(k, &self.line) + self.temperature_noise.sample();
        ctx.set(OUT_TEMPERATURE, temperature);
        ctx.set(OUT_FLOW, self.applied.1 + self.flow_noise.sample());
        ctx.set(OUT_VALVE, self.applied.0);
        ctx.output(OUT_MODEL).copy_from_slice(&self.models[k]);
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        let v = value.scalar();
        match port {
            // A disturbance: the tank's balance changes, the steam characteristic stays.
            PORT_INLET_TEMPERATURE => {
                if !v.is_finite() {
                    return Err(format!("inlet_temperature must be finite, got {v}"));
                }
                self.line.tank.inlet_temperature = v;
            }
            PORT_NOISE => self.temperature_noise.set_std(v).map_err(|e| format!("noise_std: {e}"))?,
            PORT_FLOW_NOISE => self.flow_noise.set_std(v).map_err(|e| format!("flow_noise_std: {e}"))?,
            _ => return Err(Self::INFO.not_changeable(port)),
        }
        Ok(())
    }

    /// State: both generators' positions, then as f64s: started, the applied valve and flow,
    /// the inlet temperature, the rest temperature, and the pipe's history, five values per
    /// interval (start temperature, valve, flow, inlet temperature, duration).
    fn save_state(&self) -> Vec<u8> {
        let mut bytes = Vec::new();
        bytes.extend_from_slice(&self.temperature_noise.position().to_le_bytes());
        bytes.extend_from_slice(&self.flow_noise.position().to_le_bytes());
        let (rest, history) = self.line.history();
        let header =
            [f64::from(u8::from(self.started)), self.applied.0, self.applied.1, self.line.tank.inlet_temperature, rest];
        let intervals = history.flat_map(|i| [i.start, i.valve, i.flow, i.inlet, i.duration]);
        for v in header.into_iter().chain(intervals) {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        bytes
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        const POSITIONS: usize = 32;
        const HEADER: usize = 5;
        const INTERVAL: usize = 5;
        if bytes.len() < POSITIONS + 8 * HEADER || !(bytes.len() - POSITIONS - 8 * HEADER).is_multiple_of(8 * INTERVAL)
        {
            return Err(format!("not a csth state: {} bytes", bytes.len()));
        }
        let position = |i: usize| u128::from_le_bytes(bytes[i..i + 16].try_into().expect("16 bytes"));
        let values: Vec<f64> =
            bytes[POSITIONS..].chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect();
        if values.iter().any(|v| !v.is_finite()) {
            return Err("csth state holds a value that is not finite".into());
        }
        let intervals = values[HEADER..].chunks_exact(INTERVAL).map(|c| Interval {
            start: c[0],
            valve: c[1],
            flow: c[2],
            inlet: c[3],
            duration: c[4],
        });
        self.line.restore(values[4], intervals);
        self.started = values[0] != 0.0;
        self.applied = (values[1], values[2]);
        self.line.tank.inlet_temperature = values[3];
        self.temperature_noise.seek(position(0));
        self.flow_noise.seek(position(16));
        Ok(())
    }
}

multicon_sdk::export_act!(Csth);
