//! The MKFP's open-loop prediction study of thesis section 4.2.4 (configs/fig4_3.toml,
//! fig4_4.toml: the `ctf` plant of eq. 4.2.34 with the disturbance and noise of eq. 4.2.36, three
//! `kfp` predictors), run through the study module and the `multicon study prediction` command,
//! against the thesis's conclusions (the claims table configs/claims/fig4_3.toml, as the report
//! judges it) and against the optimal predictor's error variance computed independently (scipy,
//! sdk/control/tests/reference/make_mkfp_reference.py).
//!
//! Values measured on the shipped configs are quoted in the comments (`--nocapture` prints them).

use multicon::study::prediction::{self, PredictionOptions, PredictionStudy};
use multicon_tests::{Csv, multicon_bin, workspace_root};
use std::process::Command;
use std::time::Duration;

#[allow(dead_code, clippy::approx_constant, clippy::excessive_precision)]
mod reference {
    include!("../../../sdk/control/tests/reference/mkfp_reference_data.rs");
}

const PREDICTORS: [&str; 3] = ["kfp_r2_4", "kfp_r120", "kfp_r6000"];

fn study(config: &str, options: PredictionOptions) -> PredictionStudy {
    let path = workspace_root().join("configs").join(config);
    let s = prediction::run(&path, &options).unwrap_or_else(|e| panic!("{config}: {e}"));
    println!("{}", s.table());
    s
}

// Figs. 4.3-4.6: the thesis's conclusions about the study (the least variance at the right R2/R1
// and d^, offset-free prediction, a small ratio tracking and a large one pseudo-predicting at
// d^ = 1, worse when the delay is overestimated, a large R2/R1 best beyond a few samples of
// mismatch only) are the rows of configs/claims/fig4_3.toml, which `multicon reproduce` judges
// in its report; the measured values are quoted there.
#[test]
fn fig4_3_the_variance_against_the_model_delay_has_the_shape_of_fig_4_6() {
    multicon_tests::assert_figure_reproduces("fig4_3");
}

#[test]
fn without_mismatch_the_measured_variances_are_the_optimal_predictors() {
    // The error variance of Ŷ(t+7|t) of a steady filter with gain L on the true process, from
    // its filtering-error Lyapunov equation (scipy); the study's runs use the time-varying
    // filter, converged after the skipped tenth.
    let long = Duration::from_secs(200_000); // 40 000 samples
    let options = |reference: Option<&str>| PredictionOptions {
        delays: Some(vec![6]),
        reference: reference.map(str::to_string),
        until: Some(long),
        ..Default::default()
    };
    let clean = study("fig4_3.toml", options(Some("y_process")));
    let measured = study("fig4_3.toml", options(None));
    assert_eq!(reference::PREDICTION.len(), 3);
    for (case, p) in reference::PREDICTION.iter().zip(PREDICTORS) {
        let row = clean.row(p, 6).unwrap();
        assert_eq!((row.r1, row.r2), (case.r1, case.r2), "{p} is the case {}", case.name);
        // Relative standard deviation of this variance estimate over 36 000 samples, measured on
        // 12 seeds of a NumPy simulation of the same process (whose mean over the seeds matches
        // the theory to 0.5 %): 1 %, 1.5 %, 2.4 % (the slow filter of R2/R1 = 6000 leaves a
        // slowly varying error). The shipped seeds give +1.7 %, +5.3 %, +7.6 % (one realisation:
        // the three errors are strongly correlated); the predictions themselves equal an
        // independent NumPy filter run on this run's data to 1e-13. Five standard deviations;
        // an error of alignment (Y(t+d) for Y(t+d+1)) or of model would be tens of percent.
        let tolerance = [0.05, 0.08, 0.12][PREDICTORS.iter().position(|q| *q == p).unwrap()];
        let ratio = row.variance / case.variance;
        println!("{p}: measured {:.4}, optimal theory {:.4} (ratio {ratio:.4})", row.variance, case.variance);
        assert!((ratio - 1.0).abs() < tolerance, "{p}: {} vs {}", row.variance, case.variance);
        // Against the measurement, η2(t+7) is independent of the prediction: + R2 = 0.3. The
        // same runs, so only η2's own sample variance differs (2 % of 0.3).
        let with_noise = measured.row(p, 6).unwrap().variance;
        assert!((with_noise - row.variance - case.r2_true).abs() < 0.03, "{p}: {with_noise} vs {} + 0.3", row.variance);
    }
}

