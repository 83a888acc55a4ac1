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
//! - `filter_roots`: the roots of the steady MKFP's characteristic polynomial C' (the poles of
//!   its residual filter G_f) as R2/R1 varies ([`multicon_control::mkfp`], as the `kfp` ACT
//!   computes its `gf` output).
//! - `filter_response`: the magnitude of that G_f over frequency, one column per R2/R1.

use super::run::Recording;
use crate::chart::{Axis, Chart, Mark, Panel, Series, Style};
use crate::historian::Table;
use crate::locus::{LocusSpec, analyse, parse_grid};
use crate::study::prediction::{self, PredictionOptions, PredictionStudy};
use multicon_control::DiscreteTf;
use serde::Deserialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The kinds, as a table names them.
pub const KINDS: [&str; 4] = ["locus", "prediction", "filter_roots", "filter_response"];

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
    FilterRoots(FilterRootsParams),
    /// The same parameters as `filter_roots`.
    FilterResponse(FilterRootsParams),
}

/// `kind = "filter_roots"`: the model A y = z^-d̂ B u with the integrating disturbance ξ/(AΔ)
/// (eqs. 4.2.14–4.2.15), the steady Kalman filter at each R2/R1 of `ratios` (R1 = `r1`), and
/// the roots of C' = z^-N det(zI − Φ(I − LH)) and G_f's DC gain.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterRootsParams {
    /// a1..an of A = 1 + a1 z^-1 + ... (docs/adaptive.md); none when `estimated` gives them.
    #[serde(default)]
    pub a: Vec<f64>,
    /// b1..bn.
    #[serde(default)]
    pub b: Vec<f64>,
    /// Instead of `a` and `b`: the model an adaptive run had estimated at a time.
    #[serde(default)]
    pub estimated: Option<EstimatedModel>,
    /// The model delay d̂ beyond the hold.
    pub delay: usize,
    /// The noise vector ξ; none: the kfp's default [0, .., 0, 1].
    #[serde(default)]
    pub xi: Option<Vec<f64>>,
    #[serde(default = "unit")]
    pub r1: f64,
    /// R2/R1 at each row, increasing.
    #[serde(default)]
    pub ratios: Vec<f64>,
    /// The horizon j of G_f = F_j/C' whose DC gain is given; none: d̂ + 1.
    #[serde(default)]
    pub horizon: Option<usize>,
    /// `filter_response` only: beside the MKFP's, the least-squares predictor's G_f = F/T for
    /// each T = (1 − β z^-1)^order (eq. 4.2.32; Figs 4.1, 4.16).
    #[serde(default)]
    pub t_filters: Vec<TFilterSpec>,
}

/// A T-filter (1 − β z^-1)^order.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TFilterSpec {
    pub beta: Beta,
    pub order: usize,
}

/// β of a T-filter: a number, or "dominant", the largest root modulus of A (section 4.2.3's
/// guideline).
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum Beta {
    Value(f64),
    Named(String),
}

/// The largest T-filter order taken (T's coefficients grow as binomials).
const MAX_T_ORDER: usize = 12;

impl TFilterSpec {
    fn check(&self) -> Result<(), String> {
        match &self.beta {
            Beta::Value(b) if !(b.is_finite() && (0.0..1.0).contains(b)) => {
                return Err(format!(
                    "t_filters: beta = {b}: a number in [0, 1) (a stable T with T(1) ≠ 0), or \"dominant\""
                ));
            }
            Beta::Named(n) if n != "dominant" => {
                return Err(format!("t_filters: beta = \"{n}\": a number in [0, 1), or \"dominant\""));
            }
            _ => {}
        }
        if !(1..=MAX_T_ORDER).contains(&self.order) {
            return Err(format!("t_filters: order = {}: 1 to {MAX_T_ORDER}", self.order));
        }
        Ok(())
    }

    /// β, given A's dominant root modulus.
    fn beta(&self, dominant: f64) -> f64 {
        match self.beta {
            Beta::Value(b) => b,
            Beta::Named(_) => dominant,
        }
    }

