//! The figures the report knows: one TOML file per entry in `configs/claims/` (its name is the
//! entry's, e.g. `fig2_8`), read alike by `multicon reproduce` and the scenario tests. The format
//! is described in `configs/claims/README.md`. Loading checks everything that does not need the
//! run itself: measures and their parameters, relations, references between rows, the runs and
//! computations named by rows and plots, the computations' kinds and parameters, the plot
//! descriptions.

use super::compute::Compute;
use super::measures::{Measure, Params};
use super::relation::Expectation;
use super::signal::Signal;
use serde::Deserialize;
use std::collections::HashSet;
use std::path::{Path, PathBuf};

/// The folder of the claims tables, inside the configs folder.
pub const CLAIMS_DIR: &str = "claims";

/// Every entry, in name order.
#[derive(Debug, Clone)]
pub struct Catalogue {
    /// The configs folder the entries' runs are found in.
    pub configs: PathBuf,
    pub entries: Vec<Entry>,
}

/// One entry: thesis figures redrawn from one or more runs, with their claims.
#[derive(Debug, Clone)]
pub struct Entry {
    /// The file's stem, e.g. `fig2_8`.
    pub name: String,
    /// The claims table's path.
    pub file: PathBuf,
    pub figure: FigureSection,
    pub runs: Vec<RunSection>,
    /// `[[compute]]`s: computed figures (a root locus, a study).
    pub computes: Vec<Compute>,
    pub setup: Vec<Row>,
    pub claims: Vec<Row>,
    pub plots: Vec<Plot>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct EntryFile {
    figure: FigureSection,
    #[serde(default)]
    run: Vec<RunSection>,
    #[serde(default)]
    compute: Vec<ComputeSection>,
    #[serde(default)]
    setup: Vec<RowSection>,
    #[serde(default)]
    claim: Vec<RowSection>,
    #[serde(default)]
    plot: Vec<PlotSection>,
}

/// `[figure]`: what the thesis shows and says.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FigureSection {
    /// The thesis's figure numbers, e.g. ["3.4", "3.5"].
    pub numbers: Vec<String>,
    /// Their captions, quoted, one per number.
    pub captions: Vec<String>,
    /// The thesis section the figures are discussed in.
    pub section: String,
    /// The thesis's words about the figures, quoted.
    pub says: String,
    /// The ACT plugins the figures stand for: without them the entry is "ACT not built yet".
    pub acts: Vec<String>,
    /// The `docs/thesis-notes.md` heading about the figures' reproduction, if any.
    #[serde(default)]
    pub note: Option<String>,
}

/// `[[run]]`: a config to run for the entry.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    pub name: String,
    /// File name in the configs folder.
    pub config: String,
    /// What the run is, for the report (e.g. "dead-zone on").
    #[serde(default)]
    pub what: String,
    /// Rows the historian must record (its duration over its period): windows rely on it.
    #[serde(default)]
    pub samples: Option<usize>,
    /// Whether a task is expected to fault (the thesis's controller "blows up"); a fault that is
    /// not expected fails the entry's setup.
    #[serde(default)]
    pub faults_expected: bool,
}

