//! Build a runnable system from a config: load plugins, create instances, resolve aliases into
//! pool variables, and check everything before anything runs.
//!
//! Checks (each reported at its place in the file, all of them in one pass):
//! unknown plugin, port, parameter or instance; duplicate instance or loop names; a parameter or
//! initial value of the wrong type or size; two writers of one variable; a reader whose shape
//! differs from the writer's; a task reading a variable that a later task of the same loop (or
//! the task itself) writes, without an explicit `delay = 1`; a period outside [`MIN_PERIOD`,
//! `MAX_PERIOD`]; a non-finite value for a port that does not declare it meaningful
//! ([`Numbers`]); a value, port or instance larger than the ABI's bounds
//! (`multicon_sdk::limits`); a historian file that cannot be written.

use crate::act::Act;
use crate::config::{Config, HistorianSection, InstanceSection, SummarySection};
use crate::diag::{Diagnostics, Reporter, Source};
use crate::ffi::plugin::{CreateError, PluginLibrary, PluginRegistry};
use crate::isolate::{Backoff, Isolation, create_act};
use crate::plan::{Binding, LoopPlan, Scheduling, Task};
use crate::pool::{Pool, Quality, VarId, Variable, Writer};
use crate::values::{
    self, Numbers, a_type, default_value, duration_value, valid_variable_name, value_for_port, value_of_own_shape,
};
use multicon_sdk::{Role, Shape};
use std::collections::{HashMap, HashSet};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use toml::Spanned;

/// Which clock drives the loops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockKind {
    /// As fast as possible, deterministic.
    Simulated,
    /// Absolute deadlines on the monotonic clock.
    RealTime,
}

pub struct HistorianPlan {
    pub file: PathBuf,
    pub loop_index: usize,
    pub variables: Vec<VarId>,
}

/// Everything a run needs, checked.
pub struct System {
    pub name: String,
    pub source: Source,
    pub pool: Pool,
    pub loops: Vec<LoopPlan>,
    pub historians: Vec<HistorianPlan>,
    /// `[[summary]]` entries.
    pub summaries: Vec<crate::summary::SummaryPlan>,
    pub clock: Option<ClockKind>,
    pub duration: Option<Duration>,
    /// Where `run.duration` is written, for errors about the run's length.
    pub duration_span: Option<Range<usize>>,
    /// What to stream to Rerun (`[rerun]`); nothing unless it names a sink.
    pub rerun: crate::settings::rerun::RerunSettings,
    /// The pool over Zenoh (`[zenoh]`); `None` without the section: no network.
    pub zenoh: Option<crate::settings::zenoh::ZenohSettings>,
    /// Process I/O devices on serial lines (`[[serial]]`); empty: none.
    pub serial: Vec<crate::settings::serial::DeviceSettings>,
    /// Instances in no loop (created and checked, never stepped).
    pub idle: Vec<Box<dyn Act>>,
    /// `[run] priority` and `lock_memory`: scheduling of a real-time run.
    pub scheduling: Scheduling,
    /// `[[schedule]]` entries, in time order.
    pub schedule: Vec<crate::schedule::ScheduledChange>,
}

impl System {
    pub fn instance_count(&self) -> usize {
        self.loops.iter().map(|l| l.tasks.len()).sum::<usize>() + self.idle.len()
    }

    /// Whether a simulated run to `until` stays within [`MAX_SIMULATED_TICKS`]; the error is at
    /// `run.duration`'s place when `until` is the config's, so `check` finds it.
    pub fn check_simulated_run(&self, until: Duration) -> Result<(), String> {
        check_simulated_ticks(&self.loops, until).map_err(|e| match &self.duration_span {
            Some(span) if self.duration == Some(until) => {
                self.source.at(span.clone(), format!("run.duration: {e}")).to_string()
            }
            _ => e,
        })
    }
}

/// Options from outside the config.
#[derive(Debug, Clone, Default)]
pub struct BuildOptions {
    /// Searched after the config's own `plugin_path`.
    pub plugin_path: Vec<PathBuf>,
    /// The `multicon` executable isolated instances run in (`None`: `MULTICON_WORKER_EXE`, else
    /// the running executable).
    pub worker_exe: Option<PathBuf>,
}

/// A port resolved for one instance, before it is placed in a loop.
struct Prepared<'c> {
    section: &'c InstanceSection,
    library: Arc<PluginLibrary>,
    instance: Box<dyn Act>,
    /// How it runs in a child process of its own (`isolate = true`); `None`: in process.
    isolation: Option<Isolation>,
    /// One value per parameter port, as the instance was created with.
    params: Vec<(Shape, Vec<f64>)>,
    /// Per port: the variable name and, for inputs, delay and where the alias was written.
    names: Vec<PortName>,
}

struct PortName {
    var: String,
    /// False when the port keeps its default name `<instance>.<port>`.
    aliased: bool,
    delayed: bool,
    /// Where the alias is written, or the instance's name when the port is not aliased.
    span: Range<usize>,
}

