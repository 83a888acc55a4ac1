//! The open-loop prediction study of thesis section 4.2.4 (Fig. 4.6): how well the MKFP's
//! d̂+1-step prediction Ŷ(t+d̂+1|t) anticipates the process output Y(t+d+1) as the model delay
//! d̂ departs from the process delay d, for several R2/R1.
//!
//! Every `kfp` instance of a config (or the ones named) is a predictor. For each model delay
//! asked for, and each R2/R1 (R1 = R2/ratio, R2 as configured: section 4.2.2's "choose R2, vary
//! R1"), the config runs once on simulated time with every predictor's `delay` (and `r1`) set,
//! and each predictor's error
//!
//! ```text
//! e(t) = Ŷ(t+d̂+1|t) − r(t+d+1),   Ŷ(t+d̂+1|t) = y_pred(t) + s_{d̂+1}(t) (U(t) − U(t−1))
//! ```
//!
//! is reduced to its mean and variance over the run after `skip`. `y_pred` holds U(t) at
//! U(t−1); the step-response term puts back the input actually applied at t (the thesis's
//! open-loop predictions know it), which the study reads from the variable the predictor's `u`
//! reads with `delay = 1`. r is the predictor's `y` input (the measured output Y, as the thesis
//! writes it) or `reference` (e.g. the noise-free process output; the two differ by R2 in
//! expectation). d comes from the plant's `model` variable (z^-(d+1) B/A: its leading zeros) or
//! is given.

use crate::diag::Source;
use crate::engine::{Engine, RunOptions};
use crate::observe::{Observer, TickEvent};
use crate::pool::{Pool, VarId};
use crate::wiring::{self, BuildOptions, System};
use multicon_sdk::Role;
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::time::Duration;

/// What to vary and how to score it.
#[derive(Debug, Clone)]
pub struct PredictionOptions {
    /// Model delays d̂ to try; `None`: each predictor's own.
    pub delays: Option<Vec<usize>>,
    /// R2/R1 values to try (R1 = R2/ratio); `None`: each predictor's own R1.
    pub ratios: Option<Vec<f64>>,
    /// The `kfp` instances to score; empty: every one.
    pub predictors: Vec<String>,
    /// The variable to compare with; `None`: each predictor's `y` input.
    pub reference: Option<String>,
    /// The process delay d in samples; `None`: from `plant_model`.
    pub process_delay: Option<usize>,
    /// The transfer-function variable of the plant's model (z^-(d+1) B/A).
    pub plant_model: String,
    /// Simulated time left out at the start; `None`: a tenth of the run.
    pub skip: Option<Duration>,
    /// How long each run lasts; `None`: the config's `run.duration`.
    pub until: Option<Duration>,
    /// Searched for plugins after the config's own path.
    pub plugin_path: Vec<PathBuf>,
}

impl Default for PredictionOptions {
    fn default() -> Self {
        PredictionOptions {
            delays: None,
            ratios: None,
            predictors: Vec::new(),
            reference: None,
            process_delay: None,
            plant_model: "plant_model".into(),
            skip: None,
            until: None,
            plugin_path: Vec::new(),
        }
    }
}

/// One predictor at one model delay and one R1, R2.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictionRow {
    pub predictor: String,
    /// The model delay d̂.
    pub delay: usize,
    pub r1: f64,
    pub r2: f64,
    /// Number of errors averaged.
    pub samples: usize,
    pub mean: f64,
    pub variance: f64,
}

impl PredictionRow {
    pub fn ratio(&self) -> f64 {
        self.r2 / self.r1
    }
}

/// The study's result.
#[derive(Debug, Clone)]
pub struct PredictionStudy {
    pub config: String,
    /// The process delay d the errors were aligned with.
    pub process_delay: usize,
    /// What the predictions were compared with: a variable name, or "y" for each predictor's
    /// own measurement.
    pub reference: String,
    /// Whether U(t) was known (the predictors read u with `delay = 1`); otherwise the errors are
    /// of y_pred itself, U(t) held at U(t−1).
    pub input_known: bool,
    pub rows: Vec<PredictionRow>,
}