/// `[[compute]]`: its name, kind and what it is; the rest are the kind's parameters.
#[derive(Debug, Clone, Deserialize)]
struct ComputeSection {
    name: String,
    kind: String,
    #[serde(default)]
    what: String,
    #[serde(flatten)]
    params: toml::Table,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RowSection {
    #[serde(default)]
    name: Option<String>,
    label: String,
    #[serde(default)]
    says: Option<String>,
    #[serde(default)]
    run: Option<String>,
    #[serde(default)]
    table: Option<String>,
    #[serde(default)]
    value: Option<String>,
    #[serde(default)]
    signal: Option<String>,
    #[serde(default)]
    window: Option<[f64; 2]>,
    #[serde(default)]
    measure: Option<String>,
    #[serde(default)]
    step: Option<f64>,
    #[serde(default)]
    noise: Option<f64>,
    #[serde(default)]
    band: Option<f64>,
    #[serde(default)]
    chunk: Option<usize>,
    #[serde(default)]
    tail: Option<usize>,
    #[serde(default)]
    limits: Option<[f64; 2]>,
    #[serde(default)]
    expect: Option<String>,
    #[serde(default)]
    why: Option<String>,
    #[serde(default)]
    differs: Option<String>,
}

/// A row of a claims table, checked: a measure of a signal over a window of a run (or of a
/// computation's table), or a computation's value, and what it is expected to be. Setup rows
/// check that the run is the one the windows were chosen for.
#[derive(Debug, Clone)]
pub struct Row {
    /// How other rows and plots refer to it (none: it is not referred to).
    pub name: Option<String>,
    /// What is measured, for the report.
    pub label: String,
    /// The thesis's words the row tests, quoted.
    pub says: Option<String>,
    /// The `[[run]]` or `[[compute]]` it reads.
    pub run: String,
    pub quantity: Quantity,
    pub expect: Option<Expectation>,
    /// Why the expectation sits where it does.
    pub why: Option<String>,
    /// The `docs/thesis-notes.md` heading that explains how this differs from the thesis.
    pub differs: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
enum PlotSection {
    Time {
        file: String,
        title: String,
        #[serde(default)]
        run: Option<String>,
        #[serde(default)]
        window: Option<[usize; 2]>,
        #[serde(default)]
        marks: Vec<MarkSection>,
        panel: Vec<PanelSection>,
    },
    Measures {
        file: String,
        title: String,
        x_label: String,
        #[serde(default)]
        x_unit: String,
        y_label: String,
        series: Vec<PointsSection>,
    },
    Computed {
        file: String,
        title: String,
        compute: String,
    },
    Compare {
        file: String,
        title: String,
        computes: Vec<CompareSection>,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CompareSection {
    compute: String,
    label: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct MarkSection {
    at: f64,
    label: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PanelSection {
    label: String,
    #[serde(default)]
    y_range: Option<[f64; 2]>,
    series: Vec<SeriesSection>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum SeriesSection {
    Signal(String),
    Labelled { signal: String, label: String },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PointsSection {
    label: String,
    /// `[x, "row name"]` pairs.
    points: Vec<(f64, String)>,
}

/// A chart to draw for an entry.
#[derive(Debug, Clone)]
pub enum Plot {
    /// Recorded signals against the sample index, panels stacked.
    Time {
        file: String,
        title: String,
        run: String,
        window: Option<(usize, usize)>,
        marks: Vec<(f64, String)>,
        panels: Vec<TimePanel>,
    },
    /// Rows' measured values against an x the table gives (e.g. the thermocouple).
    Measures { file: String, title: String, x_label: String, x_unit: String, y_label: String, series: Vec<PointSeries> },
    /// A computation's own chart (a root locus, a study's curves).
    Computed { file: String, title: String, compute: String },
    /// Computations of one kind side by side, series by series: a panel per series of the
    /// first one's chart (one R2/R1), holding that series of each, labelled (computation, label).
    Compare { file: String, title: String, computes: Vec<(String, String)> },
}

impl Plot {
    /// The PNG's file name.
    pub fn file(&self) -> &str {
        match self {
            Plot::Time { file, .. }
            | Plot::Measures { file, .. }
            | Plot::Computed { file, .. }
            | Plot::Compare { file, .. } => file,
        }
    }
}

/// What a row measures.
#[derive(Debug, Clone)]
pub enum Quantity {
    /// A measure of a signal over a window: of a run's historian (samples `window.0..window.1`),
    /// or of a computation's table (`table`, or its first; the rows whose key lies in the window).
    Measured { table: Option<String>, signal: Signal, window: (f64, f64), measure: Measure },
    /// A computation's value.
    Value(String),
}

#[derive(Debug, Clone)]
pub struct TimePanel {
    pub label: String,
    /// The y axis's range, when not the data's (a zoom: what lies outside is not drawn).
    pub y_range: Option<(f64, f64)>,
    /// (signal, legend label).
    pub series: Vec<(Signal, String)>,
}

#[derive(Debug, Clone)]
pub struct PointSeries {
    pub label: String,
    /// (x, row name).
    pub points: Vec<(f64, String)>,
}

impl Catalogue {
    /// Read every `*.toml` in `configs/claims/`.
    pub fn load(configs: &Path) -> Result<Catalogue, String> {
        let dir = configs.join(CLAIMS_DIR);
        let listing = std::fs::read_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let files: Vec<PathBuf> =
            listing.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "toml")).collect();
        let mut entries = files.iter().map(|f| Entry::load(f)).collect::<Result<Vec<_>, _>>()?;
        // In the thesis's order: by chapter, then figure (3.9 before 3.22).
        entries.sort_by_key(|e| figure_key(&e.figure.numbers[0]));
        let mut numbers = HashSet::new();
        for e in &entries {
            for n in &e.figure.numbers {
                if !numbers.insert(n.clone()) {
                    return Err(format!("{}: Fig. {n} is also in another entry", e.file.display()));
                }
            }
        }
        Ok(Catalogue { configs: configs.to_path_buf(), entries })
    }

    /// The entry a command-line name stands for: its name (`fig2_8`), or one of its thesis
    /// figures (`2.8`, `fig2.8`, `Fig. 2.8`).
    pub fn find(&self, name: &str) -> Option<&Entry> {
        let number = name.trim().trim_start_matches(['F', 'f']).trim_start_matches("ig").trim_start_matches('.').trim();
        self.entries.iter().find(|e| e.name == name || e.figure.numbers.iter().any(|n| n == number))
    }

    /// "fig2_1 (Fig. 2.1), ..." for an error that lists the known names.
    pub fn known(&self) -> String {
        let names: Vec<String> =
            self.entries.iter().map(|e| format!("{} (Fig. {})", e.name, e.figure.numbers.join(", "))).collect();
        names.join(", ")
    }
}

/// "3.22" as (3, 22), for ordering.
fn figure_key(number: &str) -> Vec<u32> {
    number.split('.').map(|part| part.trim_end_matches(char::is_alphabetic).parse().unwrap_or(u32::MAX)).collect()
}

impl Entry {
    /// Read and check one claims table.
    pub fn load(file: &Path) -> Result<Entry, String> {
        let at = |e: String| format!("{}: {e}", file.display());
        let text = std::fs::read_to_string(file).map_err(|e| at(e.to_string()))?;
        let parsed: EntryFile = toml::from_str(&text).map_err(|e| at(e.to_string()))?;
        let name = file.file_stem().and_then(|s| s.to_str()).ok_or_else(|| at("no file name".into()))?.to_string();
        Entry::check(name, file.to_path_buf(), parsed).map_err(at)
    }

    fn check(name: String, file: PathBuf, parsed: EntryFile) -> Result<Entry, String> {
        let EntryFile { figure, run: runs, compute, setup, claim, plot } = parsed;
        if figure.numbers.is_empty() || figure.numbers.len() != figure.captions.len() {
            return Err("[figure]: give one caption per figure number".into());
        }
        if runs.is_empty() && compute.is_empty() {
            return Err("no [[run]] or [[compute]]: an entry runs a config or computes something".into());
        }
        let computes = compute
            .into_iter()
            .map(|c| {
                let what = format!("[[compute]] '{}'", c.name);
                Compute::parse(c.name, c.what, &c.kind, c.params).map_err(|e| format!("{what}: {e}"))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut sources = HashSet::new();
        for n in runs.iter().map(|r| &r.name).chain(computes.iter().map(|c| &c.name)) {
            if !sources.insert(n.as_str()) {
                return Err(format!("'{n}' names two [[run]]s or [[compute]]s"));
            }
        }
        // Rows and plots that name nothing read the one [[run]] (or, without runs, the one [[compute]]).
        let only = match (runs.as_slice(), computes.as_slice()) {
            ([one], _) => Some(one.name.clone()),
            ([], [one]) => Some(one.name.clone()),
            _ => None,
        };
        let run_of = |given: &Option<String>, what: &str| -> Result<String, String> {
            match (given, &only) {
                (Some(r), _) if sources.contains(r.as_str()) => Ok(r.clone()),
                (Some(r), _) => Err(format!("{what}: no [[run]] or [[compute]] named '{r}'")),
                (None, Some(one)) => Ok(one.clone()),
                (None, None) => Err(format!(
                    "{what}: say which run (`run = ...`): the entry has {} runs and {} computations",
                    runs.len(),
                    computes.len()
                )),
            }
        };
        let compute_of = |run: &str| computes.iter().find(|c| c.name == run);
        let rows = |sections: Vec<RowSection>, kind: &str| -> Result<Vec<Row>, String> {
            sections
                .into_iter()
                .enumerate()
                .map(|(i, s)| {
                    let what = format!("[[{kind}]] {} ('{}')", i + 1, s.label);
                    let run = run_of(&s.run, &what)?;
                    Row::check(s, run.clone(), compute_of(&run)).map_err(|e| format!("{what}: {e}"))
                })
                .collect()
        };
        let (setup, claims) = (rows(setup, "setup")?, rows(claim, "claim")?);
        let mut names = HashSet::new();
        for row in setup.iter().chain(&claims) {
            if let Some(n) = &row.name
                && !names.insert(n.as_str())
            {
                return Err(format!("row name '{n}' is given twice"));
            }
        }
        let kinds = setup
            .iter()
            .enumerate()
            .map(|(i, r)| ("setup", i, r))
            .chain(claims.iter().enumerate().map(|(i, r)| ("claim", i, r)));
        for (kind, i, row) in kinds {
            if let Some(r) = row.expect.iter().flat_map(Expectation::references).find(|r| !names.contains(r)) {
                return Err(format!(
                    "[[{kind}]] {} ('{}'): expect refers to '{r}', which no row is named",
                    i + 1,
                    row.label
                ));
            }
        }
        let mut files = HashSet::new();
        let plots = plot
            .into_iter()
            .map(|p| {
                let plot = check_plot(p, &run_of, &names, &compute_of)?;
                if !plot.file().ends_with(".png") || plot.file().contains('/') || !files.insert(plot.file().to_string())
                {
                    return Err(format!("[[plot]] file '{}': a file name ending in .png, once per entry", plot.file()));
                }
                Ok(plot)
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(Entry { name, file, figure, runs, computes, setup, claims, plots })
    }

    /// The computation `name`, if it is one.
    pub fn compute(&self, name: &str) -> Option<&Compute> {
        self.computes.iter().find(|c| c.name == name)
    }

    /// "Fig. 2.8" or "Figs 3.4, 3.5".
    pub fn title(&self) -> String {
        match self.figure.numbers.as_slice() {
            [one] => format!("Fig. {one}"),
            many => format!("Figs {}", many.join(", ")),
        }
    }
}

impl Row {
    fn check(s: RowSection, run: String, compute: Option<&Compute>) -> Result<Row, String> {
        if let Some(n) = &s.name
            && (n.is_empty() || !n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
        {
            return Err(format!("name '{n}': letters, digits and _ only"));
        }
        let quantity = match (s.value, compute) {
            (Some(value), Some(c)) => {
                let given = [
                    ("table", s.table.is_some()),
                    ("signal", s.signal.is_some()),
                    ("window", s.window.is_some()),
                    ("measure", s.measure.is_some()),
                    ("step", s.step.is_some()),
                    ("noise", s.noise.is_some()),
                    ("band", s.band.is_some()),
                    ("chunk", s.chunk.is_some()),
                    ("tail", s.tail.is_some()),
                    ("limits", s.limits.is_some()),
                ];
                if let Some((field, _)) = given.iter().find(|(_, given)| *given) {
                    return Err(format!("a row with `value` takes no `{field}`: it is the computed number"));
                }
                if !c.values().contains(&value.as_str()) {
                    return Err(format!(
                        "'{}' ({}) has no value '{value}' (values: {})",
                        c.name,
                        c.kind_name(),
                        c.values().join(", ")
                    ));
                }
                Quantity::Value(value)
            }
            (Some(_), None) => return Err(format!("`value` names a computation's number: '{run}' is a [[run]]")),
            (None, _) => {
                let (Some(signal), Some([from, to]), Some(measure)) = (s.signal, s.window, s.measure) else {
                    return Err("give `signal`, `window` and `measure` (or a computation's `value`)".into());
                };
                if from.is_nan() || to.is_nan() || from >= to {
                    return Err(format!("window [{from}, {to}] is empty: [first sample, one past the last]"));
                }
                match (compute, &s.table) {
                    (None, Some(_)) => {
                        return Err(format!("`table` names a computation's table: '{run}' is a [[run]]"));
                    }
                    (None, None) if from.fract() != 0.0 || to.fract() != 0.0 || from < 0.0 => {
                        return Err(format!("window [{from}, {to}]: a run's windows are samples, whole numbers"));
                    }
                    (Some(c), Some(t)) if !c.tables().contains(&t.as_str()) => {
                        return Err(format!("'{}' has no table '{t}' (tables: {})", c.name, c.tables().join(", ")));
                    }
                    _ => {}
                }
                let params = Params {
                    step: s.step,
                    noise: s.noise,
                    band: s.band,
                    chunk: s.chunk,
                    tail: s.tail,
                    limits: s.limits,
                };
                Quantity::Measured {
                    table: s.table,
                    signal: Signal::parse(&signal)?,
                    window: (from, to),
                    measure: Measure::new(&measure, params)?,
                }
            }
        };
        Ok(Row {
            run,
            quantity,
            expect: s.expect.as_deref().map(Expectation::parse).transpose()?,
            name: s.name,
            label: s.label,
            says: s.says,
            why: s.why,
            differs: s.differs,
        })
    }
}

fn check_plot<'c>(
    p: PlotSection,
    run_of: &impl Fn(&Option<String>, &str) -> Result<String, String>,
    names: &HashSet<&str>,
    compute_of: &impl Fn(&str) -> Option<&'c Compute>,
) -> Result<Plot, String> {
    match p {
        PlotSection::Computed { file, title, compute } => {
            if compute_of(&compute).is_none() {
                return Err(format!("[[plot]] '{file}': no [[compute]] named '{compute}'"));
            }
            Ok(Plot::Computed { file, title, compute })
        }
        PlotSection::Compare { file, title, computes } => {
            if computes.len() < 2 {
                return Err(format!("[[plot]] '{file}': compare two computations or more"));
            }
            let mut kinds = Vec::new();
            for c in &computes {
                let compute = compute_of(&c.compute)
                    .ok_or_else(|| format!("[[plot]] '{file}': no [[compute]] named '{}'", c.compute))?;
                kinds.push(compute.kind_name());
            }
            if kinds.iter().any(|k| *k != kinds[0]) {
                return Err(format!(
                    "[[plot]] '{file}': compares computations of one kind, not {}",
                    kinds.join(" and ")
                ));
            }
            Ok(Plot::Compare { file, title, computes: computes.into_iter().map(|c| (c.compute, c.label)).collect() })
        }
        PlotSection::Time { file, title, run, window, marks, panel } => {
            let what = format!("[[plot]] '{file}'");
            if panel.is_empty() || panel.iter().any(|p| p.series.is_empty()) {
                return Err(format!("{what}: give panels, each with series"));
            }
            if window.is_some_and(|[a, b]| a >= b) {
                return Err(format!("{what}: the window is empty"));
            }
            let panels = panel
                .into_iter()
                .map(|p| {
                    let series = p
                        .series
                        .into_iter()
                        .map(|s| {
                            let (signal, label) = match s {
                                SeriesSection::Signal(signal) => (signal.clone(), signal),
                                SeriesSection::Labelled { signal, label } => (signal, label),
                            };
                            Ok((Signal::parse(&signal).map_err(|e| format!("{what}: {e}"))?, label))
                        })
                        .collect::<Result<Vec<_>, String>>()?;
                    if let Some([lo, hi]) = p.y_range
                        && (lo.is_nan() || hi.is_nan() || lo >= hi)
                    {
                        return Err(format!("{what}: panel '{}': y_range [{lo}, {hi}] is empty", p.label));
                    }
                    Ok(TimePanel { label: p.label, y_range: p.y_range.map(|[a, b]| (a, b)), series })
                })
                .collect::<Result<Vec<_>, String>>()?;
            let run = run_of(&run, &what)?;
            if compute_of(&run).is_some() {
                return Err(format!("{what}: '{run}' is a [[compute]]: draw it with kind = \"computed\""));
            }
            Ok(Plot::Time {
                run,
                window: window.map(|[a, b]| (a, b)),
                marks: marks.into_iter().map(|m| (m.at, m.label)).collect(),
                panels,
                file,
                title,
            })
        }
        PlotSection::Measures { file, title, x_label, x_unit, y_label, series } => {
            for s in &series {
                if let Some((_, r)) = s.points.iter().find(|(_, r)| !names.contains(r.as_str())) {
                    return Err(format!(
                        "[[plot]] '{file}': series '{}' names row '{r}', which no row is named",
                        s.label
                    ));
                }
            }
            if series.is_empty() {
                return Err(format!("[[plot]] '{file}': give series"));
            }
            let series = series.into_iter().map(|s| PointSeries { label: s.label, points: s.points }).collect();
            Ok(Plot::Measures { file, title, x_label, x_unit, y_label, series })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> Catalogue {
        Catalogue::load(&crate::reproduce::built_in_configs()).unwrap()
    }

    #[test]
    fn entries_are_in_the_theses_order_and_found_by_name_or_number() {
        let c = shipped();
        let names: Vec<&str> = c.entries.iter().map(|e| e.name.as_str()).collect();
        let pos = |n: &str| names.iter().position(|&x| x == n).unwrap();
        assert!(pos("fig2_1") < pos("fig2_8") && pos("fig2_8") < pos("fig3_3") && pos("fig3_3") < pos("fig3_4"));
        assert!(pos("fig3_9") < pos("fig3_13") && pos("fig3_13") < pos("fig3_16") && pos("fig3_16") < pos("fig3_21"));
        assert!(pos("fig3_21") < pos("fig4_3") && pos("fig4_3") < pos("fig4_13"));
        for name in ["fig2_8", "2.8", "fig2.8", "Fig. 2.8", "fig. 2.8"] {
            assert_eq!(c.find(name).map(|e| e.name.as_str()), Some("fig2_8"), "{name}");
        }
        assert_eq!(c.find("3.10").map(|e| e.name.as_str()), Some("fig3_9"));
        assert_eq!(c.find("3.22").map(|e| e.name.as_str()), Some("fig3_21"));
        assert!(c.find("2.9").is_none() && c.find("fig9_9").is_none());
        assert!(
            c.known().starts_with(
                "fig2_1 (Fig. 2.1), fig2_8 (Fig. 2.8), fig3_3 (Fig. 3.3), fig3_4 (Fig. 3.4, 3.5, 3.7, 3.8)"
            )
        );
    }

    fn check(text: &str) -> Result<Entry, String> {
        Entry::check("t".into(), "t.toml".into(), toml::from_str(text).map_err(|e| e.to_string())?)
    }

    const HEAD: &str = "[figure]\nnumbers = [\"9.1\"]\ncaptions = [\"c\"]\nsection = \"9\"\nacts = []\nsays = \"s\"\n";

    #[test]
    fn a_table_names_its_runs_and_rows_consistently() {
        let one = format!("{HEAD}[[run]]\nname = \"a\"\nconfig = \"a.toml\"\n");
        let row = "[[claim]]\nlabel = \"l\"\nsignal = \"y\"\nwindow = [0, 10]\nmeasure = \"rms\"\n";
        assert_eq!(check(&format!("{one}{row}")).unwrap().claims[0].run, "a", "the only run by default");
        let two = format!("{one}[[run]]\nname = \"b\"\nconfig = \"b.toml\"\n");
        assert!(check(&format!("{two}{row}")).unwrap_err().contains("say which run (`run = ...`): the entry has 2"));
        let elsewhere = format!("{one}{row}run = \"c\"\n");
        assert!(check(&elsewhere).unwrap_err().contains("no [[run]] or [[compute]] named 'c'"));
        assert!(check(HEAD).unwrap_err().contains("no [[run]] or [[compute]]"));
        let captions = one.replace("captions = [\"c\"]", "captions = []");
        assert!(check(&captions).unwrap_err().contains("one caption per figure number"));
        let twice = format!("{one}{row}name = \"x\"\n{row}name = \"x\"\n");
        assert!(check(&twice).unwrap_err().contains("row name 'x' is given twice"));
        let plot = format!(
            "{one}[[plot]]\nkind = \"measures\"\nfile = \"m.png\"\ntitle = \"t\"\nx_label = \"x\"\ny_label = \"y\"\nseries = [{{ label = \"s\", points = [[1, \"nope\"]] }}]\n"
        );
        assert!(check(&plot).unwrap_err().contains("names row 'nope', which no row is named"));
        let typo = format!("{one}{row}windw = [0, 1]\n");
        assert!(check(&typo).unwrap_err().contains("unknown field `windw`"));
        let fraction = row.replace("window = [0, 10]", "window = [0, 10.5]");
        assert!(check(&format!("{one}{fraction}")).unwrap_err().contains("a run's windows are samples, whole numbers"));
    }

    const LOCUS: &str = "[[compute]]\nname = \"l\"\nkind = \"locus\"\nnum = [0.9, 1.5]\nden = [1.0, -0.7]\ndelay = 2\nlambda = \"0:6:0.01\"\n";

    #[test]
    fn computations_are_checked_with_their_kinds_values_and_tables() {
        let value = "[[claim]]\nlabel = \"v\"\nvalue = \"threshold\"\nexpect = \"< 1\"\n";
        let entry = check(&format!("{HEAD}{LOCUS}{value}")).unwrap();
        assert_eq!(entry.claims[0].run, "l", "the only computation, without runs");
        assert!(matches!(&entry.claims[0].quantity, Quantity::Value(v) if v == "threshold"));
        let typo = value.replace("threshold", "treshold");
        let e = check(&format!("{HEAD}{LOCUS}{typo}")).unwrap_err();
        assert!(e.contains("'l' (locus) has no value 'treshold' (values: threshold, crossings, zeros)"), "{e}");
        let both = value.replace("expect", "measure = \"rms\"\nexpect");
        assert!(check(&format!("{HEAD}{LOCUS}{both}")).unwrap_err().contains("a row with `value` takes no `measure`"));
        // A table row: a key window of any numbers, a table the kind has.
        let table = "[[claim]]\nlabel = \"t\"\nsignal = \"largest\"\nwindow = [2, 2.005]\nmeasure = \"constant\"\n";
        assert!(check(&format!("{HEAD}{LOCUS}{table}")).is_ok());
        let other = table.replace("signal", "table = \"zeros\"\nsignal");
        assert!(check(&format!("{HEAD}{LOCUS}{other}")).unwrap_err().contains("has no table 'zeros' (tables: lambda)"));
        // The kind's parameters are checked when the table loads.
        let bad = LOCUS.replace("lambda = \"0:6:0.01\"", "lambda = \"0:6\"");
        assert!(check(&format!("{HEAD}{bad}")).unwrap_err().contains("[[compute]] 'l': kind = \"locus\" (lambda)"));
        let unknown = LOCUS.replace("delay = 2", "dealy = 2");
        assert!(check(&format!("{HEAD}{unknown}")).unwrap_err().contains("unknown field `dealy`"));
        let kind = LOCUS.replace("kind = \"locus\"", "kind = \"loci\"");
        assert!(
            check(&format!("{HEAD}{kind}"))
                .unwrap_err()
                .contains("unknown kind 'loci' (known: locus, prediction, filter_roots, filter_response)")
        );
        // A computed chart names a computation; a time plot cannot draw one.
        let plot = "[[plot]]\nkind = \"computed\"\nfile = \"l.png\"\ntitle = \"t\"\ncompute = \"m\"\n";
        assert!(check(&format!("{HEAD}{LOCUS}{plot}")).unwrap_err().contains("no [[compute]] named 'm'"));
        let time = "[[plot]]\nkind = \"time\"\nfile = \"l.png\"\ntitle = \"t\"\n[[plot.panel]]\nlabel = \"p\"\nseries = [\"largest\"]\n";
        assert!(check(&format!("{HEAD}{LOCUS}{time}")).unwrap_err().contains("is a [[compute]]"));
        // A value of a run is refused.
        let run = format!("{HEAD}[[run]]\nname = \"a\"\nconfig = \"a.toml\"\n{value}");
        assert!(check(&run).unwrap_err().contains("`value` names a computation's number: 'a' is a [[run]]"));
    }

    const FILTER: &str = "[[compute]]\nname = \"f\"\nkind = \"filter_response\"\ndelay = 1\nratios = [300.0]\n";

    #[test]
    fn a_filters_model_is_given_or_estimated_by_a_run_not_both() {
        let table = "[[claim]]\nlabel = \"t\"\nsignal = \"r_300\"\nwindow = [0, 1e-9]\nmeasure = \"constant\"\n";
        let given = format!("{HEAD}{FILTER}a = [-0.9]\nb = [0.1]\n{table}");
        assert_eq!(check(&given).unwrap().computes[0].config(), None, "a given model runs nothing");
        let estimated = "estimated = { config = \"fig4_13.toml\", a = \"rls.a\", b = \"rls.b\", at = \"1360s\" }\n";
        let entry = check(&format!("{HEAD}{FILTER}{estimated}{table}")).unwrap();
        assert_eq!(entry.computes[0].config(), Some("fig4_13.toml"), "the run's config is the entry's to find");
        let both = check(&format!("{HEAD}{FILTER}a = [-0.9]\nb = [0.1]\n{estimated}{table}")).unwrap_err();
        assert!(both.contains("given or estimated, not both"), "{both}");
        let neither = check(&format!("{HEAD}{FILTER}{table}")).unwrap_err();
        assert!(neither.contains("a model with at least one non-zero b"), "{neither}");
        let when = check(&format!("{HEAD}{FILTER}{}{table}", estimated.replace("1360s", "soon"))).unwrap_err();
        assert!(when.contains("kind = \"filter_response\" (at)"), "{when}");
        let field = check(&format!("{HEAD}{FILTER}{}{table}", estimated.replace("at =", "time ="))).unwrap_err();
        assert!(field.contains("unknown field `time`"), "{field}");
        let nan = check(&format!("{HEAD}{FILTER}a = [nan]\nb = [0.1]\n{table}")).unwrap_err();
        assert!(nan.contains("NaN is not a coefficient"), "{nan}");
    }

    #[test]
    fn t_filters_are_checked_and_need_only_a() {
        let table = "[[claim]]\nlabel = \"t\"\nsignal = \"t1_0_9\"\nwindow = [0, 1e-9]\nmeasure = \"constant\"\n";
        let only_t = "[[compute]]\nname = \"f\"\nkind = \"filter_response\"\ndelay = 6\na = [-0.901]\n";
        let t = |spec: &str| format!("{HEAD}{only_t}t_filters = [{spec}]\n{table}");
        assert!(check(&t("{ beta = 0.9, order = 1 }")).is_ok(), "F/T needs A only, no b and no ratios");
        assert!(check(&t("{ beta = \"dominant\", order = 2 }")).is_ok());
        let e = check(&t("{ beta = 1.0, order = 1 }")).unwrap_err();
        assert!(e.contains("beta = 1: a number in [0, 1)"), "{e}");
        let e = check(&t("{ beta = \"slowest\", order = 1 }")).unwrap_err();
        assert!(e.contains("beta = \"slowest\""), "{e}");
        let e = check(&t("{ beta = 0.9, order = 0 }")).unwrap_err();
        assert!(e.contains("order = 0: 1 to 12"), "{e}");
        let e = check(&t("{ beta = 0.9 }")).unwrap_err();
        assert!(e.contains("missing field `order`"), "{e}");
        let neither = check(&format!("{HEAD}{only_t}{table}")).unwrap_err();
        assert!(neither.contains("one at least, or t_filters"), "{neither}");
        let no_a = check(&t("{ beta = 0.9, order = 1 }").replace("a = [-0.901]\n", "")).unwrap_err();
        assert!(no_a.contains("a: the model's A"), "{no_a}");
        let roots = t("{ beta = 0.9, order = 1 }").replace("filter_response", "filter_roots");
        let e = check(&roots.replace("[[claim]]", "ratios = [1.0]\nb = [0.1]\n[[claim]]")).unwrap_err();
        assert!(e.contains("t_filters: filter_response only"), "{e}");
    }

    #[test]
    fn a_compare_plot_names_two_computations_or_more_of_one_kind() {
        let second = FILTER.replace("name = \"f\"", "name = \"g\"");
        let model = "a = [-0.9]\nb = [0.1]\n";
        let plot = |computes: &str| {
            format!("[[plot]]\nkind = \"compare\"\nfile = \"c.png\"\ntitle = \"t\"\ncomputes = [{computes}]\n")
        };
        let two = "{ compute = \"f\", label = \"one\" }, { compute = \"g\", label = \"two\" }";
        let entry = check(&format!("{HEAD}{FILTER}{model}{second}{model}{}", plot(two))).unwrap();
        assert!(matches!(&entry.plots[0], Plot::Compare { computes, .. } if computes[1] == ("g".into(), "two".into())));
        let one = check(&format!("{HEAD}{FILTER}{model}{}", plot("{ compute = \"f\", label = \"one\" }"))).unwrap_err();
        assert!(one.contains("compare two computations or more"), "{one}");
        let missing = check(&format!("{HEAD}{FILTER}{model}{}", plot(two))).unwrap_err();
        assert!(missing.contains("no [[compute]] named 'g'"), "{missing}");
        let locus = LOCUS.replace("name = \"l\"", "name = \"g\"");
        let kinds = check(&format!("{HEAD}{FILTER}{model}{locus}{}", plot(two))).unwrap_err();
        assert!(kinds.contains("compares computations of one kind, not filter_response and locus"), "{kinds}");
    }
}
