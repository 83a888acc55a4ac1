use super::*;
use multicon_control::Complex;
use multicon_sdk::harness::Harness;

/// A plant from (name, value) parameter pairs, every other parameter at its default.
fn plant(params: &[(&str, &'static [f64])], period: f64) -> Result<Harness<Ctf>, String> {
    let mut p = Params::defaults(&Ctf::INFO);
    for (name, value) in params {
        let shape = if matches!(*name, "num" | "den") { Shape::vector(value.len() as u32) } else { Shape::scalar() };
        p = p.with(name, shape, value);
    }
    Harness::new(&p, period)
}

/// Outputs y(t_0), ..., y(t_{n-1}) for the input `u(k)` read at tick k.
fn run(h: &mut Harness<Ctf>, n: usize, u: impl Fn(usize) -> f64) -> Vec<f64> {
    (0..n)
        .map(|k| {
            h.set_input(IN_U, &[u(k)]);
            h.step().unwrap();
            h.output(OUT_Y)[0]
        })
        .collect()
}

/// Step response of Σ residues: y(t) = Σ_p Res_p e^{pt} for Y(s) = k / (s Π (s - p_i)).
fn step_response_from_poles(k: f64, poles: &[Complex<f64>], t: f64) -> f64 {
    let all: Vec<Complex<f64>> = std::iter::once(Complex::new(0.0, 0.0)).chain(poles.iter().copied()).collect();
    all.iter()
        .enumerate()
        .map(|(i, &p)| {
            let denom: Complex<f64> = all.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, &q)| p - q).product();
            (Complex::new(k, 0.0) / denom * (p * t).exp()).re
        })
        .sum()
}

#[test]
fn fopdt_with_fractional_delay_matches_the_continuous_step_response_at_the_sampling_instants() {
    // CSTH thermocouple 2 (Table 5.1): 0.76 degC/%, 70 s, 46 s; at T = 8 s the dead time is 5
    // samples and 6 s. A 5 % step from the operating point (50 %, 35 degC) applied from t = 0.
    let (k, tau, theta, ts) = (0.76, 70.0, 46.0, 8.0);
    let mut h = plant(
        &[("den", &[70.0, 1.0]), ("gain", &[0.76]), ("dead_time", &[46.0]), ("u0", &[50.0]), ("y0", &[35.0])],
        ts,
    )
    .unwrap();
    // Tick 0's input describes the interval before the start and is ignored: 1000 must not show.
    let y = run(&mut h, 60, |k| if k == 0 { 1000.0 } else { 55.0 });
    for (i, yi) in y.iter().enumerate() {
        let t = i as f64 * ts;
        let expected = if t < theta { 35.0 } else { 35.0 + 5.0 * k * (1.0 - (-(t - theta) / tau).exp()) };
        assert!((yi - expected).abs() < 1e-10, "t = {t}: {yi} vs {expected}");
    }
}

#[test]
fn third_order_rohrs_process_matches_its_analytic_step_response() {
    // Eq. 3.6.1: 2/(s+1) · 229/(s^2+30s+229) e^{-θs}, with θ = 0.45 s at T = 0.3 s (1 sample + 0.15 s),
    // against the partial-fraction step response (poles -1, -15 ± 2j).
    let mut h = plant(&[("num", &[458.0]), ("den", &[1.0, 31.0, 259.0, 229.0]), ("dead_time", &[0.45])], 0.3).unwrap();
    let poles = [Complex::new(-1.0, 0.0), Complex::new(-15.0, 2.0), Complex::new(-15.0, -2.0)];
    let y = run(&mut h, 80, |_| 1.0);
    for (i, yi) in y.iter().enumerate() {
        let t = i as f64 * 0.3 - 0.45;
        let expected = if t <= 0.0 { 0.0 } else { step_response_from_poles(458.0, &poles, t) };
        assert!((yi - expected).abs() < 1e-10, "t = {}: {yi} vs {expected}", t + 0.45);
    }
    assert!((y[79] - 2.0).abs() < 1e-6, "settles at the dc gain 2: {}", y[79]);
}

#[test]
fn biproper_plant_with_dead_time_has_its_feedthrough_delayed() {
    // (s+2)/(s+1) e^{-0.25 s}: step response 2 - e^{-(t-θ)} from t = θ on (a jump to 1 at θ).
    let mut h = plant(&[("num", &[1.0, 2.0]), ("den", &[1.0, 1.0]), ("dead_time", &[0.25])], 0.1).unwrap();
    let y = run(&mut h, 30, |_| 1.0);
    for (i, yi) in y.iter().enumerate() {
        let t = i as f64 * 0.1;
        let expected = if t < 0.25 { 0.0 } else { 2.0 - (-(t - 0.25)).exp() };
        assert!((yi - expected).abs() < 1e-10, "t = {t}: {yi} vs {expected}");
    }
    let err = plant(&[("num", &[1.0, 2.0]), ("den", &[1.0, 1.0])], 0.1).err().unwrap();
    assert!(err.contains("direct feedthrough"), "{err}");
}

