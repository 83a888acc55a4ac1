//! `sum`: a weighted sum with limits, y = clamp(ka·a + kb·b + kc·c + bias, lo, hi).
//!
//! The defaults (ka = 1, kb = -1) make it the error of a loop, e = setpoint - measurement.

use multicon_sdk::{Act, Log, Params, PluginInfo, PortSpec, Shape, StepContext, ValueRef};

pub struct Sum {
    /// ka, kb, kc, bias, lo, hi: the parameter ports in table order.
    k: [f64; 6],
}

const FIRST_PARAM: usize = 4;

impl Act for Sum {
    const INFO: PluginInfo = PluginInfo {
        name: "sum",
        version: env!("CARGO_PKG_VERSION"),
        description: "Weighted sum with limits: y = clamp(ka a + kb b + kc c + bias, lo, hi)",
        ports: &[
            PortSpec::input("a", Shape::scalar()).unit("=y"),
            PortSpec::input("b", Shape::scalar()).unit("=y"),
            PortSpec::input("c", Shape::scalar()).unit("=y"),
            PortSpec::output("y", Shape::scalar()),
            PortSpec::parameter("ka", Shape::scalar()).default(&[1.0]).describe("weight of a"),
            PortSpec::parameter("kb", Shape::scalar()).default(&[-1.0]).describe("weight of b"),
            PortSpec::parameter("kc", Shape::scalar()).default(&[0.0]).describe("weight of c"),
            PortSpec::parameter("bias", Shape::scalar()).unit("=y").default(&[0.0]).describe("added after the weights"),
            PortSpec::parameter("lo", Shape::scalar()).unit("=y").default(&[f64::NEG_INFINITY]).describe("lower limit"),
            PortSpec::parameter("hi", Shape::scalar()).unit("=y").default(&[f64::INFINITY]).describe("upper limit"),
        ],
    };

    fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
        let mut k = [0.0; 6];
        for (slot, name) in k.iter_mut().zip(["ka", "kb", "kc", "bias", "lo", "hi"]) {
            *slot = params.get(name)?.scalar();
        }
        check(&k)?;
        Ok(Sum { k })
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let [ka, kb, kc, bias, lo, hi] = self.k;
        let y = ka * ctx.scalar(0) + kb * ctx.scalar(1) + kc * ctx.scalar(2) + bias;
        ctx.set(0, y.clamp(lo, hi));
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
