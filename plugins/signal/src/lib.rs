//! `signal`: setpoint schedules, ramps and a pseudo-random binary sequence, summed.
//!
//! y(t) = level(t) + ramp(t) + prbs(t), where
//! - level(t) is `initial` until the first of `step_times`, then the matching `step_values`
//!   entry of the latest step time <= t (a setpoint schedule);
//! - ramp(t) = `ramp_rate` · (min(t, ramp_stop) - ramp_start) for t >= ramp_start, else 0;
//! - prbs(t) = ±`prbs_amplitude` from a maximal-length linear feedback shift register of
//!   `prbs_order` bits seeded with `prbs_seed`, holding each bit for `prbs_hold` samples.

use multicon_sdk::{Act, Log, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port};

const PORTS: &[PortSpec] = &[
    PortSpec::output("y", Shape::scalar()).describe("the signal"),
    PortSpec::parameter("initial", Shape::scalar()).unit("=y").default(&[0.0]).describe("level before the first step"),
    PortSpec::parameter("step_times", Shape::vector(0)).unit("s").describe("times of the steps, increasing"),
    PortSpec::parameter("step_values", Shape::vector(0)).unit("=y").describe("level from each step time on"),
    PortSpec::parameter("ramp_rate", Shape::scalar()).unit("1/s").default(&[0.0]).describe("ramp slope"),
    PortSpec::parameter("ramp_start", Shape::scalar()).unit("s").default(&[0.0]).describe("ramp start time"),
    PortSpec::parameter("ramp_stop", Shape::scalar())
        .unit("s")
        .default(&[f64::INFINITY])
        .non_finite()
        .describe("ramp stop time (the ramp then holds); inf: never"),
    PortSpec::parameter("prbs_amplitude", Shape::scalar())
        .unit("=y")
        .default(&[0.0])
        .describe("PRBS amplitude (0: off)"),
    PortSpec::parameter("prbs_order", Shape::scalar())
        .default(&[7.0])
        .fixed()
        .describe("shift register length, 2..=31 (period 2^n - 1 bits)"),
    PortSpec::parameter("prbs_seed", Shape::scalar()).default(&[1.0]).fixed().describe("non-zero register seed"),
    PortSpec::parameter("prbs_hold", Shape::scalar())
        .unit("samples")
        .default(&[1.0])
        .fixed()
        .describe("samples per PRBS bit"),
];

const OUT_Y: usize = port(PORTS, Role::Output, "y");

const PORT_INITIAL: usize = port(PORTS, Role::Parameter, "initial");
const PORT_STEP_TIMES: usize = port(PORTS, Role::Parameter, "step_times");
const PORT_STEP_VALUES: usize = port(PORTS, Role::Parameter, "step_values");
const PORT_RAMP_RATE: usize = port(PORTS, Role::Parameter, "ramp_rate");
const PORT_RAMP_START: usize = port(PORTS, Role::Parameter, "ramp_start");
const PORT_RAMP_STOP: usize = port(PORTS, Role::Parameter, "ramp_stop");
const PORT_PRBS_AMPLITUDE: usize = port(PORTS, Role::Parameter, "prbs_amplitude");

pub struct Signal {
    initial: f64,
    step_times: Vec<f64>,
    step_values: Vec<f64>,
    ramp_rate: f64,
    ramp_start: f64,
    ramp_stop: f64,
    prbs_amplitude: f64,
    prbs: Option<Lfsr>,
    prbs_hold: u64,
}

impl Act for Signal {
    const INFO: PluginInfo = PluginInfo {
        name: "signal",
        version: env!("CARGO_PKG_VERSION"),
        description: "Setpoint schedule (steps at given times) + ramp + PRBS",
        ports: PORTS,
    };

    fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
        let step_times = params.vector("step_times")?.to_vec();
        let step_values = params.vector("step_values")?.to_vec();
        check_schedule(&step_times, &step_values)?;
        let ramp_stop = params.get("ramp_stop")?.scalar();
        let prbs_amplitude = params.scalar("prbs_amplitude")?;
        let prbs_hold = params.count("prbs_hold")?.max(1) as u64;
        let prbs = if prbs_amplitude != 0.0 {
            Some(Lfsr::new(params.count("prbs_order")? as u32, params.whole("prbs_seed")? as u32)?)
        } else {
            None
        };
        Ok(Signal {
            initial: params.scalar("initial")?,
            step_times,
            step_values,
            ramp_rate: params.scalar("ramp_rate")?,
            ramp_start: params.scalar("ramp_start")?,
            ramp_stop: if ramp_stop.is_nan() { f64::INFINITY } else { ramp_stop },
            prbs_amplitude,
            prbs,
            prbs_hold,
        })
    }

    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
        let t = ctx.time;
        let level = match self.step_times.iter().rposition(|&ts| ts <= t) {
            Some(i) => self.step_values[i],
            None => self.initial,
        };
        let ramp = if t >= self.ramp_start { self.ramp_rate * (t.min(self.ramp_stop) - self.ramp_start) } else { 0.0 };
        let mut prbs = 0.0;
        if let Some(lfsr) = &mut self.prbs {
            if ctx.tick > 0 && ctx.tick.is_multiple_of(self.prbs_hold) {
                lfsr.shift();
            }
            prbs = if lfsr.bit() { self.prbs_amplitude } else { -self.prbs_amplitude };
        }
        ctx.set(OUT_Y, level + ramp + prbs);
        Ok(())
    }

    fn set_param(&mut self, port: usize, value: ValueRef<'_>) -> Result<(), String> {
        let v = value.as_slice();
        let scalar = || {
            let x = value.scalar();
            if x.is_finite() { Ok(x) } else { Err(format!("value must be finite, got {x}")) }
        };
        match port {
            PORT_INITIAL => self.initial = scalar()?,
            PORT_STEP_TIMES => {
                check_schedule(v, &self.step_values)?;
                self.step_times = v.to_vec();
            }
            PORT_STEP_VALUES => {
                check_schedule(&self.step_times, v)?;
                self.step_values = v.to_vec();
            }
            PORT_RAMP_RATE => self.ramp_rate = scalar()?,
            PORT_RAMP_START => self.ramp_start = scalar()?,
            PORT_RAMP_STOP => self.ramp_stop = value.scalar(),
            PORT_PRBS_AMPLITUDE if self.prbs.is_some() => self.prbs_amplitude = scalar()?,
            _ => return Err(Self::INFO.not_changeable(port)),
        }
        Ok(())
    }

    fn save_state(&self) -> Vec<u8> {
        self.prbs.as_ref().map(|l| l.state.to_le_bytes().to_vec()).unwrap_or_default()
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        match (&mut self.prbs, bytes.len()) {
            (None, 0) => Ok(()),
            (Some(lfsr), 4) => lfsr.set_state(u32::from_le_bytes(bytes.try_into().expect("4 bytes"))),
            _ => Err(format!("unexpected state of {} bytes", bytes.len())),
        }
    }
}

fn check_schedule(times: &[f64], values: &[f64]) -> Result<(), String> {
    if times.len() != values.len() {
        return Err(format!("step_times has {} entries but step_values has {}", times.len(), values.len()));
    }
    if times.windows(2).any(|w| w[1] < w[0]) {
        return Err("step_times must be increasing".into());
    }
    Ok(())
}

/// Fibonacci linear feedback shift register with maximal-length taps.
#[derive(Debug, Clone)]
pub struct Lfsr {
    order: u32,
    /// Tap mask: bit k-1 set for tap k of the feedback polynomial.
    taps: u32,
    state: u32,
}

impl Lfsr {
    /// Taps of a primitive feedback polynomial for each register length (bit positions, from 1).
    const TAPS: [&'static [u32]; 30] = [
        &[2, 1],
        &[3, 2],
        &[4, 3],
        &[5, 3],
        &[6, 5],
        &[7, 6],
        &[8, 6, 5, 4],
        &[9, 5],
        &[10, 7],
        &[11, 9],
        &[12, 6, 4, 1],
        &[13, 4, 3, 1],
        &[14, 5, 3, 1],
        &[15, 14],
        &[16, 15, 13, 4],
        &[17, 14],
        &[18, 11],
        &[19, 6, 2, 1],
        &[20, 17],
        &[21, 19],
        &[22, 21],
        &[23, 18],
        &[24, 23, 22, 17],
        &[25, 22],
        &[26, 6, 2, 1],
        &[27, 5, 2, 1],
        &[28, 25],
        &[29, 27],
        &[30, 6, 4, 1],
        &[31, 28],
    ];