#[test]
fn at_the_operating_point_the_output_stays_at_y0() {
    let mut h = plant(&[("den", &[10.0, 1.0]), ("gain", &[2.0]), ("u0", &[40.0]), ("y0", &[-3.0])], 1.0).unwrap();
    assert!(run(&mut h, 50, |_| 40.0).iter().all(|&y| y == -3.0));
    // A deviation of +1 settles at y0 + K.
    let y = run(&mut h, 200, |_| 41.0);
    assert!((y[199] - (-3.0 + 2.0)).abs() < 1e-8, "{}", y[199]);
}

#[test]
fn model_output_is_the_zoh_model_seen_from_the_controller() {
    // Rohrs process at T = 0.1 s: thesis eq. 3.6.3 prints
    // (0.037 + 0.0717 z^-1 + 0.0078 z^-2) / (1 - 1.3422 z^-1 + 0.4455 z^-2 - 0.045 z^-3) U(t-4).
    let params: &[(&str, &'static [f64])] =
        &[("num", &[458.0]), ("den", &[1.0, 31.0, 259.0, 229.0]), ("dead_time", &[0.3])];
    let mut h = plant(params, 0.1).unwrap();
    h.step().unwrap();
    let model = h.output(OUT_MODEL).to_vec();
    assert_eq!(model.len(), 7 + 4 + 1, "z^-4 (b0 + b1 z^-1 + b2 z^-2): 7 numerator and 4 denominator terms");
    let printed = [0.0, 0.0, 0.0, 0.0, 0.037, 0.0717, 0.0078, 1.0, -1.3422, 0.4455, -0.045, 0.1];
    // Half a unit in the last printed digit of each coefficient.
    let tolerance = [0.0, 0.0, 0.0, 0.0, 5e-4, 5e-5, 5e-5, 0.0, 5e-5, 5e-5, 5e-4, 0.0];
    for (i, ((m, p), tol)) in model.iter().zip(printed).zip(tolerance).enumerate() {
        assert!((m - p).abs() <= tol + 1e-15, "coefficient {i}: {m} vs printed {p}");
    }

    // The loop through a one-tick-delayed alias: y(k) = [G u_ctrl](k) with u_ctrl(k-1) read at k.
    // Check by running the model's own difference equation on the controller's sequence.
    let (num, den) = (&model[..7], &model[7..11]);
    let u_ctrl = |k: usize| ((k * 7919) % 13) as f64 - 6.0;
    let mut plant_run = plant(params, 0.1).unwrap();
    let y = run(&mut plant_run, 60, |k| if k == 0 { 0.0 } else { u_ctrl(k - 1) });
    let mut y_model = vec![0.0; 60];
    for k in 0..60 {
        let forced: f64 = (0..num.len()).filter(|&i| i <= k).map(|i| num[i] * u_ctrl(k - i)).sum();
        let free: f64 = (1..den.len()).filter(|&j| j <= k).map(|j| den[j] * y_model[k - j]).sum();
        y_model[k] = forced - free;
        assert!((y[k] - y_model[k]).abs() < 1e-9, "k = {k}: {} vs {}", y[k], y_model[k]);
    }
}

#[test]
fn model_is_sized_for_the_period_given_at_create_and_absent_without_one() {
    let mut h = plant(&[("dead_time", &[0.5])], 0.1).unwrap();
    // ZOH of e^{-0.5s}/(s+1) at 0.1 s: b z^-6 / (1 - a z^-1), 5 samples of dead time and one of the hold.
    assert_eq!(h.output(OUT_MODEL).len(), 7 + 2 + 1, "7 numerator, 2 denominator terms and the sample time");
    h.period = 0.2;
    let err = h.step().unwrap_err();
    assert!(err.contains("created for a loop period of 0.1 s") && err.contains("stepped at 0.2 s"), "{err}");

    // A device emulator steps the plant at whatever intervals real time gives: no model.
    let p = Params::defaults(&Ctf::INFO).with("dead_time", Shape::scalar(), &[0.5]);
    let mut h = Harness::<Ctf>::without_fixed_period(&p, 0.2).unwrap();
    h.step().unwrap();
    assert_eq!(h.output(OUT_MODEL), &[0.0, 1.0, 0.2]);
    h.period = 0.35;
    h.step().expect("any period");
}

#[test]
fn measurement_noise_is_white_with_the_requested_spread() {
    // Constant input at the operating point: the output minus y0 is the noise alone.
    const N: usize = 20_000;
    const STD: f64 = 0.5;
    let params: &[(&str, &'static [f64])] = &[("noise_std", &[STD]), ("seed", &[42.0]), ("y0", &[10.0])];
    let mut h = plant(params, 1.0).unwrap();
    let e: Vec<f64> = run(&mut h, N, |_| 0.0).iter().map(|y| y - 10.0).collect();
    let n = N as f64;
    let mean = e.iter().sum::<f64>() / n;
    let std = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let lag1 = e.windows(2).map(|w| (w[0] - mean) * (w[1] - mean)).sum::<f64>() / (n - 1.0) / std.powi(2);
    // Four standard errors: the mean's is σ/√N, the sample std's σ/√(2N), a lag-1 autocorrelation's
    // 1/√N. A correct generator fails one of these with probability below 1e-4.
    assert!(mean.abs() < 4.0 * STD / n.sqrt(), "mean {mean}");
    assert!((std / STD - 1.0).abs() < 4.0 / (2.0 * n).sqrt(), "std {std}");
    assert!(lag1.abs() < 4.0 / n.sqrt(), "lag-1 autocorrelation {lag1}");

    let mut same = plant(params, 1.0).unwrap();
    let again: Vec<f64> = run(&mut same, 100, |_| 0.0).iter().map(|y| y - 10.0).collect();
    assert_eq!(again, e[..100], "a seed gives one sequence");
    let mut other = plant(&[("noise_std", &[STD]), ("seed", &[43.0])], 1.0).unwrap();
    assert_ne!(run(&mut other, 100, |_| 0.0), again);
}

#[test]
fn state_round_trip_continues_bit_for_bit() {
    let params: &[(&str, &'static [f64])] =
        &[("den", &[4.0, 1.0]), ("dead_time", &[2.5]), ("noise_std", &[0.1]), ("seed", &[7.0])];
    let mut a = plant(params, 1.0).unwrap();
    run(&mut a, 6, |k| k as f64);
    let saved = a.act.save_state();
    let mut b = plant(params, 1.0).unwrap();
    b.act.load_state(&saved).unwrap();
    b.tick = a.tick;
    let ya = run(&mut a, 10, |k| (k * k) as f64);
    let yb = run(&mut b, 10, |k| (k * k) as f64);
    assert_eq!(ya.iter().map(|y| y.to_bits()).collect::<Vec<_>>(), yb.iter().map(|y| y.to_bits()).collect::<Vec<_>>());
    assert!(b.act.load_state(&saved[..saved.len() - 8]).is_err());

    // A state saved before the first step restores a plant that has not started.
    let fresh = plant(params, 1.0).unwrap().act.save_state();
    let mut c = plant(params, 1.0).unwrap();
    c.act.load_state(&fresh).unwrap();
    let mut reference = plant(params, 1.0).unwrap();
    assert_eq!(run(&mut c, 3, |_| 99.0), run(&mut reference, 3, |_| 99.0));
}

#[test]
fn gain_change_on_line_acts_on_new_inputs_only() {
    // Integrator-like slow lag: after a change of K the output continues from where it was.
    let mut h = plant(&[("den", &[100.0, 1.0]), ("dead_time", &[1.0])], 1.0).unwrap();
    let before = run(&mut h, 20, |_| 1.0);
    h.act.set_param(PORT_GAIN, ValueRef { shape: Shape::scalar(), data: &[3.0] }).unwrap();
    let after = run(&mut h, 2, |_| 1.0);
    let step = before[19] - before[18];
    assert!((after[0] - before[19]).abs() < 4.0 * step, "no jump: {} -> {}", before[19], after[0]);
    assert!(h.act.set_param(PORT_NOISE, ValueRef { shape: Shape::scalar(), data: &[-1.0] }).is_err());
    assert!(h.act.set_param(3, ValueRef { shape: Shape::vector(1), data: &[2.0] }).unwrap_err().contains("on line"));
}

#[test]
fn a_saved_state_resumes_bit_for_bit() {
    // A continuous plant with dead time (the sampled delay line) and measurement noise.
    let p = Params::defaults(&Ctf::INFO)
        .with("num", Shape::vector(1), &[2.0])
        .with("den", Shape::vector(3), &[10.0, 7.0, 1.0])
        .with("dead_time", Shape::scalar(), &[2.5])
        .with("noise_std", Shape::scalar(), &[0.05]);
    Harness::<Ctf>::check_resume(&p, 1.0, 30, 40, |t, h| h.set_input(IN_U, &[(0.37 * t as f64).sin()])).unwrap();
}
