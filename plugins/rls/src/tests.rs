//! The ACT as the host drives it (through the harness): its ports, the estimate of a simulated
//! thermocouple-1 CSTH model under PRBS, the fault protocol, parameter checks, on-line changes
//! and a restored instance continuing bit for bit. The mathematics has its own tests in
//! multicon-control (estimation/tests.rs).

use super::*;
use multicon_sdk::harness::Harness;

/// Thermocouple 1 of the CSTH at 8 s (docs/adaptive.md): a = e^{-8/70}, b = 0.76 (1 − a), d = 1.
fn tc1() -> (f64, f64) {
    let a1 = (-8.0f64 / 70.0).exp();
    (-a1, 0.76 * (1.0 - a1))
}

fn harness(extra: &[(&str, Shape, &'static [f64])]) -> Harness<Rls> {
    let mut params = Params::defaults(&Rls::INFO).with("delay", Shape::scalar(), &[1.0]);
    for (name, shape, value) in extra {
        params = params.with(name, *shape, value);
    }
    Harness::new(&params, 8.0).unwrap()
}

/// A PRBS (±5 %, a new bit every 1-3 samples from a 16-bit LFSR) around 50 %.
fn prbs(n: usize) -> Vec<f64> {
    let mut reg: u16 = 0xACE1;
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let bit = (reg ^ (reg >> 2) ^ (reg >> 3) ^ (reg >> 5)) & 1;
        reg = (reg >> 1) | (bit << 15);
        let hold = 1 + (reg as usize % 3);
        for _ in 0..hold {
            out.push(if reg & 1 == 1 { 55.0 } else { 45.0 });
        }
    }
    out.truncate(n);
    out
}

/// y(t) = −a1 y(t−1) + b1 u(t−1) around 35 °C, u the port's value (valve over the last period).
fn plant(u: &[f64]) -> Vec<f64> {
    let (a1, b1) = tc1();
    let mut y = vec![35.0; u.len()];
    for t in 1..u.len() {
        y[t] = 35.0 - a1 * (y[t - 1] - 35.0) + b1 * (u[t - 1] - 50.0);
    }
    y
}

fn feed(h: &mut Harness<Rls>, u: f64, y: f64) {
    h.set_input(IN_U, &[u]);
    h.set_input(IN_Y, &[y]);
    h.step().unwrap();
}

#[test]
fn port_names_are_unique() {
    for (i, p) in PORTS.iter().enumerate() {
        assert!(PORTS[..i].iter().all(|q| q.name != p.name), "two ports are called '{}'", p.name);
    }
}

#[test]
fn ports_are_sized_by_the_orders_and_c_shows_one_zero_without_v() {
    let h = harness(&[("na", Shape::scalar(), &[2.0]), ("nb", Shape::scalar(), &[3.0])]);
    assert_eq!(h.output(OUT_A).len(), 2);
    assert_eq!(h.output(OUT_B).len(), 3);
    assert_eq!(h.output(OUT_C), &[0.0]);
    assert_eq!(h.output(OUT_THETA).len(), 5);
    // z^-(d+1) B/A: d + 1 + nb numerator, na + 1 denominator coefficients, and the sample time.
    assert_eq!(h.output(OUT_MODEL).len(), (1 + 1 + 3) + 3 + 1);
    let h = harness(&[("nc", Shape::scalar(), &[2.0])]);
    assert_eq!(h.output(OUT_C).len(), 2);
}

#[test]
fn the_estimate_of_a_noise_free_plant_is_its_model_and_the_model_output_is_z_d1_b_over_a() {
    // The thesis's parest settings except the dead-zone, whose db_l = 0.1 stops learning once the
    // errors are below it (noise-free they would be, long before convergence): off here.
    // Ydstie with no noise forgets nothing, so the prior leaves P(t) P0^-1 (θ0 − θ): about
    // 1e-3 of θ after 2000 samples; constant λ = 0.95 forgets it (λ^N = 1e-44): rounding.
    let mut h = harness(&[
        ("dead_zone_on", Shape::flag(), &[0.0]),
        ("forgetting", Shape::scalar(), &[0.0]),
        ("lambda_constant", Shape::scalar(), &[0.95]),
    ]);
    let u = prbs(2000);
    let y = plant(&u);
    for t in 0..u.len() {
        feed(&mut h, u[t], y[t]);
    }
    let (a1, b1) = tc1();
    assert!((h.output(OUT_A)[0] - a1).abs() < 1e-12, "a = {:?}", h.output(OUT_A));
    assert!((h.output(OUT_B)[0] - b1).abs() < 1e-12, "b = {:?}", h.output(OUT_B));
    let model = h.output(OUT_MODEL);
    assert_eq!(&model[..2], &[0.0, 0.0], "the hold and d = 1");
    assert_eq!((model[2], model[3], model[4], model[5]), (h.output(OUT_B)[0], 1.0, h.output(OUT_A)[0], 8.0));
    assert_eq!(h.output(OUT_ESTIMATING), &[1.0]);
    assert_eq!(h.output(OUT_FAULT), &[0.0]);
    // With T = 1 the error is the one-step prediction error of y: zero here, to rounding.
    assert!(h.output(OUT_ERROR)[0].abs() < 1e-10);
}

#[test]
fn a_nan_input_faults_freezes_the_estimate_and_auto_clears_it() {
    let mut h = harness(&[]);
    let u = prbs(300);
    let y = plant(&u);
    for t in 0..200 {
        feed(&mut h, u[t], y[t]);
    }
    let theta = h.output(OUT_THETA).to_vec();
    let error = h.output(OUT_ERROR)[0];
    feed(&mut h, u[200], f64::NAN);
    assert_eq!((h.output(OUT_FAULT)[0], h.output(OUT_ESTIMATING)[0]), (1.0, 0.0));
    assert_eq!(h.output(OUT_ERROR)[0], error, "no NaN written: the error is held");
    for t in 201..250 {
        feed(&mut h, u[t], y[t]);
        assert_eq!(h.output(OUT_THETA), &theta[..], "frozen while latched");
        assert_eq!(h.output(OUT_FAULT), &[1.0]);
    }
    h.set_mode(Mode::Manual).unwrap();
    feed(&mut h, u[250], y[250]);
    assert_eq!(h.output(OUT_FAULT), &[1.0], "manual does not clear it");
    h.set_mode(Mode::Auto).unwrap();
    feed(&mut h, u[251], y[251]);
    assert_eq!((h.output(OUT_FAULT)[0], h.output(OUT_ESTIMATING)[0]), (0.0, 1.0));
    // estimate off and on clears it too.
    feed(&mut h, f64::INFINITY, y[252]);
    assert_eq!(h.output(OUT_FAULT), &[1.0]);
    h.act.set_param(PORT_ESTIMATE, ValueRef { shape: Shape::flag(), data: &[0.0] }).unwrap();
    h.act.set_param(PORT_ESTIMATE, ValueRef { shape: Shape::flag(), data: &[1.0] }).unwrap();
    feed(&mut h, u[253], y[253]);
    assert_eq!(h.output(OUT_FAULT), &[0.0]);
}

#[test]
fn a_covariance_fault_restarts_from_p0_when_auto_clears_it() {
    // No protection, λ = 0.9, no excitation: trace 20/0.9^k passes trace_fault = 1e6.
    let mut h = harness(&[
        ("forgetting", Shape::scalar(), &[0.0]),
        ("lambda_constant", Shape::scalar(), &[0.9]),
        ("trace_max", Shape::scalar(), &[0.0]),
        ("trace_fault", Shape::scalar(), &[1e6]),
        ("dead_zone_on", Shape::flag(), &[0.0]),
    ]);
    for _ in 0..200 {
        feed(&mut h, 50.0, 35.0);
    }
    assert_eq!(h.output(OUT_FAULT), &[1.0]);
    assert!(h.output(OUT_TRACE)[0] > 1e6);
    h.set_mode(Mode::Auto).unwrap();
    feed(&mut h, 50.0, 35.0);
    assert_eq!(h.output(OUT_FAULT), &[0.0]);
    // P0 = 10 I for 2 parameters, then one update's 1/0.9.
    assert!((h.output(OUT_TRACE)[0] - 20.0 / 0.9).abs() < 1e-12, "trace {}", h.output(OUT_TRACE)[0]);
}

#[test]
fn bad_parameters_are_refused_with_a_reason_and_nothing_changes() {
    let create = |extra: &[(&str, Shape, &'static [f64])]| {
        let mut params = Params::defaults(&Rls::INFO);
        for (name, shape, value) in extra {
            params = params.with(name, *shape, value);
        }
        Harness::<Rls>::new(&params, 8.0).err().unwrap_or_default()
    };
    assert!(create(&[("forgetting", Shape::scalar(), &[3.0])]).contains("forgetting must be 0"));
    assert!(
        create(&[("forgetting", Shape::scalar(), &[0.0]), ("lambda_constant", Shape::scalar(), &[1.5])])
            .contains("lambda")
    );
    assert!(create(&[("db_h", Shape::scalar(), &[0.05])]).contains("db_h"));
    assert!(create(&[("trace_max", Shape::scalar(), &[5.0])]).contains("trace_max"));
    assert!(create(&[("a0", Shape::vector(2), &[0.5, 0.1])]).contains("a0 needs 1"));
    assert!(create(&[("t_filter", Shape::vector(2), &[0.0, 1.0])]).contains("leading"));
    assert!(create(&[("nb", Shape::scalar(), &[0.0])]).contains("nb must be"));
    assert!(create(&[("p0", Shape::scalar(), &[-1.0])]).contains("p0"));
    assert!(create(&[("norm_c", Shape::scalar(), &[0.0])]).contains("norm_c"));

    let mut h = harness(&[]);
    let set = |h: &mut Harness<Rls>, port: usize, v: f64| {
        h.act.set_param(port, ValueRef { shape: Shape::scalar(), data: &[v] })
    };
    assert!(set(&mut h, PORT_SIGMA, 0.0).unwrap_err().contains("sigma"));
    assert!(set(&mut h, PORT_DB_L, 2000.0).unwrap_err().contains("db_h"), "db_l above db_h");
    assert!(set(&mut h, PORT_TRACE_FAULT, 100.0).unwrap_err().contains("trace_fault"));
    assert!(set(&mut h, PORT_OUTLIER_LIMIT, 2.5).unwrap_err().contains("outlier_limit"));
    assert!(
        h.act.set_param(port(PORTS, Role::Parameter, "na"), ValueRef { shape: Shape::scalar(), data: &[2.0] }).is_err()
    );
    let knobs = h.act.knobs;
    // Accepted changes: switch to constant trace on line, then a bound.
    set(&mut h, PORT_FORGETTING, 2.0).unwrap();
    set(&mut h, PORT_TRACE_MAX, 50.0).unwrap();
    assert_ne!(h.act.knobs, knobs);
    assert_eq!(
        h.act.est.rls().settings().forgetting,
        Forgetting::ConstantTrace { target: 20.0, lambda_min: DEFAULT_LAMBDA_MIN }
    );
    assert!(set(&mut h, PORT_TRACE_TARGET, 60.0).unwrap_err().contains("trace_target"), "above the bound");
}

#[test]
fn a_restored_instance_continues_bit_for_bit() {
    let extra: &[(&str, Shape, &'static [f64])] = &[
        ("na", Shape::scalar(), &[2.0]),
        ("nb", Shape::scalar(), &[2.0]),
        ("t_filter", Shape::vector(2), &[1.0, -0.8]),
        ("db_l", Shape::scalar(), &[0.001]),
    ];
    let mut a = harness(extra);
    let u = prbs(600);
    let y = plant(&u);
    for t in 0..300 {
        feed(&mut a, u[t], y[t]);
    }
    let mut b = harness(extra);
    b.act.load_state(&a.act.save_state()).unwrap();
    for t in 300..600 {
        feed(&mut a, u[t], y[t]);
        feed(&mut b, u[t], y[t]);
        for out in 0..Rls::INFO.ports.iter().filter(|p| p.role == Role::Output).count() {
            let bits = |h: &Harness<Rls>| h.output(out).iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "t = {t}, output {out}");
        }
    }
    assert!(b.act.load_state(&[0u8; 16]).is_err());
}

#[test]
fn a_saved_state_resumes_bit_for_bit() {
    let params = Params::defaults(&Rls::INFO).with("delay", Shape::scalar(), &[1.0]);
    let u = prbs(120);
    Harness::<Rls>::check_resume(&params, 8.0, 60, 60, |t, h| {
        let k = t as usize;
        h.set_input(IN_U, &[u[k]]);
        // A first-order response to the PRBS, evaluated from the tick alone.
        let y: f64 = (1..=k).map(|j| 0.08 * 0.89f64.powi(j as i32 - 1) * u[k - j]).sum();
        h.set_input(IN_Y, &[35.0 + y]);
    })
    .unwrap();
}