/// Parse, load, create and check. `config_dir` anchors relative plugin paths.
pub fn build(source: Source, config_dir: &Path, options: &BuildOptions) -> Result<System, Diagnostics> {
    let config = crate::config::parse(&source)?;
    let mut r = Reporter::new(&source);

    let mut search = Vec::new();
    for p in &config.system.plugin_path {
        search.push(config_dir.join(p.get_ref()));
    }
    search.extend(options.plugin_path.iter().cloned());
    search.extend(crate::ffi::plugin::env_search_path());
    search.extend(crate::ffi::plugin::default_search_path());
    let mut registry = PluginRegistry::new(search);

    let name = config.system.name.as_ref().map(|n| n.get_ref().clone()).unwrap_or_else(|| "multicon".into());
    let clock = run_clock(&config, &mut r);
    let run_duration = config.run.duration.as_ref().and_then(|d| duration_value(d, "run.duration", &mut r));
    let scheduling = scheduling(&config, &mut r);
    let rerun = crate::settings::rerun::from_config(&config.rerun, &mut r);
    let zenoh =
        config.zenoh.as_ref().and_then(|z| crate::settings::zenoh::from_config(z, config.system.name.as_ref(), &mut r));

    let duplicates = check_unique_names(&config, &mut r);
    let periods = task_periods(&config);
    let mut prepared: Vec<Prepared> = Vec::new();
    // Variables an instance that failed to build may have written: not reported as unwritten,
    // so one mistake gives one error.
    let mut maybe_written: HashSet<String> = HashSet::new();
    for (i, section) in config.instances.iter().enumerate() {
        let period = periods.get(section.name.get_ref().as_str()).copied().unwrap_or(0.0);
        let built = if duplicates.contains(&i) {
            None
        } else {
            prepare_instance(section, period, config_dir, options.worker_exe.as_deref(), &mut registry, &mut r)
        };
        match built {
            Some(p) => prepared.push(p),
            None => maybe_written
                .extend(section.alias.values().filter_map(|v| alias_target(v, Role::Output).ok()).map(|(var, _)| var)),
        }
    }

    let mut pool = Pool::default();
    register_writers(&prepared, &mut pool, &mut r);
    register_declared(&config, zenoh.is_some(), &mut pool, &mut r);
    crate::settings::serial::declare_variables(&config.serial, &mut pool, &mut r);
    let bindings = bind_inputs(&prepared, &mut pool, &maybe_written, &mut r);

    let loops_and_idle = place_in_loops(&config, prepared, bindings, &mut pool, &mut r);
    let historians = plan_historians(&config.historians, &loops_and_idle.0, &pool, &maybe_written, &mut r);
    let summaries = plan_summaries(&config.summary, &loops_and_idle.0, &pool, &maybe_written, &mut r);
    let (loops, idle) = loops_and_idle;
    let serial = crate::settings::serial::from_config(&config.serial, &pool, &loops, &mut r);
    let idle_names: HashSet<&str> = idle.iter().map(|i| i.name()).collect();
    let failed: HashSet<&str> = config
        .instances
        .iter()
        .map(|i| i.name.get_ref().as_str())
        .filter(|n| !idle_names.contains(n) && !loops.iter().flat_map(|l| &l.tasks).any(|t| t.instance.name() == *n))
        .collect();
    let built =
        crate::schedule::Built { loops: &loops, pool: &pool, idle: &idle_names, failed: &failed, source: &source };
    let schedule = crate::schedule::plan(&config.schedule, &built, &mut r);
    for i in &idle {
        tracing::warn!("instance '{}' is in no loop: it is created but never stepped", i.name());
    }
    crate::units::from_config(&config.instances, &loops, &mut pool, &mut r);
    r.finish(())?;
    crate::units::resolve(&mut pool, &loops);
    Ok(System {
        name,
        source,
        pool,
        loops,
        historians,
        summaries,
        clock,
        duration: run_duration,
        duration_span: config.run.duration.as_ref().map(|d| d.span()),
        rerun,
        zenoh,
        serial,
        idle,
        schedule,
        scheduling,
    })
}

