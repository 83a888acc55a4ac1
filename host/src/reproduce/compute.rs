//! `[[compute]]`: a figure that is not a recorded run but a computation (a root locus, a study
//! of many runs). Each kind calls the library's one implementation (the same code as its
//! command), and gives
//!
//! - **tables**: columns of numbers with a key column (λ, the model delay) that rows measure as
//!   they measure a run's historian, their windows in the key's values;
//! - **values**: single numbers (a threshold, the best model delay) that a row names with
//!   `value = "..."`;
//! - **a chart**: its own drawing, which a `kind = "computed"` plot shows.
//!
//! The kinds (`configs/claims/README.md` lists their parameters):
//!
//! - `locus`: the zeros of RAC's augmented process as Q = λΔ/Qd grows
//!   ([`crate::locus`], `multicon locus`).
//! - `prediction`: the MKFP's prediction-error variance against the model delay
//!   ([`crate::study::prediction`], `multicon study prediction`).

use super::run::Recording;
use crate::chart::{Axis, Chart, Mark, Panel, Series, Style};
use crate::historian::Table;
use crate::locus::{LocusSpec, analyse, parse_grid};
use crate::study::prediction::{self, PredictionOptions, PredictionStudy};
use serde::Deserialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The kinds, as a table names them.
pub const KINDS: [&str; 2] = ["locus", "prediction"];

/// A `[[compute]]` section, checked.
#[derive(Debug, Clone)]
pub struct Compute {
    /// How rows and plots refer to it.
    pub name: String,
    /// What it is, for the report.
    pub what: String,
    pub kind: Kind,
}

/// A computation and its parameters.
#[derive(Debug, Clone)]
pub enum Kind {
    Locus(LocusParams),
    Prediction(PredictionParams),
}

/// `kind = "locus"`: as `multicon locus`, the process `A y = B U(t−1−delay)`, the RAC's model
/// delay, P = Pn/Pd and Q = λΔ/Qd over a grid of λ.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocusParams {
    /// B, ascending (docs/adaptive.md).
    pub num: Vec<f64>,
    /// A, its leading 1 included.
    pub den: Vec<f64>,
    /// The process's delay beyond the hold.
    #[serde(default)]
    pub delay: usize,
    /// The RAC's `delay` parameter.
    #[serde(default)]
    pub model_delay: usize,
    #[serde(default = "one")]
    pub p_num: Vec<f64>,
    #[serde(default = "one")]
    pub p_den: Vec<f64>,
    #[serde(default = "one")]
    pub q_den: Vec<f64>,
    /// `start:stop:step`.
    pub lambda: String,
}

fn one() -> Vec<f64> {
    vec![1.0]
}

/// `kind = "prediction"`: as `multicon study prediction`, a config's `kfp` predictors scored
/// against the process output at each model delay.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PredictionParams {
    /// In the configs folder.
    pub config: String,
    /// `1..12` or `1,6`; none: each predictor's own.
    #[serde(default)]
    pub delays: Option<String>,
    /// The variable to compare with; none: each predictor's `y`.
    #[serde(default)]
    pub reference: Option<String>,
    /// The process delay d; none: from the plant's model.
    #[serde(default)]
    pub process_delay: Option<usize>,
    /// How long each run lasts (e.g. "40000s"); none: the config's.
    #[serde(default)]
    pub until: Option<String>,
}

impl Compute {
    /// Check a section: its kind and the kind's parameters.
    pub fn parse(name: String, what: String, kind: &str, params: toml::Table) -> Result<Compute, String> {
        let typed = |what: &str| format!("kind = \"{kind}\" ({what})");
        let kind = match kind {
            "locus" => {
                let p: LocusParams = params.try_into().map_err(|e| format!("{}: {e}", typed("parameters")))?;
                parse_grid(&p.lambda).map_err(|e| format!("{}: {e}", typed("lambda")))?;
                Kind::Locus(p)
            }
            "prediction" => {
                let p: PredictionParams = params.try_into().map_err(|e| format!("{}: {e}", typed("parameters")))?;
                if let Some(d) = &p.delays {
                    prediction::parse_delays(d).map_err(|e| format!("{}: {e}", typed("delays")))?;
                }
                if let Some(u) = &p.until {
                    crate::duration::parse_duration(u).map_err(|e| format!("{}: {e}", typed("until")))?;
                }
                Kind::Prediction(p)
            }
            other => return Err(format!("unknown kind '{other}' (known: {})", KINDS.join(", "))),
        };
        Ok(Compute { name, what, kind })
    }

