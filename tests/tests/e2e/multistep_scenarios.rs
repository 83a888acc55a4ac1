//! The multistep controllers' shipped configs (`gpc`, `mapc`) on simulated time, against what the
//! thesis concludes (chapter 4). Measured values are printed (`--nocapture`) and quoted in the
//! comments; each threshold says why it sits where it does.

use super::scenarios::{as_is, error, rms, run_shipped};

/// Sample indices at T = 8 s.
fn at(seconds: f64) -> usize {
    (seconds / 8.0) as usize
}

#[test]
fn gpc_on_the_heater_tracks_setpoint_steps_and_rejects_the_inlet_flow_without_offset() {
    let csv = run_shipped("gpc_csth", as_is);
    let e = error(&csv, "y", "sp");
    // The last 10 samples before each change: settled to the noise (0.02 degC standard
    // deviation; an offset of 0.05 degC would stand out of it). Measured 0.014-0.025.
    for end in [1200.0, 1600.0, 2000.0, 2400.0] {
        let settled = &e[at(end) - 10..at(end)];
        let mean = settled.iter().sum::<f64>() / 10.0;
        eprintln!("gpc_csth: before {end} s: mean error {mean:.4}, rms {:.4}", rms(settled));
        assert!(mean.abs() < 0.05 && rms(settled) < 0.05, "before {end} s: mean {mean}, rms {}", rms(settled));
    }
    // The setpoint step is taken within 12 samples, 1.4 time constants of the tank (the law with
    // N2 = 10, Nu = 1 moves the valve close to its new steady state at once, and thermocouple 1
    // follows with its 70 s time constant and 8 s delay). Measured: within 0.2 degC (10 % of the
    // step) 10 samples after it.
    let up = at(80.0);
    let settled_after = (up..up + 30).find(|&k| e[k..k + 5].iter().all(|x| x.abs() < 0.2)).expect("settles");
    eprintln!("gpc_csth: within 0.2 degC {} samples after the step", settled_after - up);
    assert!(settled_after - up <= 12);
    // The inlet flow drops 20 %: at the old valve the tank would settle 6 degC higher (the energy
    // balance); the loop holds the peak to a fraction of that and brings y back within 0.2 degC
    // in under 3 time constants of the tank (26 samples). Measured: peak +1.76 degC, back after
    // 20 samples (the T-filter's root at 0.8 paces the disturbance rejection).
    let drop = at(1600.0);
    let peak = e[drop..drop + 10].iter().copied().fold(0.0, f64::max);
    let back = (drop..drop + 40).find(|&k| k > drop + 2 && e[k..k + 5].iter().all(|x| x.abs() < 0.2)).expect("back");
    eprintln!("gpc_csth: flow drop: peak {peak:.2} degC, back within 0.2 degC after {} samples", back - drop);
    assert!(peak > 0.5 && peak < 3.0, "the disturbance shows, held well below 6 degC: {peak}");
    assert!(back - drop <= 26, "{} samples", back - drop);
    let valve = csv.column("valve");
    assert!(valve.iter().all(|v| (0.0..=100.0).contains(v)), "within the limits");
}

// The adaptive MAPC loop's figures, judged by their claims tables (configs/claims/fig4_1*.toml);
// `multicon reproduce 4.13 4.17 4.18` shows the same rows in its report.

// Fig. 4.13: the loop converges from its rough initial model and tracks the setpoint steps at
// every R2/R1 (the servo response does not depend on the ratio: thesis-notes derives why).
#[test]
fn fig4_13_the_adaptive_loop_converges_and_tracks_at_every_r2_r1() {
    multicon_tests::assert_figure_reproduces("fig4_13");
}

// Fig. 4.17: the inlet-flow drops are rejected faster the smaller R2/R1.
#[test]
fn fig4_17_disturbance_rejection_is_more_active_at_a_small_r2_r1() {
    multicon_tests::assert_figure_reproduces("fig4_17");
}

// Fig. 4.18: under thermocouple 3's delay mismatch the large ratios keep their loops tracking in
// auto, the small one does not.
#[test]
fn fig4_18_a_large_r2_r1_keeps_the_loop_under_the_delay_mismatch_of_thermocouple_3() {
    multicon_tests::assert_figure_reproduces("fig4_18");
}

// Figs 4.15, 4.20, 4.21: the residual filter of the models these loops estimated is a low-pass
// filter whose band narrows as R2/R1 grows; under the delay mismatch it widens (thesis-notes:
// the thesis's "filter 1's band-width is larger" does not reproduce).
#[test]
fn fig4_15_the_estimated_models_residual_filter_narrows_with_r2_r1_and_widens_under_mismatch() {
    multicon_tests::assert_figure_reproduces("fig4_15");
}