/// Read, build and check a config: the file at `config`, or the built-in default job.
pub fn load(config: Option<&Path>, plugin_path: &[PathBuf]) -> Result<System, String> {
    let (source, dir) = match config {
        Some(path) => {
            let bytes = std::fs::read(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
            let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
            (Source::from_bytes(path.display().to_string(), bytes).map_err(|d| d.to_string())?, dir)
        }
        None => (Source::new(crate::DEFAULT_CONFIG_NAME, crate::DEFAULT_CONFIG), PathBuf::from(".")),
    };
    let options = BuildOptions { plugin_path: plugin_path.to_vec(), worker_exe: None };
    build(source, &dir, &options).map_err(|d| d.to_string())
}

fn run_clock(config: &Config, r: &mut Reporter) -> Option<ClockKind> {
    let clock = config.run.clock.as_ref()?;
    match clock.get_ref().as_str() {
        "sim" | "simulated" => Some(ClockKind::Simulated),
        "realtime" | "real-time" | "real" => Some(ClockKind::RealTime),
        other => {
            r.error(clock.span(), format!("run.clock must be \"sim\" or \"realtime\", not \"{other}\""));
            None
        }
    }
}

fn scheduling(config: &Config, r: &mut Reporter) -> Scheduling {
    let priority = config.run.priority.as_ref().and_then(|p| match *p.get_ref() {
        n @ 1..=99 => Some(n as u8),
        n => {
            r.error(p.span(), format!("run.priority is a SCHED_FIFO priority, 1 to 99, got {n}"));
            None
        }
    });
    let cpu_dma_latency_us = config.run.cpu_dma_latency_us.as_ref().and_then(|l| match *l.get_ref() {
        n @ 0..=1_000_000 => Some(n as u32),
        n => {
            r.error(l.span(), format!("run.cpu_dma_latency_us is a wake-up latency of 0 to 1000000 µs, got {n}"));
            None
        }
    });
    let cpu = config.run.cpu.as_ref().and_then(|c| {
        let allowed = crate::ffi::realtime::allowed_cpus().unwrap_or_default();
        match usize::try_from(*c.get_ref()) {
            Ok(n) if allowed.contains(&n) => Some(n),
            _ => {
                r.error(
                    c.span(),
                    format!(
                        "run.cpu = {} is not a CPU this process may run on (it may use {})",
                        c.get_ref(),
                        cpu_list(&allowed)
                    ),
                );
                None
            }
        }
    });
    Scheduling {
        priority,
        cpu,
        lock_memory: config.run.lock_memory.as_ref().is_some_and(|b| *b.get_ref()),
        cpu_dma_latency_us,
    }
}

/// CPU numbers as `taskset` lists them: runs as ranges, "0-3,6".
fn cpu_list(cpus: &[usize]) -> String {
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for &c in cpus {
        match runs.last_mut() {
            Some((_, end)) if *end + 1 == c => *end = c,
            _ => runs.push((c, c)),
        }
    }
    let text: Vec<String> =
        runs.iter().map(|&(a, b)| if a == b { a.to_string() } else { format!("{a}-{b}") }).collect();
    if text.is_empty() { "none".into() } else { text.join(",") }
}

/// The shortest loop period: 1 µs. Shorter ones are no period a clock keeps (the engine counts
/// nanoseconds) and give plants delay lines of gigabytes.
pub const MIN_PERIOD: Duration = Duration::from_micros(1);
/// The longest loop period: 10^6 s (11.6 days). Tick times are nanoseconds in 64 bits, which
/// a period of 2^64 ns (584 years) and more would wrap.
pub const MAX_PERIOD: Duration = Duration::from_secs(1_000_000);
/// The most ticks a simulated run may have, all loops together: 10^8 (about a minute at the
/// 1.5 million ticks a second measured for a PI + Smith + CSTH loop; `cargo bench --bench loops`).
pub const MAX_SIMULATED_TICKS: u128 = 100_000_000;

/// A loop's period as written, within [`MIN_PERIOD`, `MAX_PERIOD`].
fn loop_period(value: &toml::Value) -> Result<Duration, String> {
    let seconds = values::seconds(value).map_err(|e| format!("period: {e}"))?;
    let written = |number: String| match value {
        toml::Value::String(s) => format!("'{s}'"),
        _ => number,
    };
    if seconds.is_nan() || seconds <= 0.0 {
        return Err(format!("period must be positive, got {}", written(format!("{seconds} s"))));
    }
    let range = MIN_PERIOD.as_secs_f64()..=MAX_PERIOD.as_secs_f64();
    if !range.contains(&seconds) {
        let written = written(format!("{seconds:e} s"));
        return Err(format!("period must be from 1 µs to {} s, got {written}", MAX_PERIOD.as_secs()));
    }
    values::duration(value, "period")
}

/// `Err` when a simulated run of `until` would tick more than [`MAX_SIMULATED_TICKS`] times,
/// with the loops' share in the message; checked before the run starts.
pub fn check_simulated_ticks(loops: &[LoopPlan], until: Duration) -> Result<(), String> {
    let ticks = |l: &LoopPlan| until.as_nanos().div_ceil(l.period.as_nanos().max(1));
    let total: u128 = loops.iter().map(ticks).sum();
    if total <= MAX_SIMULATED_TICKS {
        return Ok(());
    }
    let fastest = loops.iter().max_by_key(|l| ticks(l)).expect("ticks need a loop");
    Err(format!(
        "a simulated run of {} would be {total} ticks (loop '{}' every {}: {}); a run has at most {MAX_SIMULATED_TICKS}: \
         shorten the run or lengthen the period",
        crate::duration::describe(until),
        fastest.name,
        crate::duration::describe(fastest.period),
        ticks(fastest)
    ))
}

/// The period of the loop each instance is a task of, in seconds, which its plugin learns at
/// create time. Mistakes in loops (a bad period, an instance in two loops) are reported where
/// the loops are built; here the first loop naming an instance wins.
fn task_periods(config: &Config) -> HashMap<&str, f64> {
    let mut periods = HashMap::new();
    for l in &config.loops {
        let Ok(period) = loop_period(l.period.get_ref()) else {
            continue;
        };
        for task in l.tasks.get_ref() {
            periods.entry(task.get_ref().as_str()).or_insert(period.as_secs_f64());
        }
    }
    periods
}

/// Instance and loop names share one namespace (both prefix pool variables). Returns the
/// indices of instances whose name was taken already (they are not built).
fn check_unique_names(config: &Config, r: &mut Reporter) -> HashSet<usize> {
    let mut duplicates = HashSet::new();
    let mut seen: HashMap<&str, (&str, usize)> = HashMap::new();
    let names = config
        .instances
        .iter()
        .enumerate()
        .map(|(i, s)| (&s.name, "instance", Some(i)))
        .chain(config.loops.iter().map(|l| (&l.name, "loop", None)));
    for (name, what, instance) in names {
        let text = name.get_ref().as_str();
        let valid = !text.is_empty() && text.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !valid {
            r.error(name.span(), format!("{what} name '{text}' must be letters, digits, '_' or '-'"));
        }
        let (line, _) = r.source.line_column(name.span().start);
        if let Some((other, other_line)) = seen.get(text) {
            r.error(name.span(), format!("duplicate name '{text}': already used by the {other} at line {other_line}"));
            duplicates.extend(instance);
        } else {
            seen.insert(text, (what, line));
        }
    }
    duplicates
}

/// Check an instance's parameters and aliases and create it, for a loop of `period` seconds (0:
/// in no loop).
fn prepare_instance<'c>(
    section: &'c InstanceSection,
    period: f64,
    config_dir: &Path,
    worker_exe: Option<&Path>,
    registry: &mut PluginRegistry,
    r: &mut Reporter,
) -> Option<Prepared<'c>> {
    let name = section.name.get_ref();
    let library =
        registry.get(section.plugin.get_ref(), config_dir).map_err(|e| r.error(section.plugin.span(), e)).ok()?;

    // Parameters: given, or the port's default.
    let mut ok = true;
    for key in section.params.keys() {
        match library.port_index(key.get_ref()) {
            Some(i) if library.ports[i].role == Role::Parameter => {}
            Some(i) => {
                r.error(
                    key.span(),
                    format!(
                        "'{}' is an {} of plugin '{}', not a parameter",
                        key.get_ref(),
                        library.ports[i].role.name(),
                        library.name
                    ),
                );
                ok = false;
            }
            None => {
                r.error(key.span(), unknown_port(&library, key.get_ref(), Some(Role::Parameter)));
                ok = false;
            }
        }
    }
    let mut params = Vec::new();
    for port in library.ports.iter().filter(|p| p.role == Role::Parameter) {
        let given = section.params.iter().find(|(k, _)| k.get_ref() == &port.name);
        let value = match given {
            Some((_, v)) => value_for_port(v.get_ref(), port.shape, Numbers::of(port))
                .map_err(|e| r.error(v.span(), format!("parameter '{}' of '{name}': {e}", port.name)))
                .ok(),
            None => Some(default_value(port)),
        };
        match value {
            Some(v) => params.push(v),
            None => ok = false,
        }
    }

    // Aliases: port → variable name, with an optional one-tick delay on inputs.
    let mut aliases: HashMap<&str, PortName> = HashMap::new();
    for (key, value) in &section.alias {
        let Some(index) = library.port_index(key.get_ref()) else {
            r.error(key.span(), unknown_port(&library, key.get_ref(), None));
            ok = false;
            continue;
        };
        match alias_target(value, library.ports[index].role) {
            Ok((var, delayed)) => {
                aliases.insert(key.get_ref().as_str(), PortName { var, aliased: true, delayed, span: value.span() });
            }
            Err(e) => {
                r.error(value.span(), format!("alias of '{name}.{}': {e}", key.get_ref()));
                ok = false;
            }
        }
    }
    if !ok {
        return None;
    }

    let isolation = isolation(section, period, worker_exe, r)?;
    let instance = create_act(library.clone(), name, &params, period, isolation.as_ref())
        .map_err(|e| {
            let lib = &library.name;
            let message = match e {
                CreateError::Refused(e) => format!("plugin '{lib}' refused instance '{name}': {e}"),
                CreateError::TooLarge(e) => format!("instance '{name}' of plugin '{lib}' is refused: {e}"),
            };
            r.error(section.name.span(), message)
        })
        .ok()?;
    let names = library
        .ports
        .iter()
        .map(|p| {
            aliases.remove(p.name.as_str()).unwrap_or_else(|| PortName {
                var: format!("{name}.{}", p.name),
                aliased: false,
                delayed: false,
                span: section.name.span(),
            })
        })
        .collect();
    Some(Prepared { section, library, instance, params, names, isolation })
}

