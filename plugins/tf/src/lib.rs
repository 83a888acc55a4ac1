//! `tf`: a discrete transfer function with an integer delay, as a plant or a filter.
//!
//! y(t) = z^-d · N(z^-1)/D(z^-1) · u(t) + e(t), with e(t) white Gaussian noise of standard
//! deviation `noise_std` from a ChaCha8 generator seeded with `seed` (portable and stable across
//! platforms, so a seeded run is reproducible bit for bit).

use multicon_control::{Coefficients, Filter, MeasurementNoise, Polynomial};
use multicon_sdk::{
    Act, Log, ModelOutput, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port, table_index,
};

const PORTS: &[PortSpec] = &[
    PortSpec::input("u", Shape::scalar()).describe("input"),
    PortSpec::output("y", Shape::scalar()).describe("output, noise included"),
    PortSpec::output("model", Shape::transfer_function(0, 0))
        .describe("the model z^-d N/D (delay folded into the numerator)"),
    PortSpec::z_numerator(),
    PortSpec::z_denominator(),
    PortSpec::delay_samples(),
    PortSpec::parameter("noise_std", Shape::scalar())
        .default(&[0.0])
        .describe("standard deviation of white output noise"),
    PortSpec::parameter("seed", Shape::scalar()).default(&[0.0]).fixed().describe("noise generator seed"),
];

const IN_U: usize = port(PORTS, Role::Input, "u");
const OUT_Y: usize = port(PORTS, Role::Output, "y");
const OUT_MODEL: usize = port(PORTS, Role::Output, "model");

const PORT_NUM: usize = port(PORTS, Role::Parameter, "num");
const PORT_DEN: usize = port(PORTS, Role::Parameter, "den");
const PORT_NOISE: usize = port(PORTS, Role::Parameter, "noise_std");
const PORT_MODEL: usize = table_index(PORTS, Role::Output, "model");

pub struct Tf {
    filter: Filter,
    /// The coefficients as given, for changing one polynomial on line.
    given: Coefficients,
    noise: MeasurementNoise,
    /// The `model` output: z^-d N/D, the delay folded into the numerator.
    model: ModelOutput,
}

impl Act for Tf {
    const INFO: PluginInfo = PluginInfo {
        name: "tf",
        version: env!("CARGO_PKG_VERSION"),
        description: "Discrete transfer function z^-d N(z^-1)/D(z^-1) with optional output noise",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
        let (num, den) = (params.vector("num")?.to_vec(), params.vector("den")?.to_vec());
        let filter = Filter::new(&num, &den, params.count("delay")?).map_err(|e| e.to_string())?;
        let noise = MeasurementNoise::new(params.scalar("noise_std")?, params.whole("seed")?, 0)
            .map_err(|e| format!("noise_std: {e}"))?;
        Ok(Tf { model: ModelOutput::default(), filter, given: Coefficients::new(&num, &den), noise })
    }

    fn port_shape(&self, port: usize) -> Option<Shape> {
        (port == PORT_MODEL)
            .then(|| Shape::transfer_function(self.filter.folded_num().len() as u32, self.filter.den().len() as u32))
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let y = self.filter.step(ctx.scalar(IN_U)) + self.noise.sample();
        ctx.set(OUT_Y, y);
        let filter = &self.filter;
        let model = self.model.get(ctx.period, || (filter.folded_num(), filter.den().to_vec()));
        ctx.output(OUT_MODEL).copy_from_slice(model);
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        match port {
            PORT_NUM | PORT_DEN => {
                let which = if port == PORT_NUM { Polynomial::Num } else { Polynomial::Den };
                let given = self.given.replacing(which, value.as_slice());
                self.filter = self.filter.with_coefficients(&given.num, &given.den).map_err(|e| e.to_string())?;
                self.given = given;
                self.model.invalidate();
                Ok(())
            }
            PORT_NOISE => self.noise.set_std(value.scalar()).map_err(|e| format!("noise_std: {e}")),
            _ => Err(Self::INFO.not_changeable(port)),
        }
    }