    /// The kind's name.
    pub fn kind_name(&self) -> &'static str {
        match self.kind {
            Kind::Locus(_) => "locus",
            Kind::Prediction(_) => "prediction",
        }
    }

    /// Its tables, the default (for rows that name none) first.
    pub fn tables(&self) -> &'static [&'static str] {
        match self.kind {
            Kind::Locus(_) => &["lambda"],
            Kind::Prediction(_) => &["variance", "mean", "offset"],
        }
    }

    /// Its values.
    pub fn values(&self) -> &'static [&'static str] {
        match self.kind {
            Kind::Locus(_) => &["threshold", "crossings", "zeros"],
            Kind::Prediction(_) => &["best_delay", "best_ratio", "process_delay"],
        }
    }

    /// The config it runs, if any (in the configs folder).
    pub fn config(&self) -> Option<&str> {
        match &self.kind {
            Kind::Locus(_) => None,
            Kind::Prediction(p) => Some(&p.config),
        }
    }

    /// Compute it.
    pub fn run(&self, configs: &Path, plugin_path: &[PathBuf]) -> Result<Computed, String> {
        let started = Instant::now();
        let (tables, values, chart) = match &self.kind {
            Kind::Locus(p) => locus(p)?,
            Kind::Prediction(p) => study(p, configs, plugin_path)?,
        };
        let tables = tables.into_iter().map(|(name, r)| (name.to_string(), r.named(&self.name))).collect();
        Ok(Computed { compute: self.clone(), tables, values, chart, wall: started.elapsed() })
    }
}

/// A computation's result.
#[derive(Debug, Clone)]
pub struct Computed {
    pub compute: Compute,
    /// (name, table), in [`Compute::tables`]' order; windows select rows by the key column.
    pub tables: Vec<(String, Recording)>,
    /// (name, value or why there is none, unit).
    pub values: Vec<(String, Result<f64, String>, String)>,
    /// Its drawing, untitled.
    pub chart: Chart,
    pub wall: Duration,
}

impl Computed {
    /// The table `name`, or the default one.
    pub fn table(&self, name: Option<&str>) -> Result<&Recording, String> {
        let name = name.unwrap_or(self.compute.tables()[0]);
        self.tables.iter().find(|(n, _)| n == name).map(|(_, t)| t).ok_or_else(|| {
            format!("'{}' has no table '{name}' (tables: {})", self.compute.name, self.compute.tables().join(", "))
        })
    }

    /// The value `name` and its unit.
    pub fn value(&self, name: &str) -> Result<(Result<f64, String>, String), String> {
        self.values.iter().find(|(n, _, _)| n == name).map(|(_, v, u)| (v.clone(), u.clone())).ok_or_else(|| {
            format!("'{}' has no value '{name}' (values: {})", self.compute.name, self.compute.values().join(", "))
        })
    }
}

