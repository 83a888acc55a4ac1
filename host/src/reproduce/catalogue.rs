//! The figures the report knows: one TOML file per entry in `configs/claims/` (its name is the
//! entry's, e.g. `fig2_8`), read alike by `multicon reproduce` and the scenario tests. The format
//! is described in `configs/claims/README.md`. Loading checks everything that does not need the
//! run itself: measures and their parameters, relations, references between rows, runs named by
//! rows and plots, the plot descriptions.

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
    pub setup: Vec<Row>,
    pub claims: Vec<Row>,
    pub plots: Vec<Plot>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct EntryFile {
    figure: FigureSection,
    run: Vec<RunSection>,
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
    signal: String,
    window: [usize; 2],
    measure: String,
    #[serde(default)]
    step: Option<f64>,
    #[serde(default)]
    noise: Option<f64>,
    #[serde(default)]
    band: Option<f64>,
    #[serde(default)]
    chunk: Option<usize>,
    #[serde(default)]
    expect: Option<String>,
    #[serde(default)]
    why: Option<String>,
    #[serde(default)]
    differs: Option<String>,
}

/// A row of a claims table, checked: a measure of a signal over a window of a run, and what it
/// is expected to be. Setup rows check that the run is the one the windows were chosen for.
#[derive(Debug, Clone)]
pub struct Row {
    /// How other rows and plots refer to it (none: it is not referred to).
    pub name: Option<String>,
    /// What is measured, for the report.
    pub label: String,
    /// The thesis's words the row tests, quoted.
    pub says: Option<String>,
    pub run: String,
    pub signal: Signal,
    /// Samples `window.0..window.1` of the run's historian.
    pub window: (usize, usize),
    pub measure: Measure,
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
}

impl Plot {
    /// The PNG's file name.
    pub fn file(&self) -> &str {
        match self {
            Plot::Time { file, .. } | Plot::Measures { file, .. } => file,
        }
    }
}

#[derive(Debug, Clone)]
pub struct TimePanel {
    pub label: String,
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
        let EntryFile { figure, run: runs, setup, claim, plot } = parsed;
        if figure.numbers.is_empty() || figure.numbers.len() != figure.captions.len() {
            return Err("[figure]: give one caption per figure number".into());
        }
        if runs.is_empty() {
            return Err("no [[run]]: an entry runs at least one config".into());
        }
        let mut run_names = HashSet::new();
        for r in &runs {
            if !run_names.insert(r.name.as_str()) {
                return Err(format!("[[run]] '{}' is given twice", r.name));
            }
        }
        let run_of = |given: &Option<String>, what: &str| -> Result<String, String> {
            match given {
                Some(r) if run_names.contains(r.as_str()) => Ok(r.clone()),
                Some(r) => Err(format!("{what}: no [[run]] named '{r}'")),
                None if runs.len() == 1 => Ok(runs[0].name.clone()),
                None => Err(format!("{what}: say which run (`run = ...`): the entry has {}", runs.len())),
            }
        };
        let rows = |sections: Vec<RowSection>, kind: &str| -> Result<Vec<Row>, String> {
            sections
                .into_iter()
                .enumerate()
                .map(|(i, s)| {
                    let what = format!("[[{kind}]] {} ('{}')", i + 1, s.label);
                    Row::check(s, run_of, &what).map_err(|e| format!("{what}: {e}"))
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
            if let Some(r) = row.expect.as_ref().and_then(Expectation::reference)
                && !names.contains(r)
            {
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
                let plot = check_plot(p, &run_of, &names)?;
                if !plot.file().ends_with(".png") || plot.file().contains('/') || !files.insert(plot.file().to_string())
                {
                    return Err(format!("[[plot]] file '{}': a file name ending in .png, once per entry", plot.file()));
                }
                Ok(plot)
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(Entry { name, file, figure, runs, setup, claims, plots })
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
    fn check(
        s: RowSection,
        run_of: impl Fn(&Option<String>, &str) -> Result<String, String>,
        what: &str,
    ) -> Result<Row, String> {
        let (from, to) = (s.window[0], s.window[1]);
        if from >= to {
            return Err(format!("window [{from}, {to}] is empty: [first sample, one past the last]"));
        }
        if let Some(n) = &s.name
            && (n.is_empty() || !n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
        {
            return Err(format!("name '{n}': letters, digits and _ only"));
        }
        let params = Params { step: s.step, noise: s.noise, band: s.band, chunk: s.chunk };
        Ok(Row {
            run: run_of(&s.run, what)?,
            signal: Signal::parse(&s.signal)?,
            window: (from, to),
            measure: Measure::new(&s.measure, params)?,
            expect: s.expect.as_deref().map(Expectation::parse).transpose()?,
            name: s.name,
            label: s.label,
            says: s.says,
            why: s.why,
            differs: s.differs,
        })
    }
}

fn check_plot(
    p: PlotSection,
    run_of: &impl Fn(&Option<String>, &str) -> Result<String, String>,
    names: &HashSet<&str>,
) -> Result<Plot, String> {
    match p {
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
                    Ok(TimePanel { label: p.label, series })
                })
                .collect::<Result<Vec<_>, String>>()?;
            Ok(Plot::Time {
                run: run_of(&run, &what)?,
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
        assert!(pos("fig2_1") < pos("fig2_8") && pos("fig2_8") < pos("fig3_4"));
        assert!(pos("fig3_9") < pos("fig3_22") && pos("fig3_22") < pos("fig4_3") && pos("fig4_3") < pos("fig4_13"));
        for name in ["fig2_8", "2.8", "fig2.8", "Fig. 2.8", "fig. 2.8"] {
            assert_eq!(c.find(name).map(|e| e.name.as_str()), Some("fig2_8"), "{name}");
        }
        assert_eq!(c.find("3.13").map(|e| e.name.as_str()), Some("fig3_9"));
        assert!(c.find("2.9").is_none() && c.find("fig9_9").is_none());
        assert!(c.known().starts_with("fig2_1 (Fig. 2.1), fig2_8 (Fig. 2.8), fig3_4 (Fig. 3.4, 3.5)"));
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
        assert!(check(&elsewhere).unwrap_err().contains("no [[run]] named 'c'"));
        assert!(check(HEAD).unwrap_err().contains("missing field `run`"));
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
    }
}
