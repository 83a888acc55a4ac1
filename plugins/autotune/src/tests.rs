//! The ACT in a loop with an exactly sampled FOPDT plant (the ZOH model run one tick ahead, as
//! the `ctf` plant runs it), driven by the harness as the host drives it. The describing
//! function's accuracy against the exact crossover is checked end to end, with a derived
//! tolerance, in tests/tests/e2e/autotune.rs; here: the protocol of an experiment.

use super::*;
use multicon_control::{Filter, MeasurementNoise, fopdt};
use multicon_sdk::harness::Harness;

struct Loop {
    tune: Harness<Autotune>,
    plant: Filter,
    noise: MeasurementNoise,
    /// The output written at the last tick (held over the interval that just ended).
    u: f64,
    /// What the controller would output (passed through when idle).
    u_controller: f64,
    y0: f64,
}

impl Loop {
    fn new(gain: f64, tau: f64, theta: f64, ts: f64, params: &[(&str, f64)]) -> Loop {
        let values: Vec<[f64; 1]> = params.iter().map(|p| [p.1]).collect();
        let mut p = Params::defaults(&Autotune::INFO);
        for ((name, _), v) in params.iter().zip(&values) {
            p = p.with(name, Shape::scalar(), v);
        }
        let g = fopdt(gain, tau, theta, ts).unwrap();
        // z·G: the hold's lag is the input arriving a tick late.
        let plant = Filter::new(&g.num()[1..], g.den(), g.delay()).unwrap();
        Loop {
            tune: Harness::new(&p, ts).unwrap(),
            plant,
            noise: MeasurementNoise::new(0.0, 1, 0).unwrap(),
            u: 50.0,
            u_controller: 50.0,
            y0: 35.0,
        }
    }

    fn set(&mut self, name: &str, v: f64) -> Result<(), String> {
        let port = Autotune::INFO.port_index(name).unwrap();
        self.tune.act.set_param(port, ValueRef { shape: Shape::scalar(), data: &[v] })
    }

    /// One tick: the plant's measurement, then the ACT. Returns (y, u).
    fn tick(&mut self) -> (f64, f64) {
        let y = self.y0 + self.plant.step(self.u - 50.0) + self.noise.sample();
        self.tune.set_input(IN_Y, &[y]);
        self.tune.set_input(IN_U, &[self.u_controller]);
        self.tune.set_output(OUT_U, &[self.u]);
        self.tune.step().unwrap();
        self.u = self.out(OUT_U);
        (y, self.u)
    }

    fn out(&self, port: usize) -> f64 {
        self.tune.output(port)[0]
    }

    fn state(&self) -> f64 {
        self.out(OUT_STATE)
    }

    /// Tick until the state leaves the running ones (at most `max` ticks); the (y, u) seen.
    fn run_to_end(&mut self, max: usize) -> Vec<(f64, f64)> {
        let mut seen = Vec::new();
        for _ in 0..max {
            seen.push(self.tick());
            if (4.0..=6.0).contains(&self.state()) {
                return seen;
            }
        }
        panic!("no end after {max} ticks, state {}", self.state());
    }
}

/// The exact −180° crossover of the sampled loop G(e^{jωT}): the first phase crossover of the
/// margins' search, whose gain margin is K_u.
fn crossover(gain: f64, tau: f64, theta: f64, ts: f64) -> (f64, f64) {
    let g = fopdt(gain, tau, theta, ts).unwrap();
    let first = multicon_control::stability_margins(&g).unwrap().phase_crossovers[0];
    (first.gain_margin, 2.0 * std::f64::consts::PI / first.omega)
}

#[test]
fn a_relay_experiment_is_bumpless_finds_ku_with_the_full_swing_and_proposes_ziegler_nichols() {
    let mut l = Loop::new(1.0, 10.0, 2.0, 0.5, &[("relay_amplitude", 2.0)]);
    for _ in 0..20 {
        l.tick();
    }
    assert_eq!((l.state(), l.out(OUT_U)), (0.0, 50.0), "idle: u_in passes through");
    l.set("run", 1.0).unwrap();
    let seen = l.run_to_end(2000);
    assert_eq!(l.state(), 4.0, "proposed");
    // Quiet phase at u0, then only u0 ± d, and u0 again at the end.
    assert!(seen[..9].iter().all(|&(_, u)| u == 50.0), "{:?}", &seen[..10]);
    assert!(seen[9..seen.len() - 1].iter().all(|&(_, u)| u == 52.0 || u == 48.0));
    assert_eq!(l.out(OUT_U), 50.0, "bumpless out: back on u0");
    assert_eq!(l.out(OUT_TRACK), 50.0);
    l.u_controller = 50.3;
    l.tick();
    assert_eq!(l.out(OUT_U), 50.3, "then the controller's output again");

    let (ku, pu, a, eps) = (l.out(OUT_KU), l.out(OUT_PU), l.out(OUT_AMPLITUDE), l.out(OUT_EPS));
    assert_eq!(eps, 0.0, "no noise: no hysteresis");
    assert_eq!(ku, 4.0 * 2.0 / (std::f64::consts::PI * a), "Ku = 4d/(pi a) with d the full relay swing");
    // The describing function is an approximation: within 10 % of the exact crossover here
    // (the e2e test derives the tolerance); half the swing would be 50 % off.
    let (ku_exact, pu_exact) = crossover(1.0, 10.0, 2.0, 0.5);
    assert!((ku / ku_exact - 1.0).abs() < 0.1, "Ku {ku} vs exact {ku_exact}");
    assert!((pu / pu_exact - 1.0).abs() < 0.1, "Pu {pu} vs exact {pu_exact}");
    // Ziegler-Nichols PI in parallel form: kc = 0.45 Ku, ki = kc/(Pu/1.2), kd = 0.
    assert_eq!(l.out(OUT_KC), 0.45 * ku);
    assert!((l.out(OUT_KI) - 0.45 * ku * 1.2 / pu).abs() < 1e-12);
    assert_eq!(l.out(OUT_KD), 0.0);
}

