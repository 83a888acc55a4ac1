//! The RAC scenarios of thesis chapter 3 (configs/rac_*.toml: Tables 3.1 and 3.2), run on
//! simulated time through the real plugins, and the root loci of section 3.4 and Fig. 3.10,
//! against what the thesis concludes from them. The claims, their windows and thresholds, each
//! with why it sits where it does and the measured value, are the tables in configs/claims/
//! (fig3_3, fig3_4, fig3_9, fig3_13, fig3_16, fig3_21): the rows `multicon reproduce` judges in
//! its report. Where a printed setting does not do what the thesis says, the row asserts what it
//! does, judged "differs", and docs/thesis-notes.md says why.

use multicon_tests::assert_figure_reproduces;

// Section 3.4 and Fig. 3.3: the augmented zeros of the example, case I (0.6/3.4, not the printed
// 0.3) and case II (12.12, not 2).
#[test]
fn fig3_3_the_augmented_zeros_of_section_3_4_need_lambda_above_the_locus_threshold() {
    assert_figure_reproduces("fig3_3");
}

// Figs. 3.4, 3.5, 3.7, 3.8 (Table 3.1 runs 1, 2): the integrator in the predictor, and the dead-zone's size.
#[test]
fn fig3_4_the_predictor_s_integrator_tracks_without_offset_while_the_dead_zone_freezes_the_estimate() {
    assert_figure_reproduces("fig3_4");
}

// Figs. 3.9-3.12, 3.14, 3.15 (Table 3.1 runs 3-5, 7, 8): delay underestimated by 3 samples;
// Q = 0 collapses g0, Q = 5Δ (above Fig. 3.10's threshold 4.39) tracks.
#[test]
fn fig3_9_under_delay_mismatch_q_0_collapses_g0_and_q_5_delta_tracks() {
    assert_figure_reproduces("fig3_9");
}

// Fig. 3.13 (Table 3.1 run 6): model II, non-minimum phase; the printed Q = 5Δ is below the
// locus threshold 6.21.
#[test]
fn fig3_13_on_the_non_minimum_phase_model_rac_needs_lambda_above_the_locus_threshold() {
    assert_figure_reproduces("fig3_13");
}

// Figs. 3.16-3.20 (Table 3.2 runs 1-5): the heater, thermocouple 3, d^ = 5; the Q weightings
// whose augmented zeros are stable track, the others (runs 2 and 4 as printed) do not.
#[test]
fn fig3_16_on_the_heater_q_weightings_whose_augmented_zeros_are_stable_track_and_the_others_do_not() {
    assert_figure_reproduces("fig3_16");
}

// Figs. 3.21-3.22 (Table 3.2 runs 6-7): P and Q tuned on line, then the inlet flow steps.
#[test]
fn fig3_21_on_the_heater_tuned_on_line_rejects_the_inlet_flow_steps() {
    assert_figure_reproduces("fig3_21");
}

// ---------------------------------------------------------------------------------------------
// `multicon locus`: section 3.4's examples and Fig. 3.10 from the command line.

#[allow(dead_code, clippy::approx_constant, clippy::excessive_precision)]
mod locus_reference {
    include!("../../../sdk/control/tests/reference/locus_reference.rs");
}

#[test]
fn rac_locus_command_prints_the_threshold_and_draws_the_locus() {
    let dir = tempfile::tempdir().expect("temp dir");
    let png = dir.path().join("fig3_10.png");
    let output = std::process::Command::new(multicon_tests::multicon_bin())
        .args(["locus", "--num", "0.31265,0.19336,0.0029163", "--den", "1,-0.75916,0.013708,-0.0000914"])
        .args(["--delay", "3", "--model-delay", "0", "--lambda", "1:6:0.01", "--png"])
        .arg(&png)
        .output()
        .expect("run multicon");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}{}", String::from_utf8_lossy(&output.stderr));
    // The threshold line against numpy/brentq (make_locus_reference.py), to the 12 digits printed.
    let line = stdout.lines().find(|l| l.starts_with("threshold:")).expect("a threshold line");
    let printed: f64 = line.split("λ > ").nth(1).and_then(|r| r.split(' ').next()).unwrap().parse().unwrap();
    let case = locus_reference::LOCUS.iter().find(|c| c.name == "fig_3_10_rohrs_model_i_3_samples").unwrap();
    assert!((printed - case.threshold).abs() < 1e-9, "{printed} vs {}", case.threshold);
    // A PNG of 1200 x 600 pixels (its IHDR chunk), not empty.
    let bytes = std::fs::read(&png).expect("the PNG");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let dim = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    assert_eq!((dim(16), dim(20)), (1200, 600));
    assert!(bytes.len() > 10_000, "{} bytes", bytes.len());
    // Bad input is refused with the reason and exit code 2, nothing drawn.
    let bad = std::process::Command::new(multicon_tests::multicon_bin())
        .args(["locus", "--num", "1", "--den", "1,-0.5", "--delay", "0", "--model-delay", "2"])
        .output()
        .expect("run multicon");
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("model delay"), "{}", String::from_utf8_lossy(&bad.stderr));
}
