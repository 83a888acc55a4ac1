//! `multicon analyze`: the open loop built from plugins' transfer-function outputs read through
//! the pool, and its margins, against the same loop built directly from the coefficients.

use multicon_control::{DiscreteTf, stability_margins};
use multicon_tests::multicon_bin;
use std::process::Command;

const CONFIG: &str = r#"
[[instance]]
name = "plant"
plugin = "tf"
params = { num = [0.0, 0.082], den = [1.0, -0.892], delay = 1 }
alias = { u = { var = "u", delay = 1 }, model = "plant_model" }

[[instance]]
name = "pi"
plugin = "tf"
params = { num = [1.2, -1.05], den = [1.0, -1.0] }
alias = { u = "plant.y", y = "u", model = "pi_model" }

[[loop]]
name = "main"
period = "8s"
tasks = ["plant", "pi"]
"#;

/// The number after `label` on the report line that starts with it.
fn value(report: &str, label: &str) -> f64 {
    let line = report.lines().find(|l| l.starts_with(label)).unwrap_or_else(|| panic!("no '{label}' in:\n{report}"));
    line[label.len()..].split_whitespace().next().unwrap().parse().unwrap()
}

fn number_after(report: &str, label: &str, word: &str) -> f64 {
    let line = report.lines().find(|l| l.starts_with(label)).unwrap();
    let rest = &line[line.find(word).unwrap() + word.len()..];
    rest.split_whitespace().next().unwrap().parse().unwrap()
}

#[test]
fn margins_of_a_wired_loop_match_the_loop_built_directly() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("loop.toml"), CONFIG).unwrap();
    let out = Command::new(multicon_bin())
        .args(["analyze", "loop.toml", "--open-loop", "plant_model,pi_model", "--bode", "5"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "{report}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(report.contains("sample time 8 s, delay 2 samples"), "{report}");

    // Plant z^-1 · 0.082 z^-1 / (1 - 0.892 z^-1) (delay 1 + the numerator's own lag), PI
    // (1.2 - 1.05 z^-1) / (1 - z^-1).
    let plant = DiscreteTf::new(&[0.0, 0.082], &[1.0, -0.892], 1, 8.0).unwrap();
    let pi = DiscreteTf::new(&[1.2, -1.05], &[1.0, -1.0], 0, 8.0).unwrap();
    let direct = stability_margins(&plant.series(&pi).unwrap()).unwrap();
    let gm = direct.gain.expect("a phase crossover");
    let pm = direct.phase.expect("a gain crossover");
    // The report prints 6 (gain) and 4 (phase, delay) decimals.
    assert!((value(&report, "gain margin") - gm.gain_margin).abs() < 1e-6, "{report}\n{gm:?}");
    assert!((number_after(&report, "gain margin", "at") - gm.omega).abs() < 1e-6, "{report}");
    assert!((value(&report, "phase margin") - pm.phase_margin_deg).abs() < 1e-4, "{report}\n{pm:?}");
    assert!((number_after(&report, "phase margin", "at") - pm.omega).abs() < 1e-6, "{report}");
    assert!((value(&report, "delay margin") - pm.delay_margin_s).abs() < 1e-4, "{report}");
    // A sane loop: stable with positive margins.
    assert!(gm.gain_margin > 1.0 && pm.phase_margin_deg > 0.0);
    // Bode table: 5 rows ending at Nyquist (pi / 8 s).
    let rows: Vec<&str> = report.lines().skip_while(|l| !l.contains("omega (rad/s)")).skip(1).collect();
    assert_eq!(rows.len(), 5, "{report}");
    let last_omega: f64 = rows[4].split_whitespace().next().unwrap().parse().unwrap();
    assert!((last_omega - std::f64::consts::PI / 8.0).abs() < 1e-6);
}

#[test]
fn a_variable_that_is_not_a_transfer_function_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("loop.toml"), CONFIG).unwrap();
    let out = Command::new(multicon_bin())
        .args(["analyze", "loop.toml", "--open-loop", "plant_model,u"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("'u' is a scalar, not a transfer function"));
}

/// The numbers of the report's indented lines under `heading`, after each of `words`.
fn crossover_rows(report: &str, heading: &str, words: &[&str]) -> Vec<Vec<f64>> {
    let after = |line: &str, word: &str| -> f64 {
        let rest = &line[line.find(word).unwrap_or_else(|| panic!("no '{word}' in {line}")) + word.len()..];
        rest.split_whitespace().next().unwrap().trim_end_matches(':').parse().unwrap()
    };
    let lines = report.lines().skip_while(|l| !l.starts_with(heading)).skip(1);
    lines.take_while(|l| l.starts_with("  ")).map(|l| words.iter().map(|w| after(l, w)).collect()).collect()
}

#[test]
fn analyze_of_fig2_1_gives_every_crossover_of_the_independent_computation() {
    // configs/fig2_1.toml at its start: the PID's model and the CSTH's thermocouple-2 model
    // (0.76 degC/%, 70 s, 46 s: 4 samples and 6 s at T = 10 s). Reference: LOOP_MARGINS
    // "fig2_1_tc2" of sdk/control/tests/reference/make_reference.py (the plant discretized by
    // an augmented state space, L evaluated directly, crossings refined by Brent's method).
    let config = multicon_tests::workspace_root().join("configs/fig2_1.toml");
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(multicon_bin())
        .args(["analyze", config.to_str().unwrap(), "--open-loop", "plant_model,pid.model"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "{report}\n{}", String::from_utf8_lossy(&out.stderr));
    eprintln!("{report}");
    let case = crate::reference::LOOP_MARGINS.iter().find(|c| c.name == "fig2_1_tc2").unwrap();
    // The report prints frequencies and gain margins to 6 decimals, phase and delay to 4.
    let gain = crossover_rows(&report, "gain crossovers", &["at", "phase margin", "delay margin"]);
    assert_eq!(gain.len(), case.wgc.len(), "{report}");
    for (i, row) in gain.iter().enumerate() {
        assert!((row[0] - case.wgc[i]).abs() < 1e-6, "wgc {i}: {row:?}");
        assert!((row[1] - case.pm[i]).abs() < 1e-4, "pm {i}: {row:?} vs {}", case.pm[i]);
        assert!((row[2] - case.dm[i]).abs() < 1e-4, "dm {i}: {row:?} vs {}", case.dm[i]);
    }
    // Phase crossovers below Nyquist (the reference leaves out one exactly at Nyquist).
    let nyquist = std::f64::consts::PI / case.ts;
    let phase: Vec<Vec<f64>> = crossover_rows(&report, "phase crossovers", &["at", "gain margin"])
        .into_iter()
        .filter(|r| r[0] < nyquist * (1.0 - 1e-6))
        .collect();
    assert_eq!(phase.len(), case.wpc.len(), "{report}");
    for (i, row) in phase.iter().enumerate() {
        assert!((row[0] - case.wpc[i]).abs() < 1e-6, "wpc {i}: {row:?}");
        assert!((row[1] - case.gm[i]).abs() < 1e-6, "gm {i}: {row:?} vs {}", case.gm[i]);
    }
    let min_dm =
        case.pm.iter().zip(case.dm).filter(|(pm, _)| **pm >= 0.0).map(|(_, dm)| *dm).fold(f64::INFINITY, f64::min);
    assert!((value(&report, "minimum delay margin") - min_dm).abs() < 1e-4, "{report}");
    // The thesis's "about 35 degrees" for a quarter-decay tuning (section 2.6).
    assert!((value(&report, "phase margin") - 34.5).abs() < 0.1);
}