impl PredictionStudy {
    /// The row of `predictor` at model delay `delay` (the first, if several ratios).
    pub fn row(&self, predictor: &str, delay: usize) -> Option<&PredictionRow> {
        self.rows.iter().find(|r| r.predictor == predictor && r.delay == delay)
    }

    /// The row with the least variance.
    pub fn best(&self) -> Option<&PredictionRow> {
        self.rows.iter().min_by(|a, b| a.variance.total_cmp(&b.variance))
    }

    /// One line per row: predictor,delay,r1,r2,ratio,samples,mean,variance.
    pub fn csv(&self) -> String {
        let mut out = String::from("predictor,delay,r1,r2,ratio,samples,mean,variance\n");
        for r in &self.rows {
            out += &format!(
                "{},{},{},{},{},{},{},{}\n",
                r.predictor,
                r.delay,
                r.r1,
                r.r2,
                r.ratio(),
                r.samples,
                r.mean,
                r.variance
            );
        }
        out
    }

    /// A table: one line per model delay, one column per predictor and ratio.
    pub fn table(&self) -> String {
        let mut columns: Vec<(String, f64)> = Vec::new();
        for r in &self.rows {
            if !columns.iter().any(|(p, q)| *p == r.predictor && *q == r.ratio()) {
                columns.push((r.predictor.clone(), r.ratio()));
            }
        }
        let mut delays: Vec<usize> = self.rows.iter().map(|r| r.delay).collect();
        delays.sort_unstable();
        delays.dedup();
        let what = if self.input_known { "Y(t+d^+1|t)" } else { "y_pred(t), U(t) held" };
        let mut out = format!(
            "variance of {what} - {}(t+d+1), process delay d = {}\n{:>6}",
            self.reference, self.process_delay, "d^"
        );
        for (p, q) in &columns {
            out += &format!(" {:>18}", format!("{p} {}", short(*q)));
        }
        out += "\n";
        for d in delays {
            out += &format!("{d:>6}");
            for (p, q) in &columns {
                let row = self.rows.iter().find(|r| r.delay == d && r.predictor == *p && r.ratio() == *q);
                out += &match row {
                    Some(r) => format!(" {:>18.5}", r.variance),
                    None => format!(" {:>18}", "-"),
                };
            }
            out += "\n";
        }
        if let Some(b) = self.best() {
            out += &format!(
                "least variance {:.5}: {} at d^ = {}, R2/R1 = {}\n",
                b.variance,
                b.predictor,
                b.delay,
                short(b.ratio())
            );
        }
        out
    }
}

/// Model delays as a command line or a claims table writes them: `1..12` (inclusive) or
/// `1,6,12`.
pub fn parse_delays(s: &str) -> Result<Vec<usize>, String> {
    let number = |t: &str| t.trim().parse::<usize>().map_err(|_| format!("'{t}' is not a whole number of samples"));
    if let Some((from, to)) = s.split_once("..") {
        let (from, to) = (number(from)?, number(to.trim_start_matches('='))?);
        if from > to {
            return Err(format!("the range {from}..{to} is empty"));
        }
        return Ok((from..=to).collect());
    }
    s.split(',').map(number).collect()
}