    pub fn new(order: u32, seed: u32) -> Result<Lfsr, String> {
        if !(2..=31).contains(&order) {
            return Err(format!("prbs_order must be 2..=31, got {order}"));
        }
        let taps = Self::TAPS[(order - 2) as usize].iter().fold(0u32, |m, &k| m | 1 << (k - 1));
        let mut lfsr = Lfsr { order, taps, state: 1 };
        lfsr.set_state(seed)?;
        Ok(lfsr)
    }

    fn set_state(&mut self, state: u32) -> Result<(), String> {
        let mask = (1u32 << self.order) - 1;
        if state & mask == 0 {
            return Err(format!("prbs_seed must be non-zero in the low {} bits", self.order));
        }
        self.state = state & mask;
        Ok(())
    }

    /// The output bit (the register's last stage).
    pub fn bit(&self) -> bool {
        self.state & (1 << (self.order - 1)) != 0
    }

    /// One shift: the new first stage is the XOR (parity) of the tapped stages.
    pub fn shift(&mut self) {
        let feedback = (self.state & self.taps).count_ones() & 1;
        self.state = ((self.state << 1) | feedback) & ((1u32 << self.order) - 1);
    }
}

multicon_sdk::export_act!(Signal);

#[cfg(test)]
mod tests {
    use super::*;
    use multicon_sdk::harness::Harness;

    #[test]
    fn every_register_length_up_to_20_has_the_maximal_period() {
        for order in 2..=20 {
            let mut lfsr = Lfsr::new(order, 1).unwrap();
            let start = lfsr.state;
            let mut period = 0u64;
            loop {
                lfsr.shift();
                period += 1;
                if lfsr.state == start || period > 1 << 21 {
                    break;
                }
            }
            assert_eq!(period, (1u64 << order) - 1, "order {order}");
        }
    }

    #[test]
    fn prbs_is_balanced_over_one_period() {
        // A maximal-length sequence has 2^(n-1) ones and 2^(n-1) - 1 zeros per period.
        let mut lfsr = Lfsr::new(7, 5).unwrap();
        let ones = (0..127).filter(|_| {
            let b = lfsr.bit();
            lfsr.shift();
            b
        });
        assert_eq!(ones.count(), 64);
    }

    #[test]
    fn schedule_and_ramp_sum() {
        let params = Params::defaults(&Signal::INFO)
            .with("initial", Shape::scalar(), &[1.0])
            .with("step_times", Shape::vector(2), &[2.0, 5.0])
            .with("step_values", Shape::vector(2), &[3.0, -1.0])
            .with("ramp_rate", Shape::scalar(), &[0.5])
            .with("ramp_start", Shape::scalar(), &[4.0])
            .with("ramp_stop", Shape::scalar(), &[6.0]);
        let mut h: Harness<Signal> = Harness::new(&params, 1.0).unwrap();
        let expected = [1.0, 1.0, 3.0, 3.0, 3.0, -0.5, 0.0, 0.0];
        for e in expected {
            h.step().unwrap();
            assert_eq!(h.output(OUT_Y)[0], e, "t = {}", h.tick - 1);
        }
    }

    #[test]
    fn mismatched_schedule_is_refused() {
        let params = Params::defaults(&Signal::INFO).with("step_times", Shape::vector(1), &[2.0]);
        assert!(Harness::<Signal>::new(&params, 1.0).err().unwrap().contains("step_values has 0"));
    }

    #[test]
    fn a_saved_state_resumes_bit_for_bit() {
        // Steps, a ramp and a PRBS (its shift register and hold count are state).
        let params = Params::defaults(&Signal::INFO)
            .with("step_times", Shape::vector(1), &[10.0])
            .with("step_values", Shape::vector(1), &[2.0])
            .with("ramp_rate", Shape::scalar(), &[0.1])
            .with("prbs_amplitude", Shape::scalar(), &[1.0])
            .with("prbs_hold", Shape::scalar(), &[3.0]);
        Harness::<Signal>::check_resume(&params, 1.0, 37, 60, |_, _| {}).unwrap();
    }
}
