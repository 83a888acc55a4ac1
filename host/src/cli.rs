//! The `multicon` command: `run`, `check`, `plugins`, and the operator commands to running
//! hosts (`ls`, `get`, `watch`, `set`, `mode`, `pause`, `resume`, `quit`, `snapshot`, `reload`: see
//! `net::operator`),
//! `emulate csth`, a process I/O device on a serial line (see `io::command`), `reproduce`, the
//! thesis's figures and claims as a report (see `reproduce::command`), `study prediction` (see
//! `study::prediction`), the operator's `console` (see `console`), `autotune` on a running host
//! (see `autotune`), and `new plugin`, a new plugin from the templates (see `scaffold::command`).
//!
//! Exit codes: 0 success; 1 a failure while running (I/O, a historian file); 2 an invalid
//! command line or config (nothing was started); 3 the run finished but a task faulted (its
//! loop went to manual) or a plugin refused a `[[schedule]]` entry's change.

use crate::duration::parse_duration;
use crate::engine::{Engine, RunOptions};
use crate::ffi::plugin::{PluginLibrary, PluginRegistry, default_search_path, env_search_path};
use crate::output::say;
use crate::recorder::RerunRecorder;
use crate::report::RunReport;
use crate::settings::rerun::RerunSettings;
use crate::wiring::{self, ClockKind};
use clap::{Args, Parser, Subcommand};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(name = "multicon", version, about = "Multicon: a real-time control executive for ACT plugins")]
pub struct Cli {
    /// More log output (-v debug, -vv trace); RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Only errors in the log.
    #[arg(short, long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a config (the built-in default job when CONFIG is not given).
    Run(RunArgs),
    /// Check a config: load its plugins, create its instances, validate the wiring; run nothing.
    Check {
        config: PathBuf,
        #[command(flatten)]
        path: PluginPathArgs,
    },
    /// Open-loop frequency response and margins of a loop: the product of transfer-function
    /// variables (e.g. plugins' `model` outputs) after the system has run up to --at.
    Analyze {
        config: PathBuf,
        /// Transfer-function variables whose series product is the open loop, e.g.
        /// plant_model,pi_model.
        #[arg(long = "open-loop", value_delimiter = ',', required = true)]
        open_loop: Vec<String>,
        /// Simulated time to run before reading the models (default: one tick of every loop).
        #[arg(long, value_parser = parse_duration)]
        at: Option<Duration>,
        /// Also print the frequency response at this many log-spaced frequencies.
        #[arg(long)]
        bode: Option<usize>,
        #[command(flatten)]
        path: PluginPathArgs,
    },
    /// Zeros of the RAC's augmented process as Q = λΔ/Qd grows (thesis Figs. 3.3, 3.10), and the
    /// smallest λ beyond which they are all stable.
    Locus(LocusArgs),
    /// List the plugins on the plugin path, or show one plugin's ports.
    Plugins {
        name: Option<String>,
        #[command(flatten)]
        path: PluginPathArgs,
    },
    /// Operator commands to running hosts over Zenoh: ls, get, watch, set, mode, pause, resume, quit,
    /// snapshot, reload.
    #[command(flatten)]
    Operator(crate::net::operator::OperatorCommand),
    /// PID auto-tuning on a running host: start an `autotune` instance's experiment, watch it,
    /// confirm (apply) its proposal to a pid, or abort it (docs/autotune.md).
    #[command(subcommand)]
    Autotune(crate::autotune::AutotuneCommand),
    /// The operator's console: a terminal screen of running hosts' loops, instances, values and
    /// trends, where parameters are edited and loops switched (docs/console.md).
    Console(crate::console::ConsoleArgs),
    /// Emulate a process I/O device: a Modbus RTU slave on a serial port or pseudo-terminal
    /// (docs/serial.md).
    #[command(subcommand)]
    Emulate(crate::io::command::EmulateCommand),
    /// Reproduce the thesis's figures: run their scenario configs on simulated time, redraw the
    /// figures, judge the claims, and write a report (HTML and Markdown) with the verdicts.
    Reproduce(crate::reproduce::command::ReproduceArgs),
    /// Create something new from a template: `multicon new plugin NAME [--lang rust|c]`.
    #[command(subcommand)]
    New(crate::scaffold::command::NewCommand),
    /// Run a config several times on simulated time with parameters varied, and tabulate.
    #[command(subcommand)]
    Study(StudyCommand),
    /// The child process of an isolated instance, driven over its standard input and output
    /// by the host that started it (`crate::isolate`); not for people.
    #[command(hide = true)]
    Worker,
}