/// How `section` asks its instance to be isolated: `None` in process. A deadline or checkpoint
/// without `isolate = true` is an error (it would be silently ignored).
fn isolation(
    section: &InstanceSection,
    period: f64,
    worker_exe: Option<&Path>,
    r: &mut Reporter,
) -> Option<Option<Isolation>> {
    let isolated = section.isolate.as_ref().is_some_and(|i| *i.get_ref());
    if !isolated {
        let stray = [
            section.deadline.as_ref().map(|d| d.span()),
            section.checkpoint.as_ref().map(|c| c.span()),
            section.backoff.as_ref().map(|b| b.span()),
        ];
        if let Some(span) = stray.into_iter().flatten().next() {
            r.error(span, "deadline, checkpoint and backoff are for an isolated instance: add isolate = true");
            return None;
        }
        return Some(None);
    }
    let deadline = match &section.deadline {
        Some(d) => {
            let deadline = duration_value(d, "deadline", r)?;
            if deadline < MIN_DEADLINE {
                r.error(d.span(), format!("deadline: {deadline:?} is shorter than {MIN_DEADLINE:?}"));
                return None;
            }
            deadline
        }
        None => Duration::from_secs_f64(period.max(0.0)).max(MIN_DEADLINE),
    };
    let checkpoint = match &section.checkpoint {
        Some(c) if *c.get_ref() >= 1 => *c.get_ref() as u64,
        Some(c) => {
            r.error(c.span(), format!("checkpoint: {} is not a number of steps (1 or more)", c.get_ref()));
            return None;
        }
        None => 1,
    };
    let mut isolation = Isolation::new(deadline, checkpoint);
    isolation.worker_exe = worker_exe.map(Path::to_path_buf);
    if let Some(backoff) = &section.backoff {
        isolation.backoff = restart_backoff(backoff, r)?;
    }
    Some(Some(isolation))
}

/// `backoff = { first = "10ms", max = "5s" }`: either may be left out (the defaults), `max` not
/// below `first`.
fn restart_backoff(value: &Spanned<toml::Value>, r: &mut Reporter) -> Option<Backoff> {
    let mut backoff = Backoff::default();
    let Some(table) = value.get_ref().as_table() else {
        r.error(value.span(), "backoff: expected a table like { first = \"10ms\", max = \"5s\" }");
        return None;
    };
    for (key, v) in table {
        let d = values::duration(v, &format!("backoff.{key}")).map_err(|e| r.error(value.span(), e)).ok()?;
        match key.as_str() {
            "first" => backoff.first = d,
            "max" => backoff.max = d,
            other => {
                r.error(value.span(), format!("backoff: unknown key '{other}' (keys: first, max)"));
                return None;
            }
        }
    }
    if backoff.max < backoff.first {
        r.error(value.span(), format!("backoff: max ({:?}) is below first ({:?})", backoff.max, backoff.first));
        return None;
    }
    Some(backoff)
}

/// The shortest deadline an isolated instance may have: below it, a busy machine's scheduling
/// alone would kill healthy processes.
const MIN_DEADLINE: Duration = Duration::from_millis(10);

