//! `filter`: one rational filter applied elementwise to a vector of `n` signals,
//!
//! ```text
//! y_i(t) = z^-d N(z^-1)/D(z^-1) u_i(t),   i.e.   D(z^-1) y_i(t) = N(z^-1) u_i(t - d),   i = 0..n-1
//! ```
//!
//! so that one plugin serves as regressor filter (a vector) and as controller output filter
//! (n = 1) in the same config, as thesis section 6.2 recommendation 3 asks.
//!
//! Each element starts at rest at its first input (output K u_i(0), K = N(1)/D(1); an
//! integrating filter starts from zero), so a signal with an operating point does not start
//! with a transient.
//!
//! Modes: by default the filter runs in manual as in auto (a regressor filter must keep
//! filtering while an operator excites the plant). With `manual_hold` on (a filter whose output
//! is the manipulated variable) the output is not written in manual, and each element is kept at
//! rest at the held output (input y/K): back in auto, the output starts from the operator's value
//! and moves to the filtered input with the filter's own dynamics.

mod bank;
#[cfg(test)]
mod tests;

use bank::FilterBank;
use multicon_control::{Coefficients, Polynomial};
use multicon_sdk::{
    Act, Log, Mode, ModelOutput, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port, table_index,
};

const PORTS: &[PortSpec] = &[
    PortSpec::input("u", Shape::vector(0)).describe("n signals to filter"),
    PortSpec::output("y", Shape::vector(0)).unit("=u").describe("the n filtered signals, element by element"),
    PortSpec::output("model", Shape::transfer_function(0, 0))
        .describe("the filter z^-d N/D (delay folded into the numerator)"),
    PortSpec::z_numerator(),
    PortSpec::z_denominator(),
    PortSpec::delay_samples(),
    PortSpec::parameter("n", Shape::scalar()).default(&[1.0]).fixed().describe("number of signals, >= 1"),
    PortSpec::parameter("manual_hold", Shape::flag())
        .default(&[0.0])
        .describe("in manual, hold y (the operator's) and resume from it in auto"),
];

const IN_U: usize = port(PORTS, Role::Input, "u");
const OUT_Y: usize = port(PORTS, Role::Output, "y");
const OUT_MODEL: usize = port(PORTS, Role::Output, "model");

const PORT_U: usize = table_index(PORTS, Role::Input, "u");
const PORT_Y: usize = table_index(PORTS, Role::Output, "y");
const PORT_MODEL: usize = table_index(PORTS, Role::Output, "model");
const PORT_NUM: usize = port(PORTS, Role::Parameter, "num");
const PORT_DEN: usize = port(PORTS, Role::Parameter, "den");
const PORT_MANUAL_HOLD: usize = port(PORTS, Role::Parameter, "manual_hold");

pub struct FilterAct {
    bank: FilterBank,
    /// The coefficients as given, for changing one polynomial on line.
    given: Coefficients,
    manual_hold: bool,
    /// The `model` output: z^-d N/D, the delay folded into the numerator.
    model: ModelOutput,
}

impl Act for FilterAct {
    const INFO: PluginInfo = PluginInfo {
        name: "filter",
        version: env!("CARGO_PKG_VERSION"),
        description: "Rational filter z^-d N(z^-1)/D(z^-1) applied elementwise to a vector of n signals",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
        let (num, den) = (params.vector("num")?.to_vec(), params.vector("den")?.to_vec());
        let n = params.count("n")?;
        if n == 0 || n > u32::MAX as usize {
            return Err(format!("n must be at least 1, got {n}"));
        }
        let bank = FilterBank::new(&num, &den, params.count("delay")?, n)?;
        let manual_hold = params.flag("manual_hold")?;
        let given = Coefficients::new(&num, &den);
        Ok(FilterAct { bank, given, manual_hold, model: ModelOutput::default() })
    }

    fn port_shape(&self, port: usize) -> Option<Shape> {
        match port {
            PORT_U | PORT_Y => Some(Shape::vector(self.bank.len() as u32)),
            PORT_MODEL => {
                let f = self.bank.prototype();
                Some(Shape::transfer_function(f.folded_num().len() as u32, f.den().len() as u32))
            }
            _ => None,
        }
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let u = ctx.input(IN_U).data;
        if u.len() != self.bank.len() {
            return Err(format!("input u has {} elements, this filter has n = {}", u.len(), self.bank.len()));
        }
        if let Some(bad) = u.iter().find(|x| !x.is_finite()) {
            return Err(format!("input u holds {bad}"));
        }
        if ctx.mode == Mode::Manual && self.manual_hold {
            self.bank.hold_at(ctx.output(OUT_Y), u);
        } else {
            self.bank.step(u, ctx.output(OUT_Y));
        }
        let f = self.bank.prototype();
        let model = self.model.get(ctx.period, || (f.folded_num(), f.den().to_vec()));
        ctx.output(OUT_MODEL).copy_from_slice(model);
        Ok(())
    }

    /// Back to auto with `manual_hold`: rest at the output as it is now, which the operator may
    /// have changed since the last sample.
    fn set_mode(&mut self, mode: Mode, ctx: &mut StepContext<'_>) -> Result<(), String> {
        if mode == Mode::Auto && self.manual_hold {
            let u = ctx.input(IN_U).data;
            self.bank.hold_at(ctx.output(OUT_Y), u);
        }
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        match port {
            PORT_NUM | PORT_DEN => {
                let which = if port == PORT_NUM { Polynomial::Num } else { Polynomial::Den };
                let given = self.given.replacing(which, value.as_slice());
                self.bank.set_coefficients(&given.num, &given.den)?;
                self.given = given;
                self.model.invalidate();
                Ok(())
            }
            PORT_MANUAL_HOLD => {
                self.manual_hold = value.flag();
                Ok(())
            }
            _ => Err(Self::INFO.not_changeable(port)),
        }
    }

    /// State: the bank's numbers (see [`FilterBank::state`]) as little-endian f64.
    fn save_state(&self) -> Vec<u8> {
        multicon_sdk::state_to_bytes(&self.bank.state())
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        self.bank.set_state(&multicon_sdk::state_from_bytes(bytes, "filter")?)
    }
}

multicon_sdk::export_act!(FilterAct);
