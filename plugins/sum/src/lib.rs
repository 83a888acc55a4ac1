//! `sum`: a weighted sum with limits, y = clamp(ka·a + kb·b + kc·c + bias, lo, hi).
//!
//! The defaults (ka = 1, kb = -1) make it the error of a loop, e = setpoint - measurement.

use multicon_sdk::{Act, Log, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port};

const PORTS: &[PortSpec] = &[
    PortSpec::input("a", Shape::scalar()).unit("=y"),
    PortSpec::input("b", Shape::scalar()).unit("=y"),
    PortSpec::input("c", Shape::scalar()).unit("=y"),
    PortSpec::output("y", Shape::scalar()),
    PortSpec::parameter("ka", Shape::scalar()).default(&[1.0]).describe("weight of a"),
    PortSpec::parameter("kb", Shape::scalar()).default(&[-1.0]).describe("weight of b"),
    PortSpec::parameter("kc", Shape::scalar()).default(&[0.0]).describe("weight of c"),
    PortSpec::parameter("bias", Shape::scalar()).unit("=y").default(&[0.0]).describe("added after the weights"),
    PortSpec::parameter("lo", Shape::scalar())
        .unit("=y")
        .default(&[f64::NEG_INFINITY])
        .non_finite()
        .describe("lower limit; -inf: none"),
    PortSpec::parameter("hi", Shape::scalar())
        .unit("=y")
        .default(&[f64::INFINITY])
        .non_finite()
        .describe("upper limit; inf: none"),
];

const IN_A: usize = port(PORTS, Role::Input, "a");
const IN_B: usize = port(PORTS, Role::Input, "b");
const IN_C: usize = port(PORTS, Role::Input, "c");
const OUT_Y: usize = port(PORTS, Role::Output, "y");
/// The parameters' names in table order, which is the order of `Sum::k`.
const PARAMETERS: [&str; 6] = ["ka", "kb", "kc", "bias", "lo", "hi"];
/// The table index of the first parameter; `set_param`'s port minus this indexes `Sum::k`.
const FIRST_PARAM: usize = port(PORTS, Role::Parameter, PARAMETERS[0]);
// The parameters follow "ka" in the table in the order of PARAMETERS.
const _: () = {
    let mut i = 0;
    while i < PARAMETERS.len() {
        assert!(port(PORTS, Role::Parameter, PARAMETERS[i]) == FIRST_PARAM + i);
        i += 1;
    }
};

pub struct Sum {
    /// ka, kb, kc, bias, lo, hi: the parameter ports in table order.
    k: [f64; 6],
}

impl Act for Sum {
    const INFO: PluginInfo = PluginInfo {
        name: "sum",
        version: env!("CARGO_PKG_VERSION"),
        description: "Weighted sum with limits: y = clamp(ka a + kb b + kc c + bias, lo, hi)",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
        let mut k = [0.0; 6];
        for (slot, name) in k.iter_mut().zip(PARAMETERS) {
            *slot = params.get(name)?.scalar();
        }
        check(&k)?;
        Ok(Sum { k })
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let [ka, kb, kc, bias, lo, hi] = self.k;
        let y = ka * ctx.scalar(IN_A) + kb * ctx.scalar(IN_B) + kc * ctx.scalar(IN_C) + bias;
        ctx.set(OUT_Y, y.clamp(lo, hi));
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        let mut k = self.k;
        k[port - FIRST_PARAM] = value.scalar();
        check(&k)?;
        self.k = k;
        Ok(())
    }
}

fn check(k: &[f64; 6]) -> Result<(), String> {
    if k[..4].iter().any(|v| !v.is_finite()) {
        return Err("weights and bias must be finite".into());
    }
    if k[4].is_nan() || k[5].is_nan() || k[4] > k[5] {
        return Err(format!("limits must satisfy lo <= hi, got lo = {}, hi = {}", k[4], k[5]));
    }
    Ok(())
}

multicon_sdk::export_act!(Sum);

#[cfg(test)]
mod tests {
    use super::*;
    use multicon_sdk::harness::Harness;

    #[test]
    fn weights_then_limits() {
        let params = Params::defaults(&Sum::INFO).with("hi", Shape::scalar(), &[2.5]);
        let mut h: Harness<Sum> = Harness::new(&params, 1.0).unwrap();
        h.set_input(0, &[3.0]);
        h.set_input(1, &[1.5]);
        h.step().unwrap();
        assert_eq!(h.output(0)[0], 1.5);
        h.set_input(1, &[-1.0]);
        h.step().unwrap();
        assert_eq!(h.output(0)[0], 2.5);
        assert!(h.act.set_param(8, ValueRef { shape: Shape::scalar(), data: &[3.0] }).is_err());
    }
}