#[derive(Subcommand, Debug)]
enum StudyCommand {
    /// The MKFP's open-loop prediction error against the model delay and R2/R1 (thesis section
    /// 4.2.4, Fig. 4.6): one run per model delay and ratio, every kfp instance scored.
    Prediction(PredictionArgs),
}

#[derive(Args, Debug)]
struct PredictionArgs {
    config: PathBuf,
    /// Model delays d^ to try: a range 1..12 (inclusive) or a list 1,6,12 (default: as configured).
    #[arg(long, value_parser = parse_delays)]
    delays: Option<Delays>,
    /// R2/R1 ratios to try, R1 = R2/ratio with R2 as configured (default: each predictor's R1).
    #[arg(long, value_delimiter = ',')]
    ratios: Option<Vec<f64>>,
    /// The kfp instance to score (repeat for several; default: every kfp instance).
    #[arg(long = "predictor", value_name = "NAME")]
    predictors: Vec<String>,
    /// The variable to compare the prediction with (default: each predictor's y input, the
    /// measurement), e.g. the noise-free process output.
    #[arg(long, value_name = "VAR")]
    reference: Option<String>,
    /// The process delay d in samples (default: from the plant model, --plant-model).
    #[arg(long, value_name = "SAMPLES")]
    process_delay: Option<usize>,
    /// The plant's model variable, z^-(d+1) B/A, to read d from.
    #[arg(long, value_name = "VAR", default_value = "plant_model")]
    plant_model: String,
    /// Simulated time left out at the start of each run (default: a tenth of the run).
    #[arg(long, value_parser = parse_duration)]
    skip: Option<Duration>,
    /// How long each run lasts (default: the config's run.duration).
    #[arg(long, value_parser = parse_duration)]
    until: Option<Duration>,
    /// Also write the rows as CSV here.
    #[arg(long)]
    csv: Option<PathBuf>,
    #[command(flatten)]
    path: PluginPathArgs,
}

/// Model delays from the command line (one argument, so clap keeps it whole).
#[derive(Debug, Clone)]
struct Delays(Vec<usize>);

/// `1..12` (inclusive) or `1,6,12`.
fn parse_delays(s: &str) -> Result<Delays, String> {
    crate::study::prediction::parse_delays(s).map(Delays)
}

