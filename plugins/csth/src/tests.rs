use super::*;
use multicon_sdk::harness::Harness;

const TABLE_5_1: [(f64, f64); 3] = [(0.76, 8.0), (0.76, 46.0), (0.75, 78.0)];
const TAU: f64 = 70.0;
const AMBIENT: f64 = 20.0;

fn heater(params: &[(&str, &'static [f64])], period: f64) -> Result<Harness<Csth>, String> {
    let mut p = Params::defaults(&Csth::INFO);
    for (name, value) in params {
        let shape = if value.len() > 1 { Shape::vector(value.len() as u32) } else { Shape::scalar() };
        p = p.with(name, shape, value);
    }
    Harness::new(&p, period)
}

/// One tick with the given valve, inlet flow and thermocouple; returns the temperature.
fn tick(h: &mut Harness<Csth>, valve: f64, flow: f64, thermocouple: f64) -> f64 {
    h.set_input(IN_VALVE, &[valve]);
    h.set_input(IN_FLOW, &[flow]);
    h.set_input(IN_THERMOCOUPLE, &[thermocouple]);
    h.step().unwrap();
    h.output(OUT_TEMPERATURE)[0]
}

/// What thermocouple k reads with the tank at `tank` °C (pipe heat loss to 20 °C).
fn reading_at(k: usize, tank: f64) -> f64 {
    AMBIENT + TABLE_5_1[k].0 / TABLE_5_1[0].0 * (tank - AMBIENT)
}

#[test]
fn each_thermocouple_follows_its_table_5_1_fopdt_exactly_including_the_fractional_delay() {
    // At T = 8 s and T = 10 s every dead time but #1's at 8 s has a fractional part.
    for ts in [8.0, 10.0] {
        for (k, &(gain, theta)) in TABLE_5_1.iter().enumerate() {
            let mut h = heater(&[], ts).unwrap();
            let rest = reading_at(k, 35.0);
            // Valve 50 -> 54 % from t = 0 (tick 0's input is the time before the start: ignored).
            for i in 0..80 {
                let y = tick(&mut h, if i == 0 { 0.0 } else { 54.0 }, 50.0, (k + 1) as f64);
                let t = i as f64 * ts;
                let expected = if t < theta { rest } else { rest + 4.0 * gain * (1.0 - (-(t - theta) / TAU).exp()) };
                assert!((y - expected).abs() < 1e-10, "#{} T = {ts}, t = {t}: {y} vs {expected}", k + 1);
            }
        }
    }
}

#[test]
fn model_output_is_the_smith_model_of_section_2_7_for_thermocouple_1() {
    // Section 2.7: B = 0.082 z^-1, A = 1 - 0.892 z^-1, d = 1 at T = 8 s. Folded: [0, 0, 0.082].
    let mut h = heater(&[], 8.0).unwrap();
    tick(&mut h, 50.0, 50.0, 1.0);
    let model = h.output(OUT_MODEL).to_vec();
    // #3 at T = 8 s: z^-9 (0 + b1 z^-1 + b2 z^-2): 12 numerator terms, which all share.
    assert_eq!(model.len(), 12 + 2 + 1);
    let (num, den) = (&model[..12], &model[12..14]);
    assert_eq!(&num[..2], &[0.0, 0.0]);
    assert!((num[2] - 0.082).abs() < 5e-4 && (den[1] + 0.892).abs() < 5e-4, "{model:?}");
    assert!((num[2] - 0.76 * (1.0 - (-8.0f64 / 70.0).exp())).abs() < 1e-15);
    assert!(num[3..].iter().all(|&c| c == 0.0), "padding only: {model:?}");
    assert_eq!(model[14], 8.0);
}

#[test]
fn seen_from_the_controller_the_loop_holds_exactly_the_model() {
    // Thermocouple 2 at T = 8 s (5 samples + 6 s): the heater read through a one-tick delay
    // against the model's own difference equation, for an arbitrary valve sequence.
    let mut h = heater(&[], 8.0).unwrap();
    let u_ctrl = |k: usize| 50.0 + ((k * 7919) % 11) as f64 - 5.0;
    let mut y = Vec::new();
    let mut model = Vec::new();
    for k in 0..80 {
        y.push(tick(&mut h, if k == 0 { 0.0 } else { u_ctrl(k - 1) }, 50.0, 2.0) - 35.0);
        model = h.output(OUT_MODEL).to_vec();
    }
    let (num, den) = (&model[..12], &model[12..14]);
    let mut y_model = vec![0.0; y.len()];
    for k in 0..y.len() {
        let forced: f64 = (0..num.len()).filter(|&i| i <= k).map(|i| num[i] * (u_ctrl(k - i) - 50.0)).sum();
        y_model[k] = forced - if k > 0 { den[1] * y_model[k - 1] } else { 0.0 };
        assert!((y[k] - y_model[k]).abs() < 1e-9, "k = {k}: {} vs {}", y[k], y_model[k]);
    }
}

#[test]
fn switching_thermocouple_reads_the_other_tap_of_the_same_pipe() {
    // One heater switches 1 -> 3 mid-transient; the other reads #3 all along.
    let mut switching = heater(&[], 8.0).unwrap();
    let mut fixed = heater(&[], 8.0).unwrap();
    let valve = |k: usize| 50.0 + 10.0 * ((k / 7) % 2) as f64;
    for k in 0..60 {
        let a = tick(&mut switching, valve(k), 50.0, if k < 30 { 1.0 } else { 3.0 });
        let b = tick(&mut fixed, valve(k), 50.0, 3.0);
        if k >= 30 {
            assert_eq!(a, b, "k = {k}");
            assert_eq!(switching.output(OUT_MODEL), fixed.output(OUT_MODEL));
        }
    }

    // Settled at 35 degC: 1 -> 2 changes nothing; 2 -> 3 drops by #3's pipe heat loss,
    // (1 - 0.75/0.76)(35 - 20) = 0.197 degC, and nothing more.
    let mut h = heater(&[], 8.0).unwrap();
    let settled = (0..10).map(|_| tick(&mut h, 50.0, 50.0, 1.0)).last().unwrap();
    let at_2 = tick(&mut h, 50.0, 50.0, 2.0);
    let at_3 = tick(&mut h, 50.0, 50.0, 3.0);
    assert_eq!(settled, 35.0);
    assert!((at_2 - settled).abs() < 1e-12, "{at_2}");
    let expected_drop = (1.0 - 0.75 / 0.76) * (35.0 - AMBIENT);
    assert!(((settled - at_3) - expected_drop).abs() < 1e-12 && expected_drop < 0.2, "{at_3}");
}

#[test]
fn an_invalid_thermocouple_is_refused() {
    for bad in [0.0, 2.5, 4.0, f64::NAN] {
        let mut h = heater(&[], 8.0).unwrap();
        h.set_input(IN_THERMOCOUPLE, &[bad]);
        assert!(h.step().unwrap_err().contains("thermocouple"), "{bad}");
    }
}

#[test]
fn the_valve_stops_at_0_and_100_percent() {
    let mut limited = heater(&[], 8.0).unwrap();
    let mut at_limit = heater(&[], 8.0).unwrap();
    for _ in 0..200 {
        let a = tick(&mut limited, 150.0, 50.0, 1.0);
        let b = tick(&mut at_limit, 100.0, 50.0, 1.0);
        assert_eq!(a, b);
    }
    assert_eq!(limited.output(OUT_VALVE)[0], 100.0);
    // Fully open at the nominal flow: 5 + 0.76 (100 - u_crack), u_crack = 50 - 30/0.76.
    let full = 5.0 + 0.76 * (100.0 - (50.0 - 30.0 / 0.76));
    assert!((limited.output(OUT_TEMPERATURE)[0] - full).abs() < 1e-6, "{}", limited.output(OUT_TEMPERATURE)[0]);

    let mut closed = heater(&[], 8.0).unwrap();
    for _ in 0..300 {
        tick(&mut closed, -20.0, 50.0, 1.0);
    }
    assert_eq!(closed.output(OUT_VALVE)[0], 0.0);
    // No steam below the cracking point: the tank cools to the inlet water's 5 degC, not below.
    assert!((closed.output(OUT_TEMPERATURE)[0] - 5.0).abs() < 1e-6, "{}", closed.output(OUT_TEMPERATURE)[0]);
}

#[test]
fn an_inlet_flow_step_follows_the_energy_balance() {
    // 50 -> 60 cm³/s at 50 % steam: the tank settles at 5 + 1500/60 = 30 degC with time
    // constant V/F = 3500/60 s, seen at thermocouple 1 after its 8 s delay. Exact, not linearised.
    let mut h = heater(&[], 8.0).unwrap();
    for i in 0..100 {
        let y = tick(&mut h, 50.0, if i == 0 { 50.0 } else { 60.0 }, 1.0);
        let t = i as f64 * 8.0 - 8.0;
        let expected = if t <= 0.0 { 35.0 } else { 30.0 + 5.0 * (-t * 60.0 / 3500.0).exp() };
        assert!((y - expected).abs() < 1e-10, "t = {}: {y} vs {expected}", t + 8.0);
        if i > 0 {
            assert_eq!(h.output(OUT_FLOW)[0], 60.0);
        }
    }
}

#[test]
fn measurement_noises_are_white_independent_and_seeded() {
    const N: usize = 20_000;
    let (std_t, std_f) = (0.1, 0.5);
    let params: &[(&str, &'static [f64])] = &[("noise_std", &[0.1]), ("flow_noise_std", &[0.5]), ("seed", &[3.0])];
    let mut h = heater(params, 8.0).unwrap();
    let mut et = Vec::with_capacity(N);
    let mut ef = Vec::with_capacity(N);
    for _ in 0..N {
        et.push(tick(&mut h, 50.0, 50.0, 1.0) - 35.0);
        ef.push(h.output(OUT_FLOW)[0] - 50.0);
    }
    let n = N as f64;
    let mean = |e: &[f64]| e.iter().sum::<f64>() / e.len() as f64;
    let std = |e: &[f64]| {
        let m = mean(e);
        (e.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (e.len() as f64 - 1.0)).sqrt()
    };
    let correlation = |a: &[f64], b: &[f64]| {
        let (ma, mb) = (mean(a), mean(b));
        let covariance = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum::<f64>() / (a.len() as f64 - 1.0);
        covariance / (std(a) * std(b))
    };
    // Four standard errors (σ/√N for a mean, σ/√(2N) for a std, 1/√N for a correlation): a
    // correct generator fails one of these with probability below 1e-4.
    for (e, s) in [(&et, std_t), (&ef, std_f)] {
        assert!(mean(e).abs() < 4.0 * s / n.sqrt(), "mean {}", mean(e));
        assert!((std(e) / s - 1.0).abs() < 4.0 / (2.0 * n).sqrt(), "std {}", std(e));
        assert!(correlation(&e[1..], &e[..N - 1]).abs() < 4.0 / n.sqrt(), "lag-1 correlation");
    }
    assert!(correlation(&et, &ef).abs() < 4.0 / n.sqrt(), "the two noises are independent");

    let mut again = heater(params, 8.0).unwrap();
    let repeat: Vec<f64> = (0..50).map(|_| tick(&mut again, 50.0, 50.0, 1.0) - 35.0).collect();
    assert_eq!(repeat, et[..50]);
}

#[test]
fn state_round_trip_continues_bit_for_bit() {
    let params: &[(&str, &'static [f64])] = &[("noise_std", &[0.1]), ("flow_noise_std", &[0.5]), ("seed", &[9.0])];
    let mut a = heater(params, 8.0).unwrap();
    let valve = |k: usize| 40.0 + (k % 5) as f64 * 5.0;
    for k in 0..25 {
        tick(&mut a, valve(k), 48.0, 2.0);
    }
    let saved = a.act.save_state();
    let mut b = heater(params, 8.0).unwrap();
    b.act.load_state(&saved).unwrap();
    for k in 25..60 {
        let ya = tick(&mut a, valve(k), 52.0, 3.0);
        let yb = tick(&mut b, valve(k), 52.0, 3.0);
        assert_eq!(ya.to_bits(), yb.to_bits(), "k = {k}");
        assert_eq!(a.output(OUT_FLOW)[0].to_bits(), b.output(OUT_FLOW)[0].to_bits());
    }
    assert!(b.act.load_state(&saved[..saved.len() - 8]).is_err());
}

#[test]
fn unphysical_parameters_are_refused() {
    let err = |p: &[(&str, &'static [f64])]| heater(p, 8.0).err().unwrap();
    assert!(err(&[("dead_times", &[8.0, 78.0, 46.0])]).contains("increasing"));
    assert!(err(&[("gains", &[0.76, 0.8, 0.75])]).contains("heat loss"));
    assert!(err(&[("operating_temperature", &[4.0])]).contains("inlet temperature"));
    assert!(err(&[("time_constant", &[0.0])]).contains("time_constant"));
    let mut h = heater(&[], 8.0).unwrap();
    h.period = 10.0;
    h.set_input(IN_THERMOCOUPLE, &[1.0]);
    assert!(h.step().unwrap_err().contains("created for a loop period of 8 s"));
}

#[test]
fn a_pipe_history_longer_than_an_instance_may_allocate_is_refused() {
    // 78 s of dead time in 1 µs periods: 7.8e7 intervals of history, 3 GB.
    let e = heater(&[], 1e-6).err().unwrap();
    assert!(e.starts_with("the exit pipe's history (78 s of dead time in periods of 0.000001 s) needs 3.1 GB"), "{e}");
    // In 1 ms periods it is 78 000 intervals, and the models have 78 000 coefficients.
    assert!(heater(&[], 1e-3).is_ok());
}

#[test]
fn a_saved_state_resumes_bit_for_bit() {
    // The tank, the exit pipe's history and the noise generators are state.
    let mut p = Params::defaults(&Csth::INFO);
    p = p.with("noise_std", Shape::scalar(), &[0.02]).with("flow_noise_std", Shape::scalar(), &[0.1]);
    Harness::<Csth>::check_resume(&p, 8.0, 30, 40, |t, h| {
        h.set_input(IN_VALVE, &[50.0 + 10.0 * (0.37 * t as f64).sin()]);
        h.set_input(IN_FLOW, &[if t >= 40 { 40.0 } else { 50.0 }]);
        h.set_input(IN_THERMOCOUPLE, &[if t >= 50 { 3.0 } else { 1.0 }]);
    })
    .unwrap();
}
