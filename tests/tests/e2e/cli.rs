//! The `multicon` command as a user runs it: the default job, check, plugins, exit codes, and a
//! real-time run stopped by SIGTERM that leaves a complete historian file.

use multicon_tests::{Csv, multicon_bin};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn multicon(dir: &Path, args: &[&str]) -> Output {
    Command::new(multicon_bin()).args(args).current_dir(dir).env_remove("RUST_LOG").output().expect("run multicon")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn the_default_job_runs_the_adaptive_mapc_loop_and_says_how_it_went() {
    let dir = tempfile::tempdir().unwrap();
    let out = multicon(dir.path(), &["run"]);
    assert!(out.status.success(), "{}\n{}", text(&out.stdout), text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(stdout.contains("run 'default': ran to t = 2392 s"), "{stdout}");
    assert!(text(&out.stderr).contains("(5 instance(s)"), "rls, kfp and mapc with the plant and the setpoint");
    let csv = Csv::read(&dir.path().join("multicon-default.csv"));
    assert_eq!(csv.rows.len(), 300);
    let (sp, y, valve) = (csv.column("sp"), csv.column("y"), csv.column("valve"));
    // Every setpoint step is tracked without offset. Over the last 10 samples before the next
    // change, the mean error of the steps after the estimator has learnt (from the second on) is
    // within the noise's reach: the mean of 10 samples of 0.02 degC noise has a standard
    // deviation of 0.006, and 0.03 is 5 of them. The first step, taken with the config's rough
    // model, is within 5 % of its 2 degC (measured -0.043: the predictor's integrating
    // disturbance is still taking up the model's error at R2/R1 = 3000).
    let mean_error = |end: usize| (end - 10..end).map(|k| y[k] - sp[k]).sum::<f64>() / 10.0;
    assert!(mean_error(120).abs() < 0.1, "the first step: {}", mean_error(120));
    for end in [210, 300] {
        assert!(mean_error(end).abs() < 0.03, "before sample {end}: mean error {}", mean_error(end));
    }
    assert!(sp.iter().any(|&s| s == 37.0) && sp[299] == 36.0, "the schedule: 35, 37, 35, 36 degC");
    // At steady state the valve is the operating point plus (sp - 35) / 0.76 %.
    assert!((valve[299] - (50.0 + 1.0 / 0.76)).abs() < 0.2, "valve = {}", valve[299]);
    // The summary: tracking, the predictor's error, and the estimate against the heater's.
    let summary = &stdout[stdout.find("summary:").expect("a summary")..];
    for label in ["setpoint tracking", "prediction error", "estimated gain", "the heater's gain"] {
        assert!(summary.contains(label), "{summary}");
    }
    let estimated = summary.lines().find(|l| l.contains("estimated gain")).unwrap();
    let last: f64 = estimated.split("-> ").last().unwrap().split(' ').next().unwrap().parse().unwrap();
    // From the config's 1.0 degC/% to the heater's 0.76 (the estimate of an adaptive loop
    // excited only by setpoint steps: within 2 %).
    assert!(estimated.contains("rls.model (DC gain): 1.0000 ->"), "{estimated}");
    assert!((last - 0.76).abs() < 0.015, "{estimated}");
}

#[test]
fn csv_and_until_override_the_config() {
    let dir = tempfile::tempdir().unwrap();
    let out = multicon(dir.path(), &["run", "--until", "80s", "--csv", "sub/out.csv"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let csv = Csv::read(&dir.path().join("sub/out.csv"));
    assert_eq!(csv.rows.len(), 10, "80 s at 8 s per tick");
    assert!(!dir.path().join("multicon-default.csv").exists());
}

const BAD: &str = "[[instance]]\nname = \"p\"\nplugin = \"nope\"\n\n[[loop]]\nname = \"l\"\nperiod = 1\ntasks = [\"p\"]\n\n[[historian]]\nfile = \"never.csv\"\nloop = \"l\"\n";

#[test]
fn an_invalid_config_is_refused_with_its_place_and_nothing_starts() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("bad.toml"), BAD).unwrap();
    for cmd in ["check", "run"] {
        let out = multicon(dir.path(), &[cmd, "bad.toml"]);
        assert_eq!(out.status.code(), Some(2), "{cmd}");
        let stderr = text(&out.stderr);
        assert!(stderr.contains("bad.toml:3:10: unknown plugin 'nope'"), "{cmd}: {stderr}");
    }
    assert!(!dir.path().join("never.csv").exists(), "a refused config must not start a historian");
    let out = multicon(dir.path(), &["check", "missing.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("missing.toml: cannot read"), "{}", text(&out.stderr));
}

#[test]
fn check_accepts_the_shipped_configs() {
    let root = multicon_tests::workspace_root();
    for entry in std::fs::read_dir(root.join("configs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let out = multicon(&root, &["check", path.to_str().unwrap()]);
            assert!(out.status.success(), "{}: {}", path.display(), text(&out.stderr));
            assert!(text(&out.stdout).contains(": ok ("));
        }
    }
}

#[test]
fn a_simulated_run_without_an_end_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = "[[instance]]\nname = \"s\"\nplugin = \"signal\"\n[[loop]]\nname = \"l\"\nperiod = 1\ntasks = [\"s\"]\n";
    std::fs::write(dir.path().join("c.toml"), cfg).unwrap();
    let out = multicon(dir.path(), &["run", "c.toml", "--sim"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("needs an end"), "{}", text(&out.stderr));
}

#[test]
fn plugins_lists_and_describes() {
    let dir = tempfile::tempdir().unwrap();
    let out = multicon(dir.path(), &["plugins"]);
    assert!(out.status.success());
    let listing = text(&out.stdout);
    for name in ["tf ", "signal ", "sum "] {
        assert!(listing.lines().any(|l| l.starts_with(name)), "{name} missing:\n{listing}");
    }
    let out = multicon(dir.path(), &["plugins", "tf"]);
    assert!(out.status.success());
    let tf = text(&out.stdout);
    assert!(tf.contains("transfer function[n/n]"), "{tf}");
    assert!(tf.lines().any(|l| l.starts_with("delay") && l.contains("param*") && l.contains("samples")), "{tf}");
    let out = multicon(dir.path(), &["plugins", "nope"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("unknown plugin 'nope'"));
}

#[test]
fn a_faulted_run_exits_3_and_names_the_instance() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = "[[instance]]\nname = \"bad\"\nplugin = \"probe\"\nparams = { fault = 1, fault_at = 2 }\n\
               [[loop]]\nname = \"l\"\nperiod = 1\ntasks = [\"bad\"]\n";
    std::fs::write(dir.path().join("c.toml"), cfg).unwrap();
    let out = multicon(dir.path(), &["run", "c.toml", "--sim", "--until", "5s"]);
    assert_eq!(out.status.code(), Some(3), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("instance 'bad' (loop 'l') failed at t = 2 s"), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("fault: bad: probe error at tick 2"), "{}", text(&out.stdout));
}

#[test]
fn a_scheduled_change_the_plugin_refuses_is_reported_and_exits_3() {
    let dir = tempfile::tempdir().unwrap();
    // The sum plugin refuses lo > hi; the run goes on with the old limits.
    let cfg = "[[instance]]\nname = \"s\"\nplugin = \"sum\"\nalias = { y = \"out\" }\n\
               [[loop]]\nname = \"l\"\nperiod = 1\ntasks = [\"s\"]\n\
               [[schedule]]\nat = 3\nset = { \"s.lo\" = 5.0, \"s.hi\" = 1.0 }\n";
    std::fs::write(dir.path().join("c.toml"), cfg).unwrap();
    let out = multicon(dir.path(), &["run", "c.toml", "--sim", "--until", "5s"]);
    assert_eq!(out.status.code(), Some(3), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(stdout.contains("schedule refused: c.toml:10 at t = 3 s: s.lo: limits must satisfy lo <= hi"), "{stdout}");
    assert!(stdout.contains("ticks") && stdout.contains("     5 "), "the run went on to the end: {stdout}");
}

#[test]
fn a_real_time_run_takes_the_scheduling_it_asks_for_or_says_why_not() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = "[run]\nclock = \"realtime\"\npriority = 20\ncpu_dma_latency_us = 0\nlock_memory = true\n\
               [[instance]]\nname = \"s\"\nplugin = \"signal\"\nalias = { y = \"r\" }\n\
               [[loop]]\nname = \"l\"\nperiod = \"10ms\"\ntasks = [\"s\"]\n";
    std::fs::write(dir.path().join("c.toml"), cfg).unwrap();
    let out = multicon(dir.path(), &["run", "c.toml", "--until", "200ms"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    // As root (CI here) both are granted; elsewhere the refusal names the setting and the reason.
    assert!(
        stdout.contains("control thread: SCHED_FIFO priority 20")
            || stderr.contains("cannot run the control thread at SCHED_FIFO priority 20 (run.priority)"),
        "{stdout}\n{stderr}"
    );
    assert!(
        stdout.contains("CPU wake-up latency held at 0 µs") || stderr.contains("(run.cpu_dma_latency_us)"),
        "{stdout}\n{stderr}"
    );
}

#[test]
fn sigterm_stops_a_real_time_run_and_leaves_a_complete_history() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = "[[instance]]\nname = \"s\"\nplugin = \"signal\"\nparams = { ramp_rate = 1.0 }\nalias = { y = \"r\" }\n\
               [[loop]]\nname = \"l\"\nperiod = \"20ms\"\ntasks = [\"s\"]\n\
               [[historian]]\nfile = \"rt.csv\"\nloop = \"l\"\nvariables = [\"r\"]\n";
    std::fs::write(dir.path().join("c.toml"), cfg).unwrap();
    let child = Command::new(multicon_bin())
        .args(["run", "c.toml", "--realtime"])
        .current_dir(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let csv = dir.path().join("rt.csv");
    let start = Instant::now();
    while std::fs::read_to_string(&csv).map(|t| t.lines().count()).unwrap_or(0) < 15 {
        assert!(start.elapsed() < Duration::from_secs(20), "the real-time run wrote no rows");
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("stopped by signal"), "{}", text(&out.stdout));
    let content = std::fs::read_to_string(&csv).unwrap();
    assert!(content.ends_with('\n'), "the last row is complete");
    let history = Csv::parse(&content);
    assert!(history.rows.len() >= 14);
    let reported = text(&out.stdout);
    assert!(reported.contains(&format!("rt.csv ({} rows)", history.rows.len())), "{reported}");
    // Rows are consecutive ticks on the 20 ms grid, with the ramp's value at each.
    for (k, row) in history.rows.iter().enumerate() {
        assert_eq!(row.len(), 2);
        assert!((row[0] - k as f64 * 0.02).abs() < 1e-12, "row {k}: t = {}", row[0]);
        assert!((row[1] - row[0]).abs() < 1e-12, "row {k}: ramp {} at t {}", row[1], row[0]);
    }
}

#[test]
fn overruns_in_real_time_are_counted_reported_and_recorded() {
    let dir = tempfile::tempdir().unwrap();
    // Every 3rd-ish tick is late: each step takes 15 ms of a 10 ms period.
    let cfg = "[[instance]]\nname = \"slow\"\nplugin = \"probe\"\nparams = { work_ms = 15.0 }\n\
               [[loop]]\nname = \"l\"\nperiod = \"10ms\"\ntasks = [\"slow\"]\n\
               [[historian]]\nfile = \"o.csv\"\nloop = \"l\"\nvariables = [\"l.overruns\", \"slow.steps\"]\n";
    std::fs::write(dir.path().join("c.toml"), cfg).unwrap();
    let out = multicon(dir.path(), &["run", "c.toml", "--realtime", "--until", "300ms"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let csv = Csv::read(&dir.path().join("o.csv"));
    let (t, overruns) = (csv.column("t"), csv.column("l.overruns"));
    // At most 300 ms / 15 ms = 20 ticks ran, so about 10 of the 30 deadlines were missed.
    assert!(csv.rows.len() <= 21 && csv.rows.len() >= 5, "{} rows", csv.rows.len());
    let last = *overruns.last().unwrap();
    assert!(last >= csv.rows.len() as f64 / 2.0, "{last} overruns in {} ticks", csv.rows.len());
    assert!(overruns.windows(2).all(|w| w[1] >= w[0]), "the count never goes down");
    // Missed ticks are skipped, not run late in a burst: the recorded times stay on the grid and
    // jump over the missed ones.
    assert!(t.windows(2).any(|w| w[1] - w[0] > 0.015), "{t:?}");
    for v in &t {
        assert!(((v / 0.01).round() * 0.01 - v).abs() < 1e-9, "t = {v} is off the 10 ms grid");
    }
    let stdout = text(&out.stdout);
    let line = stdout.lines().find(|l| l.starts_with("l ")).unwrap_or_else(|| panic!("{stdout}"));
    let reported: u64 = line.split_whitespace().nth(3).unwrap().parse().unwrap();
    assert_eq!(reported as f64, last, "the summary reports the same count: {line}");
    assert!(text(&out.stderr).contains("late: skipping"), "missed ticks are logged");
}