    /// State: the generator's position (in 32-bit words) then the filter's histories.
    fn save_state(&self) -> Vec<u8> {
        let mut bytes = Vec::new();
        bytes.extend_from_slice(&self.noise.position().to_le_bytes());
        for v in self.filter.state() {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        bytes
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let expected = 16 + 8 * self.filter.state_len();
        if bytes.len() != expected {
            return Err(format!("state of this tf instance is {expected} bytes, got {}", bytes.len()));
        }
        let word_pos = u128::from_le_bytes(bytes[..16].try_into().expect("16 bytes"));
        let state: Vec<f64> =
            bytes[16..].chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect();
        self.filter.set_state(&state).map_err(|e| e.to_string())?;
        self.noise.seek(word_pos);
        Ok(())
    }
}

multicon_sdk::export_act!(Tf);

#[cfg(test)]
mod tests {
    use super::*;
    use multicon_sdk::harness::Harness;

    fn plant(num: &'static [f64], den: &'static [f64], delay: &'static [f64]) -> Harness<Tf> {
        let params = Params::defaults(&Tf::INFO)
            .with("num", Shape::vector(num.len() as u32), num)
            .with("den", Shape::vector(den.len() as u32), den)
            .with("delay", Shape::scalar(), delay);
        Harness::new(&params, 1.0).unwrap()
    }

    #[test]
    fn first_order_with_delay_matches_its_difference_equation() {
        // y(t) = 0.8 y(t-1) + 0.5 u(t-1-2), computed by hand for a unit step at t = 0.
        let mut h = plant(&[0.0, 0.5], &[1.0, -0.8], &[2.0]);
        let mut expected = Vec::new();
        let mut y = 0.0;
        for t in 0..10 {
            if t >= 3 {
                y = 0.8 * y + 0.5;
            }
            expected.push(y);
        }
        for e in expected {
            h.set_input(IN_U, &[1.0]);
            h.step().unwrap();
            assert!((h.output(OUT_Y)[0] - e).abs() < 1e-15, "{} vs {e}", h.output(OUT_Y)[0]);
        }
        // The model output folds the delay into the numerator: [0, 0, 0, 0.5] / [1, -0.8], ts.
        assert_eq!(h.output(OUT_MODEL), &[0.0, 0.0, 0.0, 0.5, 1.0, -0.8, 1.0]);
    }

    #[test]
    fn state_round_trip_reproduces_the_noise_and_the_dynamics() {
        let params = Params::defaults(&Tf::INFO)
            .with("num", Shape::vector(2), &[0.0, 0.3])
            .with("den", Shape::vector(2), &[1.0, -0.9])
            .with("noise_std", Shape::scalar(), &[0.1])
            .with("seed", Shape::scalar(), &[7.0]);
        let mut a: Harness<Tf> = Harness::new(&params, 1.0).unwrap();
        for _ in 0..5 {
            a.set_input(0, &[1.0]);
            a.step().unwrap();
        }
        let saved = a.act.save_state();
        let mut b: Harness<Tf> = Harness::new(&params, 1.0).unwrap();
        b.act.load_state(&saved).unwrap();
        b.tick = a.tick;
        for _ in 0..5 {
            a.set_input(0, &[1.0]);
            b.set_input(0, &[1.0]);
            a.step().unwrap();
            b.step().unwrap();
            assert_eq!(a.output(0)[0].to_bits(), b.output(0)[0].to_bits());
        }
        assert!(b.act.load_state(&saved[1..]).is_err());
    }

    #[test]
    fn coefficients_change_on_line_but_not_the_order() {
        let mut h = plant(&[0.0, 0.5], &[1.0, -0.8], &[0.0]);
        h.act.set_param(PORT_NUM, ValueRef { shape: Shape::vector(2), data: &[0.0, 1.0] }).unwrap();
        let err = h.act.set_param(PORT_DEN, ValueRef { shape: Shape::vector(3), data: &[1.0, 0.1, 0.1] });
        assert!(err.unwrap_err().contains("order"));
        assert!(h.act.set_param(PORT_NOISE, ValueRef { shape: Shape::scalar(), data: &[-1.0] }).is_err());
    }

    #[test]
    fn a_saved_state_resumes_bit_for_bit() {
        // A second-order filter with a delay line and measurement noise (its generator's state).
        let params = Params::defaults(&Tf::INFO)
            .with("num", Shape::vector(2), &[0.2, 0.1])
            .with("den", Shape::vector(3), &[1.0, -1.2, 0.35])
            .with("delay", Shape::scalar(), &[3.0])
            .with("noise_std", Shape::scalar(), &[0.1]);
        Harness::<Tf>::check_resume(&params, 1.0, 40, 40, |t, h| h.set_input(IN_U, &[(0.37 * t as f64).sin()]))
            .unwrap();
    }
}