fn multicon(args: &[&str]) -> std::process::Output {
    Command::new(multicon_bin()).args(args).current_dir(workspace_root()).env_remove("RUST_LOG").output().unwrap()
}

#[test]
fn the_study_command_tabulates_and_writes_csv_and_only_the_ratio_matters() {
    let dir = tempfile::tempdir().unwrap();
    let csv_path = dir.path().join("study.csv");
    let out = multicon(&[
        "study",
        "prediction",
        "configs/fig4_4.toml",
        "--delays",
        "1,6",
        "--ratios",
        "120",
        "--until",
        "20000s",
        "--csv",
        csv_path.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("process delay d = 6") && stdout.contains("least variance"), "{stdout}");
    let text = std::fs::read_to_string(&csv_path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("predictor,delay,r1,r2,ratio,samples,mean,variance"));
    // The predictor's name, then numbers.
    let rows: Vec<(String, Vec<f64>)> = lines
        .map(|l| {
            let (name, rest) = l.split_once(',').unwrap();
            (name.to_string(), rest.split(',').map(|v| v.parse().unwrap()).collect())
        })
        .collect();
    assert_eq!(rows.len(), 6, "3 predictors x 2 delays");
    assert_eq!(rows.iter().map(|r| r.0.as_str()).collect::<Vec<_>>()[..3], PREDICTORS);
    // Every predictor at R2/R1 = 120: kfp_r2_4 and kfp_r120 (R2 = 0.3, R1 = 0.0025) are the same
    // filter, kfp_r6000 (R2 = 15, R1 = 0.125) differs only in its first samples (P0 relative to
    // R), which the skip leaves out: the ratio alone sets the steady filter (section 4.2.2).
    let (ratio, variance): (Vec<f64>, Vec<f64>) = rows.iter().map(|(_, v)| (v[3], v[6])).unzip();
    assert!(ratio.iter().all(|r| (r - 120.0).abs() < 1e-9), "{ratio:?}");
    for pair in variance.chunks(3) {
        assert_eq!(pair[0], pair[1]);
        assert!((pair[2] / pair[0] - 1.0).abs() < 1e-6, "{pair:?}");
    }
    // Wrong requests are refused with the reason.
    let out = multicon(&["study", "prediction", "configs/fig4_4.toml", "--predictor", "nosuch"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no kfp instance 'nosuch'"));
    let out = multicon(&["study", "prediction", "configs/fig4_4.toml", "--delays", "5..2"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("empty"));
    let out = multicon(&["study", "prediction", "configs/fig2_8.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no kfp instance"));
}

#[test]
fn the_shipped_configs_run_and_record_the_three_predictions() {
    let dir = tempfile::tempdir().unwrap();
    for config in ["fig4_3", "fig4_4"] {
        let csv_path = dir.path().join(format!("{config}.csv"));
        let out = multicon(&[
            "run",
            &format!("configs/{config}.toml"),
            "--until",
            "2000s",
            "--csv",
            csv_path.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{config}: {}", String::from_utf8_lossy(&out.stderr));
        let csv = Csv::read(&csv_path);
        let mut header = vec!["t", "U", "y", "y_process", "kfp_r2_4.y_pred", "kfp_r120.y_pred", "kfp_r6000.y_pred"];
        if config == "fig4_3" {
            // Fig. 4.2 draws the steps under the input.
            header.push("steps.y");
        }
        assert_eq!(csv.header, header);
        assert_eq!(csv.rows.len(), 400);
        // The input: steps of 10 with a PRBS of magnitude one.
        let u = csv.column("U");
        assert!(u.iter().all(|v| [-1.0, 1.0, 9.0, 11.0].contains(v)), "{config}");
        if config == "fig4_3" {
            let steps = csv.column("steps.y");
            assert!(steps.iter().all(|v| [0.0, 10.0].contains(v)), "{steps:?}");
            assert!(u.iter().zip(&steps).all(|(u, s)| (u - s).abs() == 1.0));
        }
    }
}

/// The steady-state predictor's G_f reaches the viewer as a transfer function at the start and
/// again when the schedule raises R2/R1 from 120 to 6000: unit gain, poles inside the unit
/// circle moving towards 1 (0.78 ± 0.17j, then 0.905 ± 0.058j), and the Bode plot python-control
/// computes from the logged coefficients.
#[test]
fn the_residual_filter_reaches_the_viewer_when_r2_r1_changes() {
    use crate::rerun::{dump, numbers, rows, verify};
    let dir = tempfile::tempdir().unwrap();
    let shipped = std::fs::read_to_string(workspace_root().join("configs/fig4_3.toml")).unwrap();
    let steady = shipped.replace("n2 = 13 }", "n2 = 13, adaptive = false }");
    let historian = steady.find("[[historian]]").unwrap();
    let rrd = dir.path().join("fig4_3.rrd");
    let config = format!(
        "{}[[schedule]]\nat = \"500s\"\nset = {{ \"kfp_r120.r1\" = 0.00005 }}\n\n[rerun]\nsave = \"{}\"\n",
        &steady[..historian],
        rrd.display()
    );
    multicon_tests::run_recorded(
        &config,
        dir.path(),
        multicon::wiring::ClockKind::Simulated,
        Duration::from_secs(1000),
    );
    verify(&rrd);
    let d = dump(&rrd);
    let logged = rows(&d, "/main/kfp_r120/gf");
    let times: Vec<f64> = logged.iter().map(|r| r["time"].as_f64().unwrap()).collect();
    assert_eq!(times, [0.0, 500.0], "at the start and at the change only (the steady filter is constant)");
    for row in logged {
        let (num, den) = (numbers(&row["num"]), numbers(&row["den"]));
        let g1 = num.iter().sum::<f64>() / den.iter().sum::<f64>();
        assert!((g1 - 1.0).abs() < 1e-9, "G_f(1) = {g1}");
    }
    let pz = rows(&d, "/main/kfp_r120/gf/pole_zero");
    let largest: Vec<f64> = pz
        .iter()
        .map(|r| {
            let (re, im) = (numbers(&r["poles_re"]), numbers(&r["poles_im"]));
            re.iter().zip(&im).map(|(a, b)| a.hypot(*b)).fold(0.0, f64::max)
        })
        .collect();
    assert!(largest[0] < largest[1] && largest[1] < 1.0, "{largest:?}");
    assert!((largest[0] - 0.7797f64.hypot(0.1678)).abs() < 1e-3 && (largest[1] - 0.9052f64.hypot(0.0578)).abs() < 1e-3);
    let worst: serde_json::Value = serde_json::from_str(&multicon_tests::rrd_tool(&[
        "python-control",
        rrd.to_str().unwrap(),
        "/main/kfp_r120/gf",
    ]))
    .unwrap();
    assert_eq!(worst["compared"], 2);
    for what in ["magnitude", "phase"] {
        assert!(worst[what].as_f64().unwrap() < 1e-9, "{what} differs from python-control by {}", worst[what]);
    }
}

// Figs. 4.1a and 4.1b: the T-filter predictor's G_f = F/T is low pass only for a T slower than A,
// and a second-order T with beta = 0.99 amplifies low frequencies (numpy's values).
#[test]
fn fig4_1_the_t_filter_s_residual_filter_is_low_pass_only_for_a_t_slower_than_a() {
    multicon_tests::assert_figure_reproduces("fig4_1");
}

// Figs. 4.7 and 4.8: the poles of G_f as R2/R1 varies, against the stable spectral factor of
// R1 + R2 |AΔ|² (numpy); the same for d^ = 1 and 6, inside the unit circle at every ratio.
#[test]
fn fig4_7_the_residual_filter_s_poles_are_the_spectral_factor_s_roots_whatever_the_model_delay() {
    multicon_tests::assert_figure_reproduces("fig4_7");
}

// Figs. 4.9 and 4.10: a larger R2/R1 attenuates G_f's high frequencies more; G_f(1) = 1; the
// T-filter's F/T overlaid matches the large ratio's at high frequency.
#[test]
fn fig4_9_a_larger_r2_r1_attenuates_the_residual_filter_s_high_frequencies() {
    multicon_tests::assert_figure_reproduces("fig4_9");
}