fn unknown_port(library: &PluginLibrary, port: &str, role: Option<Role>) -> String {
    let candidates: Vec<&str> =
        library.ports.iter().filter(|p| role.is_none_or(|r| p.role == r)).map(|p| p.name.as_str()).collect();
    let what = role.map(|r| r.name()).unwrap_or("port");
    format!("plugin '{}' has no {what} '{port}' (it has: {})", library.name, candidates.join(", "))
}

/// An alias is `"name"` or `{ var = "name", delay = 1 }` (delay only on inputs).
fn alias_target(value: &Spanned<toml::Value>, role: Role) -> Result<(String, bool), String> {
    let (var, delay) = match value.get_ref() {
        toml::Value::String(s) => (s.clone(), 0),
        toml::Value::Table(t) => {
            if let Some(k) = t.keys().find(|k| *k != "var" && *k != "delay") {
                return Err(format!("unknown key '{k}' (expected var and delay)"));
            }
            let var = t.get("var").and_then(|v| v.as_str()).ok_or("expected var = \"variable name\"")?;
            let delay = match t.get("delay") {
                None => 0,
                Some(toml::Value::Integer(d)) => *d,
                Some(_) => return Err("delay must be 0 or 1".into()),
            };
            (var.to_string(), delay)
        }
        other => {
            return Err(format!(
                "expected a variable name or {{ var = \"name\", delay = 1 }}, not a {}",
                other.type_str()
            ));
        }
    };
    if !valid_variable_name(&var) {
        return Err(format!("'{var}' is not a valid variable name (letters, digits, '_', '-', '.', '/')"));
    }
    match (delay, role) {
        (0, _) => Ok((var, false)),
        (1, Role::Input) => Ok((var, true)),
        (1, _) => Err("only inputs can read with a delay".into()),
        (d, _) => Err(format!("delay must be 0 or 1 (a one-tick delay), got {d}; use a tf instance for longer delays")),
    }
}

/// Outputs and parameters become variables; a name taken twice is two writers.
fn register_writers(prepared: &[Prepared], pool: &mut Pool, r: &mut Reporter) {
    for p in prepared {
        let inst = p.section.name.get_ref();
        let mut outputs = p.instance.output_shapes().iter();
        let mut params = p.params.iter();
        for (port, name) in p.library.ports.iter().zip(&p.names) {
            let (writer, shape, data) = match port.role {
                Role::Output => {
                    let shape = *outputs.next().expect("one shape per output");
                    (Writer::Output { instance: inst.clone(), port: port.name.clone() }, shape, vec![0.0; shape.len()])
                }
                Role::Parameter => {
                    let (shape, data) = params.next().expect("one value per parameter");
                    (Writer::Parameter { instance: inst.clone(), port: port.name.clone() }, *shape, data.clone())
                }
                Role::Input => continue,
            };
            let var = Variable {
                name: name.var.clone(),
                shape,
                unit: port.unit.clone(),
                description: port.description.clone(),
                writer: writer.clone(),
            };
            if let Err(existing) = pool.add(var, &data) {
                r.error(
                    name.span.clone(),
                    format!(
                        "variable '{}' has two writers: {} and {}",
                        name.var,
                        pool.get(existing).writer.describe(),
                        writer.describe()
                    ),
                );
            }
        }
    }
}

/// A `[variables]` entry as written.
struct DeclaredEntry<'a> {
    initial: &'a toml::Value,
    unit: String,
    description: Option<String>,
    /// `remote = true`: published by another host, so not good until its first value arrives.
    remote: bool,
    /// `hold_readers = false`: its readers run on it while it is stale or bad.
    holds_readers: bool,
}

const DECLARED_KEYS: [&str; 5] = ["value", "unit", "description", "remote", "hold_readers"];

/// A `[variables]` entry: the initial value alone (`y = 0.0`), or a table with `value` and any
/// of `unit`, `description`, `remote`, `hold_readers` (a table without `value` is a transfer
/// function).
fn declared_entry(entry: &toml::Value) -> Result<DeclaredEntry<'_>, String> {
    let alone =
        |initial| DeclaredEntry { initial, unit: String::new(), description: None, remote: false, holds_readers: true };
    let toml::Value::Table(table) = entry else { return Ok(alone(entry)) };
    let Some(initial) = table.get("value") else { return Ok(alone(entry)) };
    let text = |key: &str| match table.get(key) {
        None => Ok(None),
        Some(toml::Value::String(s)) => Ok(Some(s.clone())),
        Some(other) => Err(format!("{key} must be a string, got {}", a_type(other))),
    };
    let flag = |key: &str, default: bool| match table.get(key) {
        None => Ok(default),
        Some(toml::Value::Boolean(b)) => Ok(*b),
        Some(other) => Err(format!("{key} must be true or false, got {}", a_type(other))),
    };
    if let Some(unknown) = table.keys().find(|k| !DECLARED_KEYS.contains(&k.as_str())) {
        return Err(format!("unknown key '{unknown}' (a declared variable has {})", DECLARED_KEYS.join(", ")));
    }
    let (remote, holds_readers) = (flag("remote", false)?, flag("hold_readers", true)?);
    if remote && !holds_readers {
        return Err("remote = true holds the readers until the first value; hold_readers = false never does".into());
    }
    let (unit, description) = (text("unit")?.unwrap_or_default(), text("description")?);
    Ok(DeclaredEntry { initial, unit, description, remote, holds_readers })
}