#[derive(Args, Debug)]
struct RunArgs {
    /// The config file (default: the built-in default job, a simulated closed loop).
    config: Option<PathBuf>,
    /// Simulated time: as fast as possible, deterministic.
    #[arg(long, conflicts_with = "realtime")]
    sim: bool,
    /// Real time: absolute deadlines on the monotonic clock.
    #[arg(long)]
    realtime: bool,
    /// How long to run, e.g. 600s, 10m, 100ms (default: the config's run.duration).
    #[arg(long, value_parser = parse_duration)]
    until: Option<Duration>,
    /// Write the historian's CSV here (replaces the first historian's file, or records every
    /// variable of the first loop when the config has no historian).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Stream the run to Rerun and save it in this .rrd file (as `[rerun] save` does).
    #[arg(long, value_name = "PATH")]
    rrd: Option<PathBuf>,
    /// Start a Rerun viewer (`rerun` on PATH) and stream the run to it (as `[rerun] spawn`).
    #[arg(long)]
    spawn_viewer: bool,
    /// Stream the run to a running Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy.
    #[arg(long, value_name = "URL")]
    connect_viewer: Option<String>,
    /// Apply each proposal of autotune instance TUNE to pid instance PID as it is made (one
    /// atomic set of kc, ki, kd); repeatable. Without it, proposals are only logged.
    #[arg(long, value_name = "TUNE=PID")]
    confirm_tuning: Vec<String>,
    /// Write a snapshot of the whole run (every instance's state, the pool, the clock) every
    /// this much run time and when the run ends, e.g. 600s; `--resume` continues from it.
    #[arg(long, value_parser = parse_duration, value_name = "DURATION")]
    snapshot_every: Option<Duration>,
    /// Where snapshots go, periodic and operator's (default: the config's name with
    /// `.snapshot`, in the working directory).
    #[arg(long, value_name = "PATH")]
    snapshot: Option<PathBuf>,
    /// Continue a run of this config from a snapshot: from the snapshot's time on, a simulated
    /// run computes what the uninterrupted run did, and its historians continue their files.
    #[arg(long, value_name = "FILE")]
    resume: Option<PathBuf>,
    #[command(flatten)]
    path: PluginPathArgs,
}

#[derive(Args, Debug)]
struct LocusArgs {
    /// The process's B = b1 + b2 z^-1 + ... (docs/adaptive.md), comma-separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true)]
    num: Vec<f64>,
    /// The process's A = 1 + a1 z^-1 + ..., its leading coefficient included.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true)]
    den: Vec<f64>,
    /// The process's delay in samples beyond the hold: y = z^-(d+1) B/A U.
    #[arg(long, default_value_t = 0)]
    delay: usize,
    /// The RAC's model delay (its `delay` parameter), at most --delay.
    #[arg(long = "model-delay", default_value_t = 0)]
    model_delay: usize,
    /// Qd of Q = λΔ/Qd (inverse-PI forms).
    #[arg(long = "q-den", value_delimiter = ',', allow_hyphen_values = true, default_value = "1")]
    q_den: Vec<f64>,
    /// Pn and Pd of the output weighting P.
    #[arg(long = "p-num", value_delimiter = ',', allow_hyphen_values = true, default_value = "1")]
    p_num: Vec<f64>,
    #[arg(long = "p-den", value_delimiter = ',', allow_hyphen_values = true, default_value = "1")]
    p_den: Vec<f64>,
    /// The range of λ, start:stop:step.
    #[arg(long, default_value = "0:10:0.01", value_parser = crate::locus::parse_grid)]
    lambda: std::vec::Vec<f64>,
    /// Also print every grid point: λ, the largest |zero|, the zeros.
    #[arg(long)]
    table: bool,
    /// Draw the locus into this PNG file (the text in DejaVu Sans, or the font MULTICON_FONT names).
    #[arg(long, value_name = "FILE")]
    png: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct PluginPathArgs {
    /// Also look for plugins here (before MULTICON_PLUGIN_PATH and the default).
    #[arg(long = "plugin-path", value_name = "DIR")]
    dirs: Vec<PathBuf>,
}

pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { ExitCode::from(2) } else { ExitCode::SUCCESS };
        }
    };
    init_logging(cli.verbose, cli.quiet);
    match cli.command {
        Command::Run(args) => run(args),
        Command::Check { config, path } => check(&config, &path),
        Command::Analyze { config, open_loop, at, bode, path } => analyze(&config, &open_loop, at, bode, &path),
        Command::Locus(args) => locus(args),
        Command::Plugins { name, path } => plugins(name.as_deref(), &path),
        Command::Operator(command) => crate::net::operator::run(command),
        Command::Console(args) => crate::console::run(args),
        Command::Autotune(command) => crate::autotune::run(command),
        Command::Emulate(command) => crate::io::command::run(command),
        Command::Reproduce(args) => crate::reproduce::command::run(args),
        Command::Study(StudyCommand::Prediction(args)) => study_prediction(args),
        Command::New(command) => crate::scaffold::command::run(command),
        Command::Worker => crate::isolate::worker::run(),
    }
}