    /// A column name: `t2_0_9` for (1 − 0.9 z^-1)^2, `t2_dominant`.
    fn column(&self) -> String {
        match &self.beta {
            Beta::Value(b) => {
                format!("t{}_{}", self.order, crate::study::prediction::short(*b).replace(['.', '-', '+'], "_"))
            }
            Beta::Named(n) => format!("t{}_{n}", self.order),
        }
    }
}

fn unit() -> f64 {
    1.0
}

/// A model an adaptive run has estimated: a config run in simulated time to `at`, then its
/// variables `a` and `b` read (an estimator's outputs; the thesis's Figs 4.15 and 4.20 draw the
/// filter of the model of the moment).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatedModel {
    /// In the configs folder.
    pub config: String,
    pub a: String,
    pub b: String,
    /// Run time, e.g. "2400s".
    pub at: String,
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
            "filter_roots" | "filter_response" => {
                let p: FilterRootsParams = params.try_into().map_err(|e| format!("{}: {e}", typed("parameters")))?;
                match &p.estimated {
                    Some(_) if !(p.a.is_empty() && p.b.is_empty()) => {
                        return Err(typed("a and b, or estimated: the model is given or estimated, not both"));
                    }
                    Some(e) => {
                        crate::duration::parse_duration(&e.at).map_err(|err| format!("{}: {err}", typed("at")))?;
                    }
                    None => check_model(&p.a, &p.b, !p.ratios.is_empty()).map_err(|e| typed(&e))?,
                }
                let n = p.a.len().max(p.b.len());
                if kind == "filter_roots" && !p.t_filters.is_empty() {
                    return Err(typed("t_filters: filter_response only (F/T's roots are T's)"));
                }
                for t in &p.t_filters {
                    t.check().map_err(|e| typed(&e))?;
                }
                let t_only = kind == "filter_response" && !p.t_filters.is_empty();
                if (p.ratios.is_empty() && !t_only) || p.ratios.iter().any(|r| !(r.is_finite() && *r > 0.0)) {
                    return Err(typed(if kind == "filter_roots" {
                        "ratios: positive numbers, one at least"
                    } else {
                        "ratios: positive numbers, one at least, or t_filters"
                    }));
                }
                if !p.ratios.windows(2).all(|w| w[0] < w[1]) {
                    return Err(typed("ratios: increasing"));
                }
                if !(p.r1.is_finite() && p.r1 > 0.0) {
                    return Err(typed("r1: a positive variance"));
                }
                if p.estimated.is_none() && p.xi.as_ref().is_some_and(|xi| xi.len() != n) {
                    return Err(typed(&format!("xi: {n} numbers, the model's order")));
                }
                if kind == "filter_roots" { Kind::FilterRoots(p) } else { Kind::FilterResponse(p) }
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
            Kind::FilterRoots(_) => "filter_roots",
            Kind::FilterResponse(_) => "filter_response",
        }
    }

    /// Its tables, the default (for rows that name none) first.
    pub fn tables(&self) -> &'static [&'static str] {
        match self.kind {
            Kind::Locus(_) => &["lambda"],
            Kind::Prediction(_) => &["variance", "mean", "offset"],
            Kind::FilterRoots(_) => &["ratio"],
            Kind::FilterResponse(_) => &["omega"],
        }
    }

    /// Its values.
    pub fn values(&self) -> &'static [&'static str] {
        match self.kind {
            Kind::Locus(_) => &["threshold", "crossings", "zeros"],
            Kind::Prediction(_) => &["best_delay", "best_ratio", "process_delay"],
            Kind::FilterRoots(_) => &["largest", "nonzero"],
            Kind::FilterResponse(_) => &["dominant"],
        }
    }

    /// The config it runs, if any (in the configs folder).
    pub fn config(&self) -> Option<&str> {
        match &self.kind {
            Kind::Locus(_) => None,
            Kind::FilterRoots(p) | Kind::FilterResponse(p) => p.estimated.as_ref().map(|e| e.config.as_str()),
            Kind::Prediction(p) => Some(&p.config),
        }
    }

    /// Compute it.
    pub fn run(&self, configs: &Path, plugin_path: &[PathBuf]) -> Result<Computed, String> {
        let started = Instant::now();
        let (tables, values, chart) = match &self.kind {
            Kind::Locus(p) => locus(p)?,
            Kind::Prediction(p) => study(p, configs, plugin_path)?,
            Kind::FilterRoots(p) => filter_roots(&with_model(p, configs, plugin_path)?)?,
            Kind::FilterResponse(p) => filter_response(&with_model(p, configs, plugin_path)?)?,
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

/// A root of C' counts as non-zero beyond this modulus: the delay chain's roots sit exactly at
/// the origin, and a computed multiple root there scatters at a radius near 1e-3 (as
/// numpy.roots shows too; docs/thesis-notes.md, Figs 4.7 and 4.8).
const ORIGIN: f64 = 0.01;

/// The steady G_f = F_j/C' at one R2/R1.
struct SteadyFilter {
    ratio: f64,
    f: Vec<f64>,
    c_prime: Vec<f64>,
    dc_gain: f64,
}

/// A model of numbers, with at least one non-zero b when the MKFP is to filter it (`needs_b`:
/// a T-filter's F/T depends on A alone).
fn check_model(a: &[f64], b: &[f64], needs_b: bool) -> Result<(), String> {
    if needs_b && (a.len().max(b.len()) == 0 || b.iter().all(|&b| b == 0.0)) {
        return Err("a and b: a model with at least one non-zero b".into());
    }
    if !needs_b && a.is_empty() {
        return Err("a: the model's A, one coefficient at least".into());
    }
    if let Some(bad) = a.iter().chain(b).find(|v| !v.is_finite()) {
        return Err(format!("a and b: {bad} is not a coefficient"));
    }
    Ok(())
}

/// `p` with its model: the one given, or the one its run had estimated by then.
fn with_model(p: &FilterRootsParams, configs: &Path, plugin_path: &[PathBuf]) -> Result<FilterRootsParams, String> {
    let Some(e) = &p.estimated else { return Ok(p.clone()) };
    let path = configs.join(&e.config);
    let text = std::fs::read_to_string(&path).map_err(|err| format!("{}: {err}", path.display()))?;
    let system = prediction::quiet_system(&e.config, &text, configs, plugin_path)?;
    let at = crate::duration::parse_duration(&e.at)?;
    let mut engine = crate::engine::Engine::new(system, None).map_err(|err| format!("{}: {err:#}", e.config))?;
    engine.run(&crate::engine::RunOptions::simulated(at));
    let read = |name: &str| {
        let id = engine.pool.id(name).ok_or_else(|| format!("{}: no variable '{name}'", e.config))?;
        Ok::<_, String>(engine.pool.data(id).to_vec())
    };
    let (a, b) = (read(&e.a)?, read(&e.b)?);
    check_model(&a, &b, !p.ratios.is_empty())
        .map_err(|err| format!("{} at {}: the estimate's {err}", e.config, e.at))?;
    if p.xi.as_ref().is_some_and(|xi| xi.len() != a.len().max(b.len())) {
        return Err(format!("xi: {} numbers, the estimated model's order", a.len().max(b.len())));
    }
    Ok(FilterRootsParams { a, b, estimated: None, ..p.clone() })
}

/// The steady G_f at each R2/R1 of `p`.
fn residual_filters(p: &FilterRootsParams) -> Result<Vec<SteadyFilter>, String> {
    use multicon_control::mkfp::{Mkfp, MkfpModel, ResidualFilter};
    if p.ratios.is_empty() {
        return Ok(Vec::new());
    }
    let n = p.a.len().max(p.b.len());
    let mut model = MkfpModel::new(n, p.delay);
    let pad = |v: &[f64]| v.iter().copied().chain(std::iter::repeat(0.0)).take(n).collect::<Vec<f64>>();
    model.set_a(&pad(&p.a));
    model.set_b(&pad(&p.b));
    model.set_xi(p.xi.as_deref().unwrap_or(&MkfpModel::default_xi(n)));
    let horizon = p.horizon.unwrap_or(p.delay + 1);
    let mut gf = ResidualFilter::new(&model, horizon.max(p.delay + 1)).map_err(|e| e.to_string())?;
    let mut dare = multicon_control::Dare::new(model.states());
    p.ratios
        .iter()
        .map(|&ratio| {
            let mut f = Mkfp::new(model.clone(), 1.0);
            f.use_steady_state(&mut dare, p.r1, p.r1 * ratio).map_err(|e| format!("R2/R1 = {ratio}: {e}"))?;
            gf.compute(&model, f.gain(), horizon).map_err(|e| format!("R2/R1 = {ratio}: {e}"))?;
            Ok(SteadyFilter {
                ratio,
                f: gf.numerator().to_vec(),
                c_prime: gf.c_prime().to_vec(),
                dc_gain: gf.dc_gain(),
            })
        })
        .collect()
}

/// A column name for a ratio: `r_2_4` for 2.4.
fn ratio_column(ratio: f64) -> String {
    format!("r_{}", crate::study::prediction::short(ratio).replace(['.', '-', '+'], "_"))
}

fn filter_response(p: &FilterRootsParams) -> Result<Output, String> {
    const POINTS: usize = 181;
    let mut named: Vec<(String, String, DiscreteTf)> = Vec::new();
    for s in residual_filters(p)? {
        let tf = DiscreteTf::new(&s.f, &s.c_prime, 0, 1.0).map_err(|e| format!("R2/R1 = {}: {e}", s.ratio))?;
        named.push((ratio_column(s.ratio), format!("R2/R1 = {}", crate::study::prediction::short(s.ratio)), tf));
    }
    let dominant = dominant_root(&p.a)?;
    for spec in &p.t_filters {
        let beta = spec.beta(dominant);
        let t = (0..spec.order).fold(vec![1.0], |t, _| multicon_control::poly::mul(&t, &[1.0, -beta]));
        let f =
            multicon_control::t_filter_residual(&p.a, &t, p.delay).map_err(|e| format!("{}: {e}", spec.column()))?;
        let tf = DiscreteTf::new(&f, &t, 0, 1.0).map_err(|e| format!("{}: {e}", spec.column()))?;
        let power = if spec.order == 1 { String::new() } else { format!("^{}", spec.order) };
        let label = format!("T = (1 - {}z^-1){power}", crate::study::prediction::short(beta));
        named.push((spec.column(), label, tf));
    }
    let omegas = frequency_grid(POINTS);
    let rows: Vec<Vec<f64>> = omegas
        .iter()
        .map(|&w| std::iter::once(w).chain(named.iter().map(|(_, _, g)| g.response_at(w).norm())).collect())
        .collect();
    let header = std::iter::once("omega".to_string()).chain(named.iter().map(|(c, _, _)| c.clone())).collect();
    let series = named
        .iter()
        .enumerate()
        .map(|(i, (_, label, _))| Series {
            label: label.clone(),
            points: rows.iter().map(|r| (r[0], r[i + 1])).collect(),
            style: Style::Line,
        })
        .collect();
    let panel = Panel::new(Axis::new("ω", "rad/sample"), Axis::new("|G_f(e^jω)|", ""), series);
    let chart = Chart::stacked("", 1100, 480, vec![panel]);
    let units = HashMap::from([("omega".to_string(), "rad/sample".to_string())]);
    let values = vec![("dominant".to_string(), Ok(dominant), String::new())];
    Ok((vec![("omega", keyed("omega", header, rows, units))], values, chart))
}

/// `points` frequencies evenly from 0 to π, and between 0 and the first of them six more,
/// halving: a slow T-filter's peak lies below π/180 (Fig. 4.1b's β = 0.99 peaks at 0.009).
fn frequency_grid(points: usize) -> Vec<f64> {
    let step = std::f64::consts::PI / (points - 1) as f64;
    let fine = (1..=6).rev().map(|k| step / f64::from(1u32 << k));
    let even = (0..points).map(|k| step * k as f64);
    let mut grid: Vec<f64> = even.clone().take(1).chain(fine).chain(even.skip(1)).collect();
    grid.dedup();
    grid
}

/// The largest root modulus of A = 1 + a1 z^-1 + ... (its slowest mode).
fn dominant_root(a: &[f64]) -> Result<f64, String> {
    let desc: Vec<f64> = std::iter::once(1.0).chain(a.iter().copied()).collect();
    let roots = multicon_control::poly::roots(&desc).map_err(|e| format!("the roots of A: {e}"))?;
    Ok(roots.iter().map(|r| r.norm()).fold(0.0, f64::max))
}

fn filter_roots(p: &FilterRootsParams) -> Result<Output, String> {
    let filters = residual_filters(p)?;
    let mut rows = Vec::new();
    let mut roots_by_ratio = Vec::new();
    for SteadyFilter { ratio, c_prime, dc_gain: dc, .. } in filters {
        let roots = multicon_control::poly::roots(&c_prime).map_err(|e| format!("R2/R1 = {ratio}: {e}"))?;
        let top = roots.iter().copied().filter(|z| z.im >= 0.0).max_by(|x, y| x.norm().total_cmp(&y.norm()));
        let top = top.unwrap_or_default();
        let nonzero = roots.iter().filter(|z| z.norm() > ORIGIN).count();
        rows.push(vec![ratio, top.norm(), top.re, top.im, nonzero as f64, dc]);
        roots_by_ratio.push((ratio, roots));
    }
    let largest = rows.iter().map(|r| r[1]).fold(0.0, f64::max);
    let nonzero = rows.iter().map(|r| r[4]).fold(0.0, f64::max);
    let header = ["ratio", "largest", "re", "im", "nonzero", "gf_dc"].map(String::from).to_vec();
    let values = vec![("largest".into(), Ok(largest), String::new()), ("nonzero".into(), Ok(nonzero), String::new())];
    let chart = filter_roots_chart(&roots_by_ratio, &rows);
    Ok((vec![("ratio", keyed("ratio", header, rows, HashMap::new()))], values, chart))
}

/// The roots of C' in the z-plane, one marker series per decade of R2/R1, and the largest
/// modulus against R2/R1.
fn filter_roots_chart(roots: &[(f64, Vec<multicon_control::Complex<f64>>)], rows: &[Vec<f64>]) -> Chart {
    let mut decades: Vec<Series> = Vec::new();
    for (ratio, zs) in roots {
        let decade = ratio.log10().floor() as i32;
        let label = format!("R2/R1 1e{decade}–1e{}", decade + 1);
        let points = zs.iter().filter(|z| z.norm() > ORIGIN).map(|z| (z.re, z.im));
        match decades.iter_mut().find(|s| s.label == label) {
            Some(s) => s.points.extend(points),
            None => decades.push(Series { label, points: points.collect(), style: Style::Markers }),
        }
    }
    let square = |label: &str| Axis { range: Some((-1.05, 1.05)), ..Axis::new(label, "") };
    let mut plane = Panel::new(square("Re z"), square("Im z"), decades);
    plane.unit_circle = true;
    let largest: Vec<(f64, f64)> = rows.iter().map(|r| (r[0].log10(), r[1])).collect();
    let modulus = Panel::new(
        Axis::new("log10 R2/R1", ""),
        Axis { range: Some((0.0, 1.05)), ..Axis::new("largest |root| of C'", "") },
        vec![Series { label: "largest |root|".into(), points: largest, style: Style::LineAndMarkers }],
    );
    Chart::stacked("", 1100, 900, vec![plane, modulus])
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