/// `[variables]`: initial values of variables that nothing else writes. A `remote` one starts
/// stale ("never received"): the tasks reading it are held and their loop starts in manual
/// until the Zenoh link takes its first fresh value, so no controller acts on the initial value.
fn register_declared(config: &Config, zenoh: bool, pool: &mut Pool, r: &mut Reporter) {
    for (name, value) in &config.variables {
        if !valid_variable_name(name.get_ref()) {
            r.error(name.span(), format!("'{}' is not a valid variable name", name.get_ref()));
            continue;
        }
        let declared =
            declared_entry(value.get_ref()).and_then(|entry| Ok((value_of_own_shape(entry.initial)?, entry)));
        let ((shape, data), entry) = match declared {
            Ok(v) => v,
            Err(e) => {
                r.error(value.span(), format!("variable '{}': {e}", name.get_ref()));
                continue;
            }
        };
        let over_zenoh = entry.remote || !entry.holds_readers;
        let var = Variable {
            name: name.get_ref().clone(),
            shape,
            unit: entry.unit,
            description: entry.description.unwrap_or_else(|| "declared in [variables]".into()),
            writer: Writer::Declared,
        };
        match pool.add(var, &data) {
            Ok(_) if over_zenoh && !zenoh => r.error(
                value.span(),
                format!(
                    "variable '{}': remote and hold_readers are about values from other hosts, but this \
                     config has no [zenoh] section",
                    name.get_ref()
                ),
            ),
            Ok(id) => {
                if entry.remote {
                    pool.set_quality(id, Quality::Stale);
                }
                pool.set_holds_readers(id, entry.holds_readers);
            }
            Err(existing) if entry.remote => r.error(
                value.span(),
                format!(
                    "variable '{}' is remote (published by another host) but {} writes it here",
                    name.get_ref(),
                    pool.get(existing).writer.describe()
                ),
            ),
            Err(existing) => r.error(
                name.span(),
                format!(
                    "variable '{}' is declared in [variables] but {} writes it already",
                    name.get_ref(),
                    pool.get(existing).writer.describe()
                ),
            ),
        }
    }
}

/// Resolve every input to a variable; check shapes. Unaliased inputs nothing writes get a
/// variable of their own holding the port's default.
fn bind_inputs(
    prepared: &[Prepared],
    pool: &mut Pool,
    maybe_written: &HashSet<String>,
    r: &mut Reporter,
) -> Vec<Vec<Binding>> {
    let mut all = Vec::new();
    for p in prepared {
        let inst = p.section.name.get_ref();
        let mut bindings = Vec::new();
        let mut shapes = p.instance.input_shapes().iter();
        for (port, name) in p.library.ports.iter().zip(&p.names) {
            if port.role != Role::Input {
                continue;
            }
            let shape = *shapes.next().expect("one shape per input");
            let id = match pool.id(&name.var) {
                Some(id) => id,
                None if name.aliased => {
                    if !maybe_written.contains(&name.var) {
                        r.error(
                            name.span.clone(),
                            format!(
                                "input '{inst}.{}' reads '{}', but nothing writes it (no output is aliased to it and \
                             it is not declared in [variables])",
                                port.name, name.var
                            ),
                        );
                    }
                    bindings.push(Binding { var: usize::MAX, delayed: name.delayed });
                    continue;
                }
                None => {
                    let data =
                        if port.default.len() == shape.len() { port.default.clone() } else { vec![0.0; shape.len()] };
                    let var = Variable {
                        name: name.var.clone(),
                        shape,
                        unit: port.unit.clone(),
                        description: port.description.clone(),
                        writer: Writer::Default { instance: inst.clone(), port: port.name.clone() },
                    };
                    pool.add(var, &data).expect("name checked free")
                }
            };
            let var = pool.get(id);
            if !compatible(var.shape, shape) {
                r.error(
                    name.span.clone(),
                    format!(
                        "input '{inst}.{}' is a {shape} but '{}' is a {} (written by {})",
                        port.name,
                        name.var,
                        var.shape,
                        var.writer.describe()
                    ),
                );
            }
            bindings.push(Binding { var: id, delayed: name.delayed });
        }
        all.push(bindings);
    }
    all
}

/// Whether a reader of `reader` shape can read a variable of `var` shape: the same shape, or a
/// scalar and a one-element vector (the same single number), so vector plugins such as
/// `filter` with n = 1 can process scalar signals.
fn compatible(var: Shape, reader: Shape) -> bool {
    let single = |s: Shape| s == Shape::scalar() || s == Shape::vector(1);
    var == reader || (single(var) && single(reader))
}

/// Where an instance runs: its loop's index and its position among the loop's tasks.
type Placement = Option<(usize, usize)>;

/// Put instances into their loops in task order; check read-before-write within a loop.
fn place_in_loops(
    config: &Config,
    prepared: Vec<Prepared>,
    bindings: Vec<Vec<Binding>>,
    pool: &mut Pool,
    r: &mut Reporter,
) -> (Vec<LoopPlan>, Vec<Box<dyn Act>>) {
    let (placement, periods) = place_tasks(config, &prepared, r);
    check_read_before_write(config, &prepared, &bindings, &placement, pool, r);
    assemble_loops(config, prepared, bindings, &placement, periods, pool, r)
}