fn init_logging(verbose: u8, quiet: bool) {
    let level = match (quiet, verbose) {
        (true, _) => "error",
        (false, 0) => "info",
        (false, 1) => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        // Zenoh's own lines (sessions, link retries) are noise: the link logs what matters.
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(format!("{level},zenoh=error")));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .try_init();
}

fn run(args: RunArgs) -> ExitCode {
    let mut system = match wiring::load(args.config.as_deref(), &args.path.dirs) {
        Ok(s) => s,
        Err(e) => return fail(2, &e),
    };
    let clock = if args.sim {
        ClockKind::Simulated
    } else if args.realtime {
        ClockKind::RealTime
    } else {
        system.clock.unwrap_or(ClockKind::RealTime)
    };
    if let Some(csv) = &args.csv
        && let Err(e) = crate::historian::check_file(&csv.to_string_lossy())
    {
        return fail(2, &format!("--csv: {e}"));
    }
    let until = args.until.or(system.duration);
    if clock == ClockKind::Simulated {
        let Some(until) = until else {
            return fail(
                2,
                "a simulated run needs an end: give --until (e.g. --until 600s) or run.duration in the config",
            );
        };
        if let Err(e) = system.check_simulated_run(until) {
            return fail(2, &e);
        }
    }
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // A second signal while stopping ends the process at once.
        let _ = signal_hook::flag::register_conditional_shutdown(signal, 130, stop.clone());
        let _ = signal_hook::flag::register(signal, stop.clone());
    }
    let name = system.name.clone();
    let zenoh = system.zenoh.clone();
    let mut serial = crate::io::driver::SerialDriver::new(std::mem::take(&mut system.serial));
    if !serial.is_empty() && clock == ClockKind::Simulated {
        tracing::warn!("serial devices run in real time: on simulated time the loops will not wait for them");
    }
    let rerun = rerun_settings(&args, &system.rerun);
    let summary = format!(
        "{} instance(s), {} loop(s), {} variable(s)",
        system.instance_count(),
        system.loops.len(),
        system.pool.len()
    );
    let snapshot_path = args.snapshot.clone().unwrap_or_else(|| default_snapshot_path(args.config.as_deref()));
    let built = match &args.resume {
        Some(file) => Engine::from_snapshot(system, args.csv.as_deref(), file).map_err(|e| (2, e)),
        None => Engine::new(system, args.csv.as_deref()).map_err(|e| (1, e)),
    };
    let mut engine = match built {
        Ok(e) => e,
        Err((code, e)) => return fail(code, &format!("{e:#}")),
    };
    engine.set_snapshots(crate::engine::SnapshotPolicy { path: snapshot_path, every: args.snapshot_every });
    if rerun.is_enabled() {
        match RerunRecorder::open(&rerun, &name) {
            Ok(recorder) => engine.add_observer(Box::new(recorder)),
            Err(e) => return fail(1, &format!("rerun: {e:#}")),
        }
    }
    let clock_name = if clock == ClockKind::Simulated { "simulated" } else { "real" };
    tracing::info!("running '{name}' ({summary}) on {clock_name} time");
    let started = Instant::now();
    let options = RunOptions { clock, until, stop, progress: true };
    let mut link = match zenoh.as_ref().map(|z| crate::net::link::Link::open(z, &mut engine)).transpose() {
        Ok(link) => link,
        Err(e) => return fail(1, &format!("zenoh: {e}")),
    };
    let mut drivers: Vec<&mut dyn crate::engine::Driver> = Vec::new();
    if let Some(link) = link.as_mut() {
        drivers.push(link);
    }
    if !serial.is_empty() {
        drivers.push(&mut serial);
    }
    let mut confirm = match crate::autotune::ConfirmEach::new(&args.confirm_tuning, &engine) {
        Ok(c) => c,
        Err(e) => return fail(2, &format!("--confirm-tuning: {e}")),
    };
    if !args.confirm_tuning.is_empty() {
        drivers.push(&mut confirm);
    }
    let report = engine.run_with(&options, &mut drivers);
    if let Some(link) = link {
        link.close();
    }
    print_report(&name, &report, clock, started.elapsed());
    if let Some((path, time)) = &report.snapshot {
        let config =
            args.config.as_ref().map_or(String::new(), |c| format!(" {}", shell_word(&c.display().to_string())));
        let file = shell_word(&path.display().to_string());
        say!("snapshot: {} (t = {time} s); continue with: multicon run{config} --resume {file}", path.display());
    }
    if let Some(path) = &rerun.save {
        say!("rerun: {}", path.display());
    }
    if let Some(line) = how_to_view(&rerun, clock) {
        say!("{line}");
    }
    let faulted = report.loops.iter().any(|l| !l.faults.is_empty());
    if faulted || !report.schedule_refused.is_empty() { ExitCode::from(3) } else { ExitCode::SUCCESS }
}