type Output = (Vec<(&'static str, Recording)>, Vec<(String, Result<f64, String>, String)>, Chart);

fn keyed(key: &str, header: Vec<String>, rows: Vec<Vec<f64>>, units: HashMap<String, String>) -> Recording {
    Recording::keyed(Table { header, rows }, units, key)
}

fn locus(p: &LocusParams) -> Result<Output, String> {
    let spec = LocusSpec {
        b: p.num.clone(),
        a: p.den.clone(),
        delay: p.delay,
        model_delay: p.model_delay,
        p_num: p.p_num.clone(),
        p_den: p.p_den.clone(),
        q_den: p.q_den.clone(),
        lambda: parse_grid(&p.lambda)?,
    };
    let report = analyse(spec)?;
    let finite = |z: &Option<Vec<multicon_control::Complex<f64>>>| z.as_ref().map_or(f64::NAN, |z| z.len() as f64);
    let rows = report.points.iter().map(|q| vec![q.lambda, q.max_modulus, finite(&q.zeros)]).collect();
    let header = ["lambda", "largest", "zeros"].map(String::from).to_vec();
    let table = keyed("lambda", header, rows, HashMap::new());
    let end = report.points.last().map(|q| finite(&q.zeros)).unwrap_or(f64::NAN);
    let last = report.spec.lambda[report.spec.lambda.len() - 1];
    let threshold =
        report.threshold.ok_or_else(|| format!("no threshold on this range: a zero is unstable at λ = {last}"));
    let values = vec![
        ("threshold".into(), threshold, String::new()),
        ("crossings".into(), Ok(report.crossings.len() as f64), String::new()),
        ("zeros".into(), Ok(end), String::new()),
    ];
    let chart = report.chart("");
    Ok((vec![("lambda", table)], values, chart))
}

fn study(p: &PredictionParams, configs: &Path, plugin_path: &[PathBuf]) -> Result<Output, String> {
    let options = PredictionOptions {
        delays: p.delays.as_deref().map(prediction::parse_delays).transpose()?,
        reference: p.reference.clone(),
        process_delay: p.process_delay,
        until: p.until.as_deref().map(crate::duration::parse_duration).transpose()?,
        plugin_path: plugin_path.to_vec(),
        ..PredictionOptions::default()
    };
    let config = configs.join(&p.config);
    let s = prediction::run(&config, &options).map_err(|e| format!("{}: {e}", config.display()))?;
    let tables = vec![
        ("variance", by_delay(&s, |r| r.variance)),
        ("mean", by_delay(&s, |r| r.mean)),
        ("offset", by_delay(&s, |r| r.mean / r.variance.sqrt())),
    ];
    let best = s.best().ok_or("the study has no rows")?;
    let values = vec![
        ("best_delay".into(), Ok(best.delay as f64), "samples".into()),
        ("best_ratio".into(), Ok(best.ratio()), String::new()),
        ("process_delay".into(), Ok(s.process_delay as f64), "samples".into()),
    ];
    Ok((tables, values, study_chart(&s)))
}

/// One row per model delay, one column per predictor (named as its instance).
fn by_delay(s: &PredictionStudy, f: impl Fn(&prediction::PredictionRow) -> f64) -> Recording {
    let mut predictors: Vec<&str> = Vec::new();
    let mut delays: Vec<usize> = Vec::new();
    for r in &s.rows {
        if !predictors.contains(&r.predictor.as_str()) {
            predictors.push(&r.predictor);
        }
        if !delays.contains(&r.delay) {
            delays.push(r.delay);
        }
    }
    delays.sort_unstable();
    let rows = delays
        .iter()
        .map(|&d| {
            let mut row = vec![d as f64];
            row.extend(predictors.iter().map(|p| s.row(p, d).map_or(f64::NAN, &f)));
            row
        })
        .collect();
    let header = std::iter::once("delay").chain(predictors.iter().copied()).map(String::from).collect();
    keyed("delay", header, rows, HashMap::from([("delay".into(), "samples".into())]))
}

/// The variance against the model delay, one line per predictor, the process delay marked.
fn study_chart(s: &PredictionStudy) -> Chart {
    let table = by_delay(s, |r| r.variance);
    let series = table.table.header[1..]
        .iter()
        .map(|p| {
            let ratio = s.rows.iter().find(|r| r.predictor == *p).map(|r| r.ratio()).unwrap_or(f64::NAN);
            let points = s.rows.iter().filter(|r| r.predictor == *p).map(|r| (r.delay as f64, r.variance)).collect();
            Series {
                label: format!("R2/R1 = {} ({p})", prediction::short(ratio)),
                points,
                style: Style::LineAndMarkers,
            }
        })
        .collect();
    // No combining accents in a chart (its text is not shaped): d^ for d̂.
    let what = if s.input_known { "Ŷ(t+d^+1|t)" } else { "y_pred(t)" };
    let y = Axis::new(format!("variance of {what} − {}(t+d+1)", s.reference), "");
    let x = Axis { discrete: true, ..Axis::new("model delay d^", "samples") };
    let mut panel = Panel::new(x, y, series);
    panel.marks.push(Mark { x: s.process_delay as f64, label: format!("process delay d = {}", s.process_delay) });
    Chart::stacked("", 1100, 420, vec![panel])
}