/// Loop index and task position of each prepared instance (`None`: in no loop), and each
/// loop's period; an instance named twice, an unknown one or an empty loop is an error.
fn place_tasks(config: &Config, prepared: &[Prepared], r: &mut Reporter) -> (Vec<Placement>, Vec<Option<Duration>>) {
    let index_of: HashMap<&str, usize> =
        prepared.iter().enumerate().map(|(i, p)| (p.section.name.get_ref().as_str(), i)).collect();
    let declared: HashMap<&str, &InstanceSection> =
        config.instances.iter().map(|i| (i.name.get_ref().as_str(), i)).collect();
    // loop index and task position of each prepared instance
    let mut placement: Vec<Placement> = vec![None; prepared.len()];
    let mut periods = Vec::new();
    for (li, l) in config.loops.iter().enumerate() {
        periods.push(loop_period(l.period.get_ref()).map_err(|e| r.error(l.period.span(), e)).ok());
        for (ti, task) in l.tasks.get_ref().iter().enumerate() {
            let name = task.get_ref().as_str();
            match index_of.get(name) {
                Some(&pi) => match placement[pi] {
                    Some((other, _)) => {
                        let where_ = if other == li {
                            "earlier in this loop".to_string()
                        } else {
                            format!("in loop '{}'", config.loops[other].name.get_ref())
                        };
                        r.error(
                            task.span(),
                            format!("instance '{name}' is already a task {where_}: an instance runs in one place"),
                        );
                    }
                    None => placement[pi] = Some((li, ti)),
                },
                // Declared but failed to build: its own error is reported already.
                None if declared.contains_key(name) => {}
                None => {
                    let known: Vec<&str> = config.instances.iter().map(|i| i.name.get_ref().as_str()).collect();
                    r.error(task.span(), format!("unknown instance '{name}' (instances: {})", known.join(", ")));
                }
            }
        }
        if l.tasks.get_ref().is_empty() {
            r.error(l.tasks.span(), format!("loop '{}' has no tasks", l.name.get_ref()));
        }
    }
    (placement, periods)
}

/// Read-before-write: a task reading what a later task (or itself) of its loop writes.
fn check_read_before_write(
    config: &Config,
    prepared: &[Prepared],
    bindings: &[Vec<Binding>],
    placement: &[Placement],
    pool: &Pool,
    r: &mut Reporter,
) {
    let writer_at: HashMap<VarId, (usize, usize)> = prepared
        .iter()
        .enumerate()
        .filter_map(|(pi, p)| placement[pi].map(|place| (p, place)))
        .flat_map(|(p, place)| {
            p.library
                .ports
                .iter()
                .zip(&p.names)
                .filter(|(port, _)| port.role == Role::Output)
                .map(move |(_, n)| (n.var.clone(), place))
                .collect::<Vec<_>>()
        })
        .filter_map(|(var, place)| pool.id(&var).map(|id| (id, place)))
        .collect();
    for (pi, p) in prepared.iter().enumerate() {
        let Some((li, ti)) = placement[pi] else {
            continue;
        };
        let inputs = p.library.ports.iter().zip(&p.names).filter(|(port, _)| port.role == Role::Input);
        for ((port, name), binding) in inputs.zip(&bindings[pi]) {
            if binding.var == usize::MAX || binding.delayed {
                continue;
            }
            if let Some(&(wl, wt)) = writer_at.get(&binding.var)
                && wl == li
                && wt >= ti
            {
                let inst = p.section.name.get_ref();
                let by = if wt == ti {
                    "the same task".to_string()
                } else {
                    format!("'{}', a later task", config.loops[li].tasks.get_ref()[wt].get_ref())
                };
                r.error(
                    name.span.clone(),
                    format!(
                        "input '{inst}.{}' reads '{}' before {by} of loop '{}' writes it in the same tick; \
                         put the writer first, or read last tick's value explicitly: {} = {{ var = \"{}\", delay = 1 }}",
                        port.name,
                        name.var,
                        config.loops[li].name.get_ref(),
                        port.name,
                        name.var
                    ),
                );
            }
        }
    }
}

/// Assemble the loops, tasks in config order inside each, with their `<loop>.mode` and
/// `<loop>.overruns` variables; instances in no loop are idle.
fn assemble_loops(
    config: &Config,
    prepared: Vec<Prepared>,
    bindings: Vec<Vec<Binding>>,
    placement: &[Placement],
    periods: Vec<Option<Duration>>,
    pool: &mut Pool,
    r: &mut Reporter,
) -> (Vec<LoopPlan>, Vec<Box<dyn Act>>) {
    let mut slots: Vec<Vec<(usize, Task)>> = (0..config.loops.len()).map(|_| Vec::new()).collect();
    let mut idle = Vec::new();
    for (pi, (p, inputs)) in prepared.into_iter().zip(bindings).enumerate() {
        let outputs = p
            .library
            .ports
            .iter()
            .zip(&p.names)
            .filter(|(port, _)| port.role == Role::Output)
            .map(|(_, n)| pool.id(&n.var).unwrap_or(usize::MAX))
            .collect();
        let params = p
            .library
            .ports
            .iter()
            .enumerate()
            .zip(&p.names)
            .filter(|((_, port), _)| port.role == Role::Parameter)
            .map(|((i, _), n)| (i, pool.id(&n.var).unwrap_or(usize::MAX)))
            .collect();
        let restarts = p.isolation.is_some().then(|| {
            let name = format!("{}.restarts", p.instance.name());
            let var = Variable {
                name: name.clone(),
                shape: Shape::scalar(),
                unit: String::new(),
                description: "times the instance's isolated process was started again".into(),
                writer: Writer::Host,
            };
            pool.add(var, &[0.0]).unwrap_or_else(|existing| {
                let writer = pool.get(existing).writer.describe();
                r.error(p.section.name.span(), format!("'{name}' is already written by {writer}"));
                usize::MAX
            })
        });
        let task = Task { instance: p.instance, inputs, outputs, params, restarts, isolation: p.isolation };
        match placement[pi] {
            Some((li, ti)) => slots[li].push((ti, task)),
            None => idle.push(task.instance),
        }
    }
    let mut loops = Vec::new();
    for ((l, mut tasks), period) in config.loops.iter().zip(slots).zip(periods) {
        tasks.sort_by_key(|(ti, _)| *ti);
        let name = l.name.get_ref().clone();
        let mut host_var = |suffix: &str, value: f64, shape: Shape, description: &str| {
            let var = Variable {
                name: format!("{name}.{suffix}"),
                shape,
                unit: String::new(),
                description: description.into(),
                writer: Writer::Host,
            };
            pool.add(var, &[value]).unwrap_or_else(|existing| {
                r.error(
                    l.name.span(),
                    format!("'{name}.{suffix}' is already written by {}", pool.get(existing).writer.describe()),
                );
                usize::MAX
            })
        };
        let mode_var = host_var("mode", 1.0, Shape::flag(), "loop mode: 1 auto, 0 manual");
        let overruns_var =
            host_var("overruns", 0.0, Shape::scalar(), "ticks started a period late or longer than a period");
        loops.push(LoopPlan {
            name,
            period: period.unwrap_or(Duration::from_secs(1)),
            tasks: tasks.into_iter().map(|(_, t)| t).collect(),
            mode_var,
            overruns_var,
        });
    }
    (loops, idle)
}

