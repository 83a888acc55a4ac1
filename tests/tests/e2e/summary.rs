//! `[[summary]]`: the statistics a run's report gives, recomputed from the same run's historian,
//! and the config mistakes it refuses at their place.

use multicon::summary::Stats;
use multicon_tests::{Csv, build, run_sim};

/// The default job's PI loop with a historian of everything the summaries read.
const LOOP: &str = r#"
[[instance]]
name = "setpoint"
plugin = "signal"
params = { step_times = [40.0, 200.0], step_values = [2.0, 1.0] }
alias = { y = "sp" }

[[instance]]
name = "plant"
plugin = "tf"
params = { num = [0.0, 0.0820777], den = [1.0, -0.8920031] }
alias = { u = { var = "u", delay = 1 }, y = "y" }

[[instance]]
name = "error"
plugin = "sum"
alias = { a = "sp", b = "y", y = "e" }

[[instance]]
name = "pi"
plugin = "tf"
params = { num = [4.2788571, -3.84], den = [1.0, -1.0] }
alias = { u = "e", y = "u" }

[[loop]]
name = "main"
period = "8s"
tasks = ["setpoint", "plant", "error", "pi"]

[[historian]]
file = "run.csv"
loop = "main"
variables = ["sp", "y", "u", "plant.model"]
"#;

#[test]
fn the_statistics_are_those_of_the_recorded_signals() {
    let summaries = r#"
[[summary]]
label = "tracking"
difference = ["y", "sp"]
from = "104s"

[[summary]]
label = "lagged"
difference = ["y", "sp"]
lag = 3

[[summary]]
label = "output"
value = "u"
from = "400s"

[[summary]]
label = "plant gain"
value = "plant.model"

[[summary]]
label = "output itself"
signal = "u"
from = "400s"
"#;
    let dir = tempfile::tempdir().unwrap();
    let config = format!("{LOOP}{summaries}").replace("run.csv", &dir.path().join("run.csv").display().to_string());
    let report = run_sim(&config, dir.path(), std::time::Duration::from_secs(800));
    let csv = Csv::read(&dir.path().join("run.csv"));
    let (t, y, sp, u) = (csv.column("t"), csv.column("y"), csv.column("sp"), csv.column("u"));
    let n = t.len();
    assert_eq!(report.summary.len(), 5);

    // a − b from t = 104 s (tick 13) on.
    let e: Vec<f64> = (13..n).map(|k| y[k] - sp[k]).collect();
    let rms = (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
    let mean = e.iter().map(|x| x.abs()).sum::<f64>() / e.len() as f64;
    let max = e.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let Stats::Difference { samples, rms: r, mean_abs, max_abs, last } = report.summary[0].stats else {
        panic!("{:?}", report.summary[0])
    };
    assert_eq!(samples as usize, n - 13);
    // Sums of ~100 terms of order 1 in another order: 1e-12.
    assert!((r - rms).abs() < 1e-12 && (mean_abs - mean).abs() < 1e-12 && max_abs == max, "{:?}", report.summary[0]);
    assert_eq!(last, y[n - 1] - sp[n - 1]);
    assert!(rms > 0.05, "the steps show in the error: {rms}");
    assert_eq!(report.summary[0].to_string().split(':').next(), Some("tracking"));

    // y(t) − sp(t − 3 ticks), over the whole run: the first lag ticks have no partner.
    let Stats::Difference { samples, last, .. } = report.summary[1].stats else { panic!() };
    assert_eq!(samples as usize, n - 3);
    assert_eq!(last, y[n - 1] - sp[n - 4]);
    assert!(report.summary[1].what.contains("sp(t-3)"), "{}", report.summary[1].what);

    // A value: first, at 400 s (tick 50), last, and the range after 400 s.
    let Stats::Value { first, at_from, last, spread } = &report.summary[2].stats else { panic!() };
    assert_eq!((first[0], at_from[0], last[0]), (u[0], u[50], u[n - 1]));
    let after = &u[50..];
    let range =
        after.iter().copied().fold(f64::NEG_INFINITY, f64::max) - after.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(*spread, range);

    // A transfer function: its DC gain, 0.082086 / (1 − 0.8920031) = 0.76.
    let Stats::Value { last, .. } = &report.summary[3].stats else { panic!() };
    assert!((last[0] - 0.0820777 / (1.0 - 0.8920031)).abs() < 1e-12, "{last:?}");
    assert!(report.summary[3].what.contains("DC gain"));

    // A signal: a difference with nothing subtracted.
    let Stats::Difference { samples, rms, last, .. } = report.summary[4].stats else { panic!() };
    let tail = &u[50..];
    assert_eq!((samples as usize, last), (tail.len(), u[n - 1]));
    assert!((rms - (tail.iter().map(|x| x * x).sum::<f64>() / tail.len() as f64).sqrt()).abs() < 1e-12);
}

/// Build `LOOP` plus `summary` and expect one error containing `needle` on the `#!` line.
fn refused(summary: &str, needle: &str) {
    let config = format!("{LOOP}{summary}");
    let line = config.lines().position(|l| l.contains("#!")).expect("a #! marker") + 1;
    let dir = tempfile::tempdir().unwrap();
    let errors = build(&config.replace("run.csv", &dir.path().join("r.csv").display().to_string()), dir.path())
        .err()
        .unwrap_or_else(|| panic!("accepted:\n{summary}"));
    assert_eq!(errors.0.len(), 1, "{errors}");
    assert!(errors.0[0].message.contains(needle), "{}", errors.0[0]);
    assert_eq!(errors.0[0].line, line, "{}", errors.0[0]);
}

#[test]
fn mistakes_in_a_summary_are_refused_at_their_place() {
    refused("[[summary]]\nlabel = \"x\"\nvalue = \"nope\" #!\n", "unknown variable 'nope'");
    refused("[[summary]]\nlabel = \"x\" #!\n", "one of difference = [a, b], signal");
    refused("[[summary]]\nlabel = \"x\" #!\nvalue = \"y\"\nsignal = \"y\"\n", "one of difference");
    refused("[[summary]]\nlabel = \"x\"\nsignal = \"plant.model\" #!\n", "of scalars");
    refused("[[summary]]\nlabel = \"x\"\ndifference = [\"y\"] #!\n", "two variables");
    refused("[[summary]]\nlabel = \"x\"\ndifference = [\"y\", \"plant.model\"] #!\n", "is of scalars");
    refused("[[summary]]\nlabel = \"x\"\ndifference = [\"y\", \"sp\"]\nlag = -1 #!\n", "lag is 0 to 10000");
    refused("[[summary]]\nlabel = \"x\"\nvalue = \"y\"\nlag = 2 #!\n", "lag applies to a difference only");
    refused("[[summary]]\nlabel = \"x\"\nvalue = \"y\"\nloop = \"other\" #!\n", "unknown loop 'other'");
    refused("[[summary]]\nlabel = \"x\"\nvalue = \"y\"\nfrom = \"soon\" #!\n", "summary.from");
}
