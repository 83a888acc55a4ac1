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
    assert!(sp.contains(&37.0) && sp[299] == 36.0, "the schedule: 35, 37, 35, 36 degC");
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
fn a_run_summary_ends_with_the_command_that_opens_it_in_rerun() {
    let dir = tempfile::tempdir().unwrap();
    let last_line = |out: &Output| text(&out.stdout).lines().last().unwrap_or_default().to_string();
    // Not recorded: the same run again, streamed to a viewer.
    let out = multicon(dir.path(), &["run", "--until", "80s"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let bin = multicon_bin();
    assert_eq!(last_line(&out), format!("watch it in Rerun: {} run --until 80s --spawn-viewer", bin.display()));
    // Saved: the viewer on the file, quoted for the shell when it needs it.
    let out = multicon(dir.path(), &["run", "--until", "16s", "--rrd", "my run.rrd"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(last_line(&out), "open it in Rerun: rerun 'my run.rrd'");
    assert!(dir.path().join("my run.rrd").is_file());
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

/// The CPUs a thread of a running process may use, as /proc lists them ("1", "0-1").
fn cpus_allowed(pid: u32, tid: u32) -> Option<String> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/status")).ok()?;
    status.lines().find_map(|l| l.strip_prefix("Cpus_allowed_list:")).map(|v| v.trim().to_string())
}

#[test]
fn a_real_time_run_pins_its_control_thread_to_the_cpu_it_asks_for_and_no_other_thread() {
    let dir = tempfile::tempdir().unwrap();
    let allowed = multicon::ffi::realtime::allowed_cpus().unwrap();
    let cpu = *allowed.last().unwrap();
    let cfg = format!(
        "[run]\nclock = \"realtime\"\ncpu = {cpu}\n\
         [[instance]]\nname = \"s\"\nplugin = \"signal\"\nalias = {{ y = \"r\" }}\n\
         [[loop]]\nname = \"l\"\nperiod = \"10ms\"\ntasks = [\"s\"]\n\
         [[historian]]\nfile = \"pin.csv\"\nloop = \"l\"\nvariables = [\"r\"]\n"
    );
    std::fs::write(dir.path().join("c.toml"), cfg).unwrap();
    let child = Command::new(multicon_bin())
        .args(["run", "c.toml", "--until", "60s"])
        .current_dir(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    // The run's control thread is the main thread (tid = pid): it runs on the one CPU once the
    // run starts, and threads started before it keep the process's CPUs.
    let (started, want) = (Instant::now(), cpu.to_string());
    let mut seen = cpus_allowed(pid, pid);
    while seen.as_deref() != Some(want.as_str()) && started.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(20));
        seen = cpus_allowed(pid, pid);
    }
    let others: Vec<(u32, Option<String>)> = std::fs::read_dir(format!("/proc/{pid}/task"))
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|&tid| tid != pid)
        .map(|tid| (tid, cpus_allowed(pid, tid)))
        .collect();
    // End the run as an operator would, and read its summary.
    Command::new("kill").args(["-TERM", &pid.to_string()]).status().unwrap();
    let out = child.wait_with_output().unwrap();
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert_eq!(seen.as_deref(), Some(want.as_str()), "the control thread's CPUs\n{stdout}\n{stderr}");
    assert!(stdout.contains(&format!("control thread: pinned to CPU {cpu}")), "{stdout}");
    let ours = cpus_allowed(std::process::id(), std::process::id()).unwrap();
    assert!(others.iter().all(|(_, c)| c.as_deref() == Some(ours.as_str())), "{others:?}, the process's: {ours}");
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
    // One row per tick that ran, on the 20 ms grid, with the ramp's value at each. A busy machine
    // may make a tick start a period late: then the ticks it missed are skipped (no row) and
    // counted as overruns, which the summary reports.
    let mut last_tick = -1.0;
    for (k, row) in history.rows.iter().enumerate() {
        assert_eq!(row.len(), 2);
        let tick = row[0] / 0.02;
        assert!((tick - tick.round()).abs() < 1e-9 && tick.round() > last_tick, "row {k}: t = {}", row[0]);
        assert!((row[1] - row[0]).abs() < 1e-12, "row {k}: ramp {} at t {}", row[1], row[0]);
        last_tick = tick.round();
    }
    let skipped = last_tick as usize + 1 - history.rows.len();
    let line = reported.lines().find(|l| l.starts_with("l ")).unwrap_or_else(|| panic!("{reported}"));
    let overruns: usize = line.split_whitespace().nth(3).unwrap().parse().unwrap();
    assert!(overruns >= skipped, "{skipped} ticks skipped but {overruns} overruns reported: {line}");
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
    // However busy the machine: at most 300 ms / 15 ms = 20 ticks ran, each on the 10 ms grid.
    assert!(!csv.rows.is_empty() && csv.rows.len() <= 21, "{} rows", csv.rows.len());
    let ticks: Vec<f64> = t.iter().map(|v| v / 0.01).collect();
    assert!(t.iter().all(|&v| v < 0.3), "no tick at or after the end, skips included: {t:?}");
    for k in &ticks {
        assert!((k - k.round()).abs() < 1e-9, "t = {} is off the 10 ms grid", k * 0.01);
    }
    assert!(overruns.windows(2).all(|w| w[1] >= w[0]), "the count never goes down");
    // Every tick ran longer than its period (an overrun each), and every deadline without a
    // tick was skipped (an overrun each): at the last row, deadlines 0..=k were all overruns.
    let last = *overruns.last().unwrap();
    assert_eq!(last, ticks.last().unwrap().round() + 1.0, "{last} overruns up to tick {:?}", ticks.last());
    // Missed ticks are skipped, not run late in a burst: from the third tick on (15 ms of work
    // in 10 ms periods makes the lateness pass a period by then), the times jump over them.
    if ticks.len() >= 3 {
        assert!(ticks.windows(2).any(|w| w[1] - w[0] > 1.5), "{t:?}");
    }
    let stdout = text(&out.stdout);
    let line = stdout.lines().find(|l| l.starts_with("l ")).unwrap_or_else(|| panic!("{stdout}"));
    let reported: u64 = line.split_whitespace().nth(3).unwrap().parse().unwrap();
    // The summary counts the deadlines missed after the last tick too: every one of the run's
    // 30 was either a tick longer than its period or skipped.
    assert_eq!(reported, 30, "the summary counts every deadline of the run: {line}");
    // At most 20 ticks of 15 ms fit in 300 ms: 10 or more of the 30 deadlines were skipped.
    assert!(text(&out.stderr).contains("late: skipping"), "missed ticks are logged");
}

#[test]
fn every_printing_command_ends_quietly_when_its_reader_closes_the_pipe() {
    let dir = tempfile::tempdir().unwrap();
    let default = multicon_tests::workspace_root().join("configs/default.toml");
    let default = default.to_str().unwrap();
    for args in [
        &["plugins"][..],
        &["plugins", "tf"],
        &["check", default],
        &["run", "--until", "80s"],
        &["analyze", default, "--open-loop", "plant.model", "--bode", "5"],
        &["--help"],
    ] {
        let (status, stderr) = multicon_tests::run_into_closed_pipe(dir.path(), args);
        if args == ["--help"] {
            // clap's own help: no panic, and the status of a successful help.
            assert!(!stderr.contains("panicked"), "{stderr}");
            continue;
        }
        multicon_tests::assert_ended_by_closed_pipe(&args.join(" "), status, &stderr);
    }
}

#[test]
fn a_config_that_is_not_utf8_is_refused_at_its_first_bad_byte() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = b"[system]\nname = \"caf".to_vec();
    bytes.extend([0xe9, b'"', b'\n']); // Latin-1 'é'
    std::fs::write(dir.path().join("latin1.toml"), bytes).unwrap();
    let out = multicon(dir.path(), &["check", "latin1.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        text(&out.stderr).trim_end(),
        "error: latin1.toml:2:12: byte 0xe9 is not UTF-8 (a config is UTF-8 text)"
    );
}

/// A PI loop on thermocouple 1's model (the default job before it became adaptive), sampled
/// every 10 µs: nothing in it refuses so fine a period but the run's tick count.
const FAST_PI: &str = r#"[system]
name = "fast"

[run]
clock = "sim"
duration = "1600s"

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
params = { num = [4.28, -3.84], den = [1.0, -1.0] }
alias = { u = "e", y = "u" }

[[loop]]
name = "main"
period = "10us"
tasks = ["plant", "error", "pi"]

[variables]
sp = 1.0

[[historian]]
file = "multicon-default.csv"
loop = "main"
variables = ["sp", "y", "u"]
"#;

#[test]
fn a_simulated_run_of_absurdly_many_ticks_is_refused_before_it_starts() {
    let dir = tempfile::tempdir().unwrap();
    // The PI job's 1600 s at 10 µs: 1.6e8 ticks, which ran for minutes writing a 10 GB CSV.
    let config = FAST_PI.to_string();
    std::fs::write(dir.path().join("fast.toml"), &config).unwrap();
    let line = config.lines().position(|l| l.starts_with("duration =")).unwrap() + 1;
    let refusal = "a simulated run of 1600 s would be 160000000 ticks (loop 'main' every 10 µs: 160000000); a run has \
                   at most 100000000: shorten the run or lengthen the period";
    for command in ["check", "run"] {
        let out = multicon(dir.path(), &[command, "fast.toml"]);
        assert_eq!(out.status.code(), Some(2), "{command}");
        let stderr = text(&out.stderr);
        assert!(stderr.contains(&format!("fast.toml:{line}:12: run.duration: {refusal}")), "{command}: {stderr}");
    }
    assert!(!dir.path().join("multicon-default.csv").exists(), "nothing ran");
    // A shorter run of the same config is a run; a longer --until is refused in its own words.
    let out = multicon(dir.path(), &["run", "fast.toml", "--until", "50ms"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("(5000 rows)"), "{}", text(&out.stdout));
    let out = multicon(dir.path(), &["run", "fast.toml", "--until", "2000s"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("error: a simulated run of 2000 s would be 200000000 ticks"),
        "{}",
        text(&out.stderr)
    );
}
