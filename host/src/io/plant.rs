//! The emulated device's process: the `csth` plugin (the stirred tank heater of thesis section
//! 5.5), loaded through the plugin ABI like any instance the host runs, stepped over the
//! intervals between requests with the valve and flow held (the model is exact for any
//! interval, so irregular steps lose nothing), and its register map.
//!
//! Why the ABI and not the plugin crate's Rust API: linking the plugin's rlib would put its
//! `multicon_plugin_descriptor` C symbol into every program that links the host library, and
//! a test that also links another plugin crate would then fail to link. Through the ABI the
//! emulator runs the very shared library a simulation runs, with the same parameters.

use crate::ffi::plugin::{Instance, PluginRegistry, Tick, default_search_path, env_search_path};
use crate::modbus::scaling::Scale;
use multicon_sdk::{Mode, Role};
use std::path::{Path, PathBuf};

/// Register map. Inputs (function 4): what the device measures.
pub const IN_TEMPERATURE: usize = 0;
pub const IN_FLOW: usize = 1;
pub const IN_VALVE_APPLIED: usize = 2;
/// Holdings (functions 3, 6, 16): what the host sets.
pub const HOLD_VALVE: usize = 0;
pub const HOLD_FLOW: usize = 1;
pub const HOLD_THERMOCOUPLE: usize = 2;

/// 0-4000 counts for every analog register: the nominal point (50 %, 50 cm³/s) is exact.
pub const RAW: (f64, f64) = (0.0, 4000.0);
/// °C.
pub const TEMPERATURE_RANGE: (f64, f64) = (0.0, 100.0);
/// cm³/s.
pub const FLOW_RANGE: (f64, f64) = (0.0, 200.0);
/// %.
pub const VALVE_RANGE: (f64, f64) = (0.0, 100.0);

pub fn temperature_scale() -> Scale {
    Scale::new(RAW, TEMPERATURE_RANGE).expect("valid ranges")
}
pub fn flow_scale() -> Scale {
    Scale::new(RAW, FLOW_RANGE).expect("valid ranges")
}
pub fn valve_scale() -> Scale {
    Scale::new(RAW, VALVE_RANGE).expect("valid ranges")
}

/// What the process holds between two requests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Held {
    pub valve: f64,
    pub flow: f64,
    pub thermocouple: f64,
}

/// What the device measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Readings {
    pub temperature: f64,
    pub flow: f64,
    pub valve_applied: f64,
}

pub struct CsthPlant {
    instance: Instance,
    /// Input ports' positions among the inputs: valve, inlet_flow, thermocouple.
    inputs: [usize; 3],
    /// Output ports' positions among the outputs: temperature, flow, valve_applied.
    outputs: [usize; 3],
    buffers: Vec<Vec<f64>>,
    time: f64,
    tick: u64,
}

impl CsthPlant {
    /// Load `csth` from the plugin path (then `MULTICON_PLUGIN_PATH`, then next to the binary)
    /// and create it with `params` (name, TOML value) over the ports' defaults.
    pub fn load(plugin_path: &[PathBuf], params: &[(String, toml::Value)]) -> Result<CsthPlant, String> {
        let mut search = plugin_path.to_vec();
        search.extend(env_search_path());
        search.extend(default_search_path());
        let library = PluginRegistry::new(search).get("csth", Path::new("."))?;
        if let Some((name, _)) =
            params.iter().find(|(n, _)| library.port_index(n).is_none_or(|p| library.ports[p].role != Role::Parameter))
        {
            return Err(format!("csth has no parameter '{name}'"));
        }
        let mut values = Vec::new();
        for port in library.ports.iter().filter(|p| p.role == Role::Parameter) {
            let value = match params.iter().rev().find(|(n, _)| *n == port.name) {
                Some((_, v)) => crate::values::value_for_port(v, port.shape, crate::values::Numbers::of(port))
                    .map_err(|e| format!("{}: {e}", port.name))?,
                None => crate::values::default_value(port),
            };
            values.push(value);
        }
        let position = |role: Role, name: &str| {
            library
                .ports
                .iter()
                .filter(|p| p.role == role)
                .position(|p| p.name == name)
                .ok_or(format!("csth has no {name}"))
        };
        let inputs = [
            position(Role::Input, "valve")?,
            position(Role::Input, "inlet_flow")?,
            position(Role::Input, "thermocouple")?,
        ];
        let outputs = [
            position(Role::Output, "temperature")?,
            position(Role::Output, "flow")?,
            position(Role::Output, "valve_applied")?,
        ];
        // Period 0: the emulator steps the model at whatever intervals real time gives.
        let instance = Instance::create(library.clone(), "csth", &values, 0.0)?;
        let buffers = instance.output_shapes().iter().map(|s| vec![0.0; s.len()]).collect();
        let mut plant = CsthPlant { instance, inputs, outputs, buffers, time: 0.0, tick: 0 };
        // The plugin's first step only reads the heater at rest at its nominal point.
        plant.step(Held { valve: 0.0, flow: 0.0, thermocouple: 1.0 }, 1.0, 0.0)?;
        Ok(plant)
    }

    /// Hold `held` until model time `time` (seconds; earlier times change nothing) and read the
    /// measurements there.
    pub fn advance(&mut self, time: f64, held: Held) -> Result<Readings, String> {
        // Below a microsecond of model time there is nothing to integrate.
        if time - self.time > 1e-6 {
            self.step(held, time - self.time, time)?;
            self.time = time;
        }
        Ok(self.readings())
    }

    pub fn readings(&self) -> Readings {
        let [t, f, v] = self.outputs;
        Readings { temperature: self.buffers[t][0], flow: self.buffers[f][0], valve_applied: self.buffers[v][0] }
    }

    /// One step over `period` seconds ending at `time`.
    fn step(&mut self, held: Held, period: f64, time: f64) -> Result<(), String> {
        let mut data: Vec<Vec<f64>> = self.instance.input_shapes().iter().map(|s| vec![0.0; s.len()]).collect();
        let [valve, flow, thermocouple] = self.inputs;
        data[valve][0] = held.valve;
        data[flow][0] = held.flow;
        data[thermocouple][0] = held.thermocouple;
        let tick = Tick { time, period, tick: self.tick, mode: Mode::Auto };
        self.instance.step(tick, |i| &data[i][..], &mut self.buffers)?;
        self.tick += 1;
        Ok(())
    }
}