fn plan_historians(
    sections: &[HistorianSection],
    loops: &[LoopPlan],
    pool: &Pool,
    maybe_written: &HashSet<String>,
    r: &mut Reporter,
) -> Vec<HistorianPlan> {
    let mut plans = Vec::new();
    for h in sections {
        if let Err(e) = crate::historian::check_file(h.file.get_ref()) {
            r.error(h.file.span(), format!("historian: {e}"));
        }
        let loop_index = loops.iter().position(|l| &l.name == h.loop_name.get_ref());
        if loop_index.is_none() {
            let names: Vec<&str> = loops.iter().map(|l| l.name.as_str()).collect();
            r.error(
                h.loop_name.span(),
                format!("unknown loop '{}' (loops: {})", h.loop_name.get_ref(), names.join(", ")),
            );
        }
        let mut variables = Vec::new();
        for v in &h.variables {
            match pool.id(v.get_ref()) {
                Some(id) => variables.push(id),
                None if maybe_written.contains(v.get_ref()) => {}
                None => r.error(v.span(), format!("historian: unknown variable '{}'", v.get_ref())),
            }
        }
        if h.variables.is_empty() {
            variables = (0..pool.len()).collect();
        }
        if let Some(loop_index) = loop_index {
            plans.push(HistorianPlan { file: PathBuf::from(h.file.get_ref()), loop_index, variables });
        }
    }
    plans
}

fn plan_summaries(
    sections: &[SummarySection],
    loops: &[LoopPlan],
    pool: &Pool,
    maybe_written: &HashSet<String>,
    r: &mut Reporter,
) -> Vec<crate::summary::SummaryPlan> {
    use crate::summary::{Quantity, SummaryPlan};
    let mut plans = Vec::new();
    for s in sections {
        let loop_index = match &s.loop_name {
            Some(name) => loops.iter().position(|l| &l.name == name.get_ref()).or_else(|| {
                let names: Vec<&str> = loops.iter().map(|l| l.name.as_str()).collect();
                r.error(name.span(), format!("unknown loop '{}' (loops: {})", name.get_ref(), names.join(", ")));
                None
            }),
            None if loops.is_empty() => {
                r.error(s.label.span(), "summary: the config has no loop to sample it");
                None
            }
            None => Some(0),
        };
        let variable = |name: &Spanned<String>, scalar: bool, r: &mut Reporter| {
            summary_variable(name, scalar, pool, maybe_written, r)
        };
        let lag = match &s.lag {
            Some(lag) if s.difference.is_none() => {
                r.error(lag.span(), "summary: lag applies to a difference only");
                None
            }
            Some(lag) => match usize::try_from(*lag.get_ref()) {
                Ok(n) if n <= 10_000 => Some(n),
                _ => {
                    r.error(lag.span(), format!("summary: lag is 0 to 10000 ticks, got {}", lag.get_ref()));
                    None
                }
            },
            None => Some(0),
        };
        let quantity = match (&s.difference, &s.signal, &s.value) {
            (Some(pair), None, None) => match pair.get_ref().as_slice() {
                [a, b] => {
                    let (a, b) = (variable(a, true, r), variable(b, true, r));
                    a.zip(b).zip(lag).map(|((a, b), lag)| Quantity::Difference { a, b: Some(b), lag })
                }
                _ => {
                    r.error(pair.span(), "summary: difference names two variables, [a, b] for a - b");
                    None
                }
            },
            (None, Some(name), None) => variable(name, true, r).map(|a| Quantity::Difference { a, b: None, lag: 0 }),
            (None, None, Some(name)) => variable(name, false, r).map(|var| Quantity::Value { var }),
            _ => {
                r.error(
                    s.label.span(),
                    "summary: give one of difference = [a, b], signal = \"name\" or value = \"name\"",
                );
                None
            }
        };
        let from = s.from.as_ref().map_or(Some(0.0), |f| duration_value(f, "summary.from", r).map(|d| d.as_secs_f64()));
        if let (Some(loop_index), Some(quantity), Some(from)) = (loop_index, quantity, from) {
            plans.push(SummaryPlan { label: s.label.get_ref().clone(), loop_index, from, quantity });
        }
    }
    plans
}

/// A summary's variable by name, or an error at its place (a difference takes scalars only).
fn summary_variable(
    name: &Spanned<String>,
    scalar: bool,
    pool: &Pool,
    maybe_written: &HashSet<String>,
    r: &mut Reporter,
) -> Option<VarId> {
    match pool.id(name.get_ref()) {
        Some(id) if scalar && pool.data(id).len() != 1 => {
            let shape = pool.get(id).shape;
            r.error(
                name.span(),
                format!("summary: a difference or signal is of scalars; '{}' is a {shape}", name.get_ref()),
            );
            None
        }
        Some(id) => Some(id),
        None if maybe_written.contains(name.get_ref()) => None,
        None => {
            r.error(name.span(), format!("summary: unknown variable '{}'", name.get_ref()));
            None
        }
    }
}