/// Where a run of `config` writes snapshots unless told: its name with `.snapshot`, here.
fn default_snapshot_path(config: Option<&Path>) -> PathBuf {
    let stem =
        config.and_then(|c| c.file_stem()).map_or("multicon-default".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from(format!("{stem}.snapshot"))
}

/// The summary's last line: the one command that opens the run in Rerun. A saved recording
/// opens in the viewer; a run streamed to a viewer is there already (no line); any other is
/// run again with `--spawn-viewer` (on simulated time the same run, bit for bit).
fn how_to_view(rerun: &RerunSettings, clock: ClockKind) -> Option<String> {
    if let Some(path) = &rerun.save {
        return Some(format!("open it in Rerun: rerun {}", shell_word(&path.display().to_string())));
    }
    if rerun.is_enabled() {
        return None;
    }
    let mut command: Vec<String> = std::env::args().map(|a| shell_word(&a)).collect();
    command.push("--spawn-viewer".into());
    let which = if clock == ClockKind::Simulated { "it" } else { "the next run" };
    Some(format!("watch {which} in Rerun: {}", command.join(" ")))
}

/// `word` as one word of a POSIX shell command line: as is when it is made of safe characters,
/// in single quotes otherwise.
fn shell_word(word: &str) -> String {
    let safe = |c: char| c.is_ascii_alphanumeric() || "_-./:=,+@%".contains(c);
    if !word.is_empty() && word.chars().all(safe) { word.into() } else { format!("'{}'", word.replace('\'', "'\\''")) }
}

/// The config's `[rerun]` with the command line's sinks added (`--rrd` replaces `save`).
fn rerun_settings(args: &RunArgs, config: &RerunSettings) -> RerunSettings {
    let mut s = config.clone();
    if let Some(path) = &args.rrd {
        s.save = Some(path.clone());
    }
    s.spawn |= args.spawn_viewer;
    if let Some(url) = &args.connect_viewer {
        s.connect = Some(url.clone());
    }
    s
}

fn print_report(name: &str, report: &RunReport, clock: ClockKind, wall: Duration) {
    let how = if report.stopped { "stopped by signal at" } else { "ran to" };
    let speed = if clock == ClockKind::Simulated && wall.as_secs_f64() > 0.0 {
        format!(" ({:.0}x real time)", report.time / wall.as_secs_f64())
    } else {
        String::new()
    };
    say!("run '{name}': {how} t = {} s in {:.3} s of wall time{speed}", report.time, wall.as_secs_f64());
    if let Some(p) = report.fifo_priority {
        say!("control thread: SCHED_FIFO priority {p}");
    }
    if let Some(cpu) = report.pinned_cpu {
        say!("control thread: pinned to CPU {cpu}");
    }
    if let Some(us) = report.cpu_latency_us {
        say!("CPU wake-up latency held at {us} µs");
    }
    // Percentiles to within 12.5 % (see stats); lateness only means something in real time.
    say!(
        "{:<16} {:>10} {:>9} {:>9} {:>7} {:>11} {:>11} {:>11} {:>11} {:>11}",
        "loop",
        "period",
        "ticks",
        "overruns",
        "mode",
        "exec p50",
        "exec p99",
        "exec max",
        "late p99",
        "late max"
    );
    for l in &report.loops {
        let late =
            |q: f64| if clock == ClockKind::RealTime { micros(l.lateness.quantile(q) as f64) } else { "-".into() };
        say!(
            "{:<16} {:>10} {:>9} {:>9} {:>7} {:>11} {:>11} {:>11} {:>11} {:>11}",
            l.name,
            format!("{:?}", l.period),
            l.ticks,
            l.overruns,
            l.mode.name(),
            micros(l.exec.quantile(0.5) as f64),
            micros(l.exec.quantile(0.99) as f64),
            micros(l.exec.max as f64),
            late(0.99),
            late(1.0)
        );
        for f in &l.faults {
            say!("  fault: {f}");
        }
        for (instance, n) in &l.restarts {
            say!("  restarts: isolated instance '{instance}' started again {n} time(s)");
        }
    }
    if !report.summary.is_empty() {
        println!("summary:");
        for entry in &report.summary {
            println!("  {entry}");
        }
    }
    for refused in &report.schedule_refused {
        say!("schedule refused: {refused}");
    }
    for (path, rows) in &report.historians {
        say!("historian: {} ({rows} rows)", path.display());
    }
}

fn micros(ns: f64) -> String {
    format!("{:.1} µs", ns / 1e3)
}

fn check(config: &Path, path: &PluginPathArgs) -> ExitCode {
    let loaded = wiring::load(Some(config), &path.dirs).and_then(|system| {
        // A simulated run as the config says: refused if it would tick absurdly often.
        match (system.clock, system.duration) {
            (Some(ClockKind::Simulated), Some(until)) => system.check_simulated_run(until).map(|()| system),
            _ => Ok(system),
        }
    });
    match loaded {
        Ok(system) => {
            say!(
                "{}: ok ({} instance(s), {} loop(s), {} variable(s), {} scheduled change(s))",
                config.display(),
                system.instance_count(),
                system.loops.len(),
                system.pool.len(),
                system.schedule.len()
            );
            ExitCode::SUCCESS
        }
        Err(e) => fail(2, &e),
    }
}

fn analyze(
    config: &Path,
    factors: &[String],
    at: Option<Duration>,
    bode: Option<usize>,
    path: &PluginPathArgs,
) -> ExitCode {
    let mut system = match wiring::load(Some(config), &path.dirs) {
        Ok(s) => s,
        Err(e) => return fail(2, &e),
    };
    // Analysis records nothing.
    system.historians.clear();
    let longest = system.loops.iter().map(|l| l.period).max().unwrap_or_default();
    let until = at.unwrap_or_default().max(longest) + Duration::from_nanos(1);
    if let Err(e) = system.check_simulated_run(until) {
        return fail(2, &format!("--at: {e}"));
    }
    let mut engine = match Engine::new(system, None) {
        Ok(e) => e,
        Err(e) => return fail(1, &format!("{e:#}")),
    };
    let options = RunOptions {
        clock: ClockKind::Simulated,
        until: Some(until),
        stop: Arc::new(AtomicBool::new(false)),
        progress: false,
    };
    engine.run(&options);
    let analysis = match crate::analysis::analyze(&engine.pool, factors) {
        Ok(a) => a,
        Err(e) => return fail(2, &e),
    };
    crate::output::print(format_args!("{}", analysis.report()));
    if let Some(points) = bode {
        match analysis.bode(points) {
            Ok(response) => {
                say!("{:>14} {:>12} {:>12}", "omega (rad/s)", "mag (dB)", "phase (deg)");
                for p in response {
                    say!("{:>14.6e} {:>12.4} {:>12.4}", p.omega, p.mag_db, p.phase_deg);
                }
            }
            Err(e) => return fail(1, &e),
        }
    }
    ExitCode::SUCCESS
}

fn locus(args: LocusArgs) -> ExitCode {
    let spec = crate::locus::LocusSpec {
        b: args.num,
        a: args.den,
        delay: args.delay,
        model_delay: args.model_delay,
        p_num: args.p_num,
        p_den: args.p_den,
        q_den: args.q_den,
        lambda: args.lambda,
    };
    let report = match crate::locus::analyse(spec) {
        Ok(r) => r,
        Err(e) => return fail(2, &e),
    };
    print!("{}", report.text(args.table));
    if let Some(png) = &args.png {
        if let Err(e) = report.draw_png(png) {
            return fail(1, &e);
        }
        println!("locus drawn: {}", png.display());
    }
    ExitCode::SUCCESS
}

fn plugins(name: Option<&str>, path: &PluginPathArgs) -> ExitCode {
    let mut search = path.dirs.clone();
    search.extend(env_search_path());
    search.extend(default_search_path());
    let mut registry = PluginRegistry::new(search.clone());
    match name {
        Some(name) => match registry.get(name, Path::new(".")) {
            Ok(lib) => {
                print_plugin(&lib);
                ExitCode::SUCCESS
            }
            Err(e) => fail(2, &e),
        },
        None => {
            let found = registry.available();
            if found.is_empty() {
                let dirs: Vec<_> = search.iter().map(|d| d.display().to_string()).collect();
                say!("no plugins found in [{}]", dirs.join(", "));
            }
            let mut failed = false;
            for (name, file) in found {
                match PluginLibrary::load(&file) {
                    Ok(lib) => {
                        say!("{:<14} {:<8} {}  ({})", lib.name, lib.version, lib.description, file.display())
                    }
                    Err(e) => {
                        failed = true;
                        say!("{name:<14} {:<8} refused: {e}", "-");
                    }
                }
            }
            if failed { ExitCode::from(1) } else { ExitCode::SUCCESS }
        }
    }
}

fn print_plugin(lib: &PluginLibrary) {
    say!("{} {} (ABI 1.{}) — {}", lib.name, lib.version, lib.abi_minor, lib.description);
    say!("file: {}", lib.path.display());
    say!("{:<16} {:<10} {:<26} {:<10} {:<14} description", "port", "role", "type", "unit", "default");
    for p in &lib.ports {
        let role = if p.fixed { "param*" } else { p.role.name() };
        let default =
            if p.default.is_empty() { String::new() } else { format!("{:?}", p.default).replace("inf", "∞") };
        say!(
            "{:<16} {:<10} {:<26} {:<10} {:<14} {}",
            p.name,
            role,
            p.shape.to_string(),
            p.unit,
            default,
            p.description
        );
    }
    if lib.ports.iter().any(|p| p.fixed) {
        say!("(param*: fixed at create time)");
    }
}

fn study_prediction(args: PredictionArgs) -> ExitCode {
    let options = crate::study::prediction::PredictionOptions {
        delays: args.delays.map(|d| d.0),
        ratios: args.ratios,
        predictors: args.predictors,
        reference: args.reference,
        process_delay: args.process_delay,
        plant_model: args.plant_model,
        skip: args.skip,
        until: args.until,
        plugin_path: args.path.dirs,
    };
    let study = match crate::study::prediction::run(&args.config, &options) {
        Ok(s) => s,
        Err(e) => return fail(2, &e),
    };
    print!("{}", study.table());
    if let Some(path) = &args.csv {
        if let Err(e) = std::fs::write(path, study.csv()) {
            return fail(1, &format!("{}: {e}", path.display()));
        }
        println!("csv: {}", path.display());
    }
    ExitCode::SUCCESS
}

fn fail(code: u8, message: &str) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(code)
}