/// A ratio as people write it: 2.4, 120, 6000 (rounding's last digits dropped).
pub fn short(q: f64) -> String {
    let s = format!("{q:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// A predictor as wired in one run.
struct Wired {
    name: String,
    probe: Probe,
    r1: f64,
    r2: f64,
    n2: usize,
}

/// Where a predictor's numbers are in the pool.
#[derive(Debug, Clone, Copy)]
struct Probe {
    loop_index: usize,
    y_pred: VarId,
    step: VarId,
    reference: VarId,
    /// The variable `u` reads with `delay = 1` (U(t) after the tick), if it does.
    input: Option<VarId>,
    /// The model delay d̂.
    delay: usize,
}

/// Each tick's values of one predictor.
#[derive(Default)]
struct Series {
    y_pred: Vec<f64>,
    s_next: Vec<f64>,
    reference: Vec<f64>,
    input: Vec<f64>,
}

/// Run the study.
pub fn run(config: &Path, options: &PredictionOptions) -> Result<PredictionStudy, String> {
    let text = std::fs::read_to_string(config).map_err(|e| format!("{}: cannot read: {e}", config.display()))?;
    let dir = config.parent().map(Path::to_path_buf).unwrap_or_default();
    let name = config.display().to_string();
    // As configured, to find the predictors and their settings.
    let base = build(&name, &text, &dir, options)?;
    let configured = wire(&base, options)?;
    let until = options
        .until
        .or(base.duration)
        .ok_or("the study needs a length: give --until or run.duration in the config")?;
    drop(base);
    let delays: Vec<Option<usize>> = match &options.delays {
        Some(d) if d.is_empty() => return Err("no model delays to try".into()),
        Some(d) => d.iter().copied().map(Some).collect(),
        None => vec![None],
    };
    let ratios: Vec<Option<f64>> = match &options.ratios {
        Some(r) if r.iter().any(|&q| !(q > 0.0 && q.is_finite())) => {
            return Err(format!("R2/R1 ratios must be positive and finite, got {r:?}"));
        }
        Some(r) if r.is_empty() => return Err("no R2/R1 ratios to try".into()),
        Some(r) => r.iter().copied().map(Some).collect(),
        None => vec![None],
    };
    let mut process_delay = options.process_delay;
    let mut rows = Vec::new();
    let mut input_known = true;
    for &delay in &delays {
        for &ratio in &ratios {
            let edits: Vec<Edit> = configured
                .iter()
                .map(|p| {
                    let d = delay.unwrap_or(p.probe.delay);
                    Edit {
                        instance: p.name.clone(),
                        delay: d,
                        // The outputs must reach d̂ + 1 for the step-response term.
                        n2: p.n2.max(d + 1),
                        r1: ratio.map_or(p.r1, |q| p.r2 / q),
                    }
                })
                .collect();
            let edited = with_edits(&text, &edits)?;
            let label = format!("{name} (study: {})", describe(&edits));
            let system = build(&label, &edited, &dir, options)?;
            let wired = wire(&system, options)?;
            let period = system.loops[wired[0].probe.loop_index].period.as_secs_f64();
            let (series, d) = record(system, &wired, until, process_delay, &options.plant_model)?;
            process_delay = Some(d);
            let skip = options.skip.map_or(series.first().map_or(0, |s| s.y_pred.len()) / 10, |s| {
                (s.as_secs_f64() / period).ceil() as usize
            });
            for (p, s) in wired.iter().zip(&series) {
                input_known &= p.probe.input.is_some();
                rows.push(score(p, s, d, skip.max(1))?);
            }
        }
    }
    let reference = options.reference.clone().unwrap_or_else(|| "y".into());
    Ok(PredictionStudy { config: name, process_delay: process_delay.unwrap_or_default(), reference, input_known, rows })
}

fn build(name: &str, text: &str, dir: &Path, options: &PredictionOptions) -> Result<System, String> {
    quiet_system(name, text, dir, &options.plugin_path)
}

/// The system of config `text` (named `name`, in `dir`) without its historians, recording,
/// network and serial devices: for a computation that runs it and reads its pool.
pub fn quiet_system(name: &str, text: &str, dir: &Path, plugin_path: &[PathBuf]) -> Result<System, String> {
    let build_options = BuildOptions { plugin_path: plugin_path.to_vec(), worker_exe: None };
    let mut system = wiring::build(Source::new(name, text), dir, &build_options).map_err(|d| d.to_string())?;
    // A study records nothing and talks to nothing.
    system.historians.clear();
    system.rerun = Default::default();
    system.zenoh = None;
    system.serial.clear();
    Ok(system)
}

/// The predictors of `system`: every `kfp` task, or the ones named.
fn wire(system: &System, options: &PredictionOptions) -> Result<Vec<Wired>, String> {
    let mut out = Vec::new();
    for (li, l) in system.loops.iter().enumerate() {
        for task in &l.tasks {
            let inst = &task.instance;
            let named = options.predictors.iter().any(|p| p == inst.name());
            if !(named || options.predictors.is_empty() && inst.library().name == "kfp") {
                continue;
            }
            if inst.library().name != "kfp" {
                return Err(format!("'{}' is a {} instance, not a kfp predictor", inst.name(), inst.library().name));
            }
            let ports = &inst.library().ports;
            let index = |role: Role, port: &str| {
                ports.iter().filter(|p| p.role == role).position(|p| p.name == port).ok_or_else(|| {
                    format!("'{}': the kfp plugin has no {} '{port}' (another version?)", inst.name(), role.name())
                })
            };
            let param = |port: &str| -> Result<f64, String> {
                let k = ports.iter().position(|p| p.name == port && p.role == Role::Parameter);
                let var = task.params.iter().find(|(i, _)| Some(*i) == k).map(|(_, v)| *v);
                var.map(|v| system.pool.data(v)[0]).ok_or_else(|| format!("'{}': no parameter '{port}'", inst.name()))
            };
            let u = task.inputs[index(Role::Input, "u")?];
            let reference = match &options.reference {
                Some(r) => system.pool.id(r).ok_or_else(|| format!("no variable '{r}' to compare with"))?,
                None => task.inputs[index(Role::Input, "y")?].var,
            };
            out.push(Wired {
                name: inst.name().to_string(),
                probe: Probe {
                    loop_index: li,
                    y_pred: task.outputs[index(Role::Output, "y_pred")?],
                    step: task.outputs[index(Role::Output, "step")?],
                    reference,
                    input: u.delayed.then_some(u.var),
                    delay: param("delay")? as usize,
                },
                r1: param("r1")?,
                r2: param("r2")?,
                n2: param("n2")? as usize,
            });
        }
    }
    for p in &options.predictors {
        if !out.iter().any(|w| w.name == *p) {
            return Err(format!("no kfp instance '{p}' in a loop"));
        }
    }
    if out.is_empty() {
        return Err("the config has no kfp instance in a loop: nothing to study".into());
    }
    Ok(out)
}

/// The values a run of one predictor set changes.
struct Edit {
    instance: String,
    delay: usize,
    n2: usize,
    r1: f64,
}

fn describe(edits: &[Edit]) -> String {
    edits.iter().map(|e| format!("{}.delay = {}, r1 = {}", e.instance, e.delay, e.r1)).collect::<Vec<_>>().join("; ")
}

/// The config with each edited instance's `params` changed.
fn with_edits(text: &str, edits: &[Edit]) -> Result<String, String> {
    let mut doc: toml::Table = text.parse().map_err(|e| format!("the config is not TOML: {e}"))?;
    let instances = doc.get_mut("instance").and_then(|v| v.as_array_mut()).ok_or("the config has no [[instance]]")?;
    for edit in edits {
        let inst = instances
            .iter_mut()
            .filter_map(|i| i.as_table_mut())
            .find(|t| t.get("name").and_then(|n| n.as_str()) == Some(&edit.instance))
            .ok_or_else(|| format!("no [[instance]] named '{}'", edit.instance))?;
        let params = inst
            .entry("params")
            .or_insert_with(|| toml::Value::Table(Default::default()))
            .as_table_mut()
            .ok_or_else(|| format!("'{}': params is not a table", edit.instance))?;
        params.insert("delay".into(), toml::Value::Integer(edit.delay as i64));
        params.insert("n2".into(), toml::Value::Integer(edit.n2 as i64));
        params.insert("r1".into(), toml::Value::Float(edit.r1));
    }
    toml::to_string(&doc).map_err(|e| format!("cannot write the edited config: {e}"))
}

/// Records each predictor's values after every tick of its loop.
struct Recorder {
    probes: Vec<Probe>,
    series: Rc<RefCell<Vec<Series>>>,
}

impl Observer for Recorder {
    fn on_tick(&mut self, event: &TickEvent<'_>, pool: &Pool) {
        let mut series = self.series.borrow_mut();
        for (s, p) in series.iter_mut().zip(&self.probes) {
            if event.loop_index != p.loop_index {
                continue;
            }
            s.y_pred.push(pool.data(p.y_pred)[0]);
            s.s_next.push(pool.data(p.step).get(p.delay).copied().unwrap_or(f64::NAN));
            s.reference.push(pool.data(p.reference)[0]);
            s.input.push(p.input.map_or(0.0, |v| pool.data(v)[0]));
        }
    }
}

/// One run of `system` to `until`, recording the predictors: their series, and the process
/// delay (`given`, or from the plant model variable at the end of the run).
fn record(
    system: System,
    wired: &[Wired],
    until: Duration,
    given: Option<usize>,
    plant_model: &str,
) -> Result<(Vec<Series>, usize), String> {
    let mut engine = Engine::new(system, None).map_err(|e| format!("{e:#}"))?;
    let series = Rc::new(RefCell::new((0..wired.len()).map(|_| Series::default()).collect::<Vec<_>>()));
    engine.add_observer(Box::new(Recorder { probes: wired.iter().map(|w| w.probe).collect(), series: series.clone() }));
    let report = engine.run(&RunOptions::simulated(until));
    if let Some(fault) = report.loops.iter().flat_map(|l| &l.faults).next() {
        return Err(format!("a task faulted, so the run says nothing about prediction: {fault}"));
    }
    let d = match given {
        Some(d) => d,
        None => delay_of_model(&engine.pool, plant_model)?,
    };
    drop(engine);
    let series = Rc::try_unwrap(series).map_err(|_| "the recorder outlived its run")?.into_inner();
    Ok((series, d))
}

/// d from the plant model z^-(d+1) B/A: its leading numerator zeros, less the hold's one.
fn delay_of_model(pool: &Pool, name: &str) -> Result<usize, String> {
    let tf = crate::analysis::transfer_function(pool, name)
        .map_err(|e| format!("{e} (give the process delay with --process-delay, or its model with --plant-model)"))?;
    tf.delay().checked_sub(1).ok_or_else(|| format!("'{name}' has no sample of delay, so it is not z^-(d+1) B/A"))
}

/// The error series of one predictor, reduced.
fn score(p: &Wired, s: &Series, d: usize, skip: usize) -> Result<PredictionRow, String> {
    let t_end = s.y_pred.len().saturating_sub(d + 1);
    if t_end <= skip {
        return Err(format!("'{}': the run is too short for a process delay of {d} after skipping {skip}", p.name));
    }
    let errors: Vec<f64> = (skip..t_end)
        .map(|t| {
            let correction = if p.probe.input.is_some() { s.s_next[t] * (s.input[t] - s.input[t - 1]) } else { 0.0 };
            s.y_pred[t] + correction - s.reference[t + d + 1]
        })
        .collect();
    let n = errors.len() as f64;
    let mean = errors.iter().sum::<f64>() / n;
    let variance = errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n;
    if !variance.is_finite() {
        return Err(format!("'{}': the prediction error is not finite", p.name));
    }
    Ok(PredictionRow {
        predictor: p.name.clone(),
        delay: p.probe.delay,
        r1: p.r1,
        r2: p.r2,
        samples: errors.len(),
        mean,
        variance,
    })
}