#[test]
fn measurement_noise_sets_the_hysteresis_and_the_experiment_still_settles() {
    let mut l = Loop::new(0.76, 70.0, 46.0, 8.0, &[("quiet_samples", 40.0), ("tolerance", 0.1)]);
    l.noise = MeasurementNoise::new(0.02, 7, 0).unwrap();
    l.set("run", 1.0).unwrap();
    l.run_to_end(2000);
    assert_eq!(l.state(), 4.0, "proposed despite the noise");
    let (sigma, eps) = (l.out(OUT_NOISE), l.out(OUT_EPS));
    // σ̂ from 39 differences: its relative standard error is about 1/√(2·39) = 11 %; 35 % is 3 of them.
    assert!((sigma / 0.02 - 1.0).abs() < 0.35, "sigma {sigma}");
    assert_eq!(eps, 3.0 * sigma);
    let (ku_exact, pu_exact) = crossover(0.76, 70.0, 46.0, 8.0);
    assert!((l.out(OUT_KU) / ku_exact - 1.0).abs() < 0.15, "Ku {} vs {ku_exact}", l.out(OUT_KU));
    assert!((l.out(OUT_PU) / pu_exact - 1.0).abs() < 0.15, "Pu {} vs {pu_exact}", l.out(OUT_PU));
}

#[test]
fn a_step_test_recovers_the_fopdt_and_proposes_model_based_gains() {
    let mut l = Loop::new(0.76, 70.0, 46.0, 8.0, &[("step_size", 4.0), ("rule", 2.0), ("max_duration", 5000.0)]);
    l.set("run", 2.0).unwrap();
    let seen = l.run_to_end(1000);
    assert_eq!(l.state(), 4.0);
    assert!(seen[9..seen.len() - 1].iter().all(|&(_, u)| u == 54.0), "the step");
    let (k, tau, theta) = (l.out(OUT_GAIN), l.out(OUT_TAU), l.out(OUT_THETA));
    // Exact samples of the FOPDT response: recovered to the optimiser's precision.
    assert!((k - 0.76).abs() < 1e-6 && (tau - 70.0).abs() < 1e-4 && (theta - 46.0).abs() < 1e-4, "{k} {tau} {theta}");
    // SIMC PI with theta + T/2 = 50 s: kc = 70/(0.76·100), ti = min(70, 400) = 70.
    assert!((l.out(OUT_KC) - 70.0 / 76.0).abs() < 1e-5);
    assert!((l.out(OUT_KI) - 70.0 / 76.0 / 70.0).abs() < 1e-7);
    assert_eq!(l.out(OUT_U), 50.0, "back on u0");
}

#[test]
fn an_aborted_experiment_leaves_the_loop_where_it_was() {
    // The band: a relay that drives y 0.5 away trips a band of 0.3.
    let mut l = Loop::new(1.0, 10.0, 2.0, 0.5, &[("band", 0.3)]);
    l.set("run", 1.0).unwrap();
    let seen = l.run_to_end(500);
    assert_eq!(l.state(), 5.0, "aborted");
    assert!(seen.iter().rev().nth(1).is_some_and(|&(y, _)| (y - 35.0).abs() <= 0.3), "aborted at the first y beyond");
    assert!(seen.last().is_some_and(|&(y, u)| (y - 35.0).abs() > 0.3 && u == 50.0));
    assert_eq!((l.out(OUT_KC), l.out(OUT_KI)), (0.0, 0.0), "nothing proposed");

    // The operator stops it: u0 at once.
    let mut l = Loop::new(1.0, 10.0, 2.0, 0.5, &[]);
    l.set("run", 1.0).unwrap();
    for _ in 0..30 {
        l.tick();
    }
    assert_ne!(l.out(OUT_U), 50.0, "relaying");
    l.set("run", 0.0).unwrap();
    l.tick();
    assert_eq!((l.state(), l.out(OUT_U)), (5.0, 50.0));

    // The loop goes to manual (a fault, or the operator): aborted, u back on u0.
    let mut l = Loop::new(1.0, 10.0, 2.0, 0.5, &[]);
    l.set("run", 1.0).unwrap();
    for _ in 0..30 {
        l.tick();
    }
    l.tune.set_mode(Mode::Manual).unwrap();
    l.tick();
    assert_eq!((l.state(), l.out(OUT_U)), (5.0, 50.0));

    // Too long: no settled result within max_duration.
    let mut l = Loop::new(1.0, 10.0, 2.0, 0.5, &[("max_duration", 10.0)]);
    l.set("run", 1.0).unwrap();
    l.run_to_end(100);
    assert_eq!((l.state(), l.out(OUT_U)), (6.0, 50.0));
}

#[test]
fn limits_and_settings_are_checked_before_an_experiment() {
    let mut l = Loop::new(1.0, 10.0, 2.0, 0.5, &[("max_swing", 3.0)]);
    let e = l.set("relay_amplitude", 4.0).and_then(|_| l.set("run", 1.0)).unwrap_err();
    assert!(e.contains("relay_amplitude 4 exceeds max_swing 3"), "{e}");
    l.set("relay_amplitude", 2.0).unwrap();
    let e = l.set("rule", 2.0).and_then(|_| l.set("run", 1.0)).unwrap_err();
    assert!(e.contains("rule SIMC needs a FOPDT model: run the step test"), "{e}");
    l.set("rule", 3.0).unwrap();
    let e = l.set("controller", 0.0).unwrap_err();
    assert!(e.contains("AMIGO has rules for PI and PID only"), "{e}");
    l.set("rule", 0.0).unwrap();
    assert!(l.set("run", 3.0).unwrap_err().contains("run must be 0 (stop), 1 (relay experiment) or 2"));
    l.set("run", 1.0).unwrap();
    assert!(l.set("run", 1.0).unwrap_err().contains("already running"));
    // Settings set with `run` (before the next step starts it) are the experiment's...
    l.set("relay_amplitude", 1.5).unwrap();
    assert!(l.set("relay_amplitude", 4.0).unwrap_err().contains("exceeds max_swing"), "...and checked for it");
    l.tick();
    assert!(l.set("band", 1.0).unwrap_err().contains("an experiment is running"));
    for _ in 0..12 {
        l.tick();
    }
    assert!(l.out(OUT_U) == 51.5 || l.out(OUT_U) == 48.5, "the relay runs with d = 1.5: {}", l.out(OUT_U));
    // Output limits: u0 + d beyond u_max aborts at the first relay sample.
    let mut l = Loop::new(1.0, 10.0, 2.0, 0.5, &[("u_max", 51.0)]);
    l.set("run", 1.0).unwrap();
    l.run_to_end(50);
    assert_eq!((l.state(), l.out(OUT_U)), (5.0, 50.0));
}

#[test]
fn a_reverse_acting_process_is_tuned_with_direction_minus_one() {
    // y falls as u rises (cooling): the relay pushes u down when y is low.
    let mut l = Loop::new(-1.0, 10.0, 2.0, 0.5, &[("direction", -1.0)]);
    l.set("run", 1.0).unwrap();
    let seen = l.run_to_end(2000);
    assert_eq!(l.state(), 4.0);
    let (ku_exact, _) = crossover(1.0, 10.0, 2.0, 0.5);
    assert!((l.out(OUT_KU) / ku_exact - 1.0).abs() < 0.1, "Ku {} vs {ku_exact}", l.out(OUT_KU));
    // The first relay sample is the push that raises y: u down for a falling process.
    assert_eq!(seen[9].1, 45.0);
    // Without the right direction the relay's feedback is positive: y runs away and the band stops it.
    let mut l = Loop::new(-1.0, 10.0, 2.0, 0.5, &[("band", 2.0)]);
    l.set("run", 1.0).unwrap();
    l.run_to_end(2000);
    assert_eq!((l.state(), l.out(OUT_U)), (5.0, 50.0));
}

/// The measurement of `a_saved_state_resumes_bit_for_bit`: an oscillation the relay follows (no
/// plant: the drive may depend on the tick only), with a little deterministic noise.
fn oscillation(t: u64) -> f64 {
    let t = t as f64;
    35.0 + 0.5 * (std::f64::consts::TAU * t / 12.0).sin() + 0.01 * (1.7 * t).sin()
}

#[test]
fn a_saved_state_resumes_bit_for_bit() {
    // Saved in the middle of a relay experiment: its samples, switches, phase and u0 go along.
    let p = Params::defaults(&Autotune::INFO).with("quiet_samples", Shape::scalar(), &[10.0]);
    let run = Autotune::INFO.port_index("run").unwrap();
    let drive = |t: u64, h: &mut Harness<Autotune>| {
        if t == 0 {
            h.set_param(run, &[1.0]).unwrap();
        }
        h.set_input(IN_Y, &[oscillation(t)]);
        h.set_input(IN_U, &[50.0]);
    };
    // Where the state is saved: in the relay phase, switches recorded.
    let mut h = Harness::<Autotune>::new(&p, 8.0).unwrap();
    for t in 0..30 {
        drive(t, &mut h);
        h.step().unwrap();
    }
    assert_eq!(h.output(OUT_STATE), [State::Relay as u8 as f64], "saved while the relay runs");
    Harness::<Autotune>::check_resume(&p, 8.0, 30, 80, drive).unwrap();
}
