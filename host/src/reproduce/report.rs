//! The report: one page (Markdown and HTML, the PNGs beside it), a JSON twin for tests and
//! scripts, and the table of verdicts that `docs/reproduction.md` holds.

use super::catalogue::{Catalogue, Entry, Quantity};
use super::document::{Block, Document, Inline, slug, text};
use super::evaluate::{Judged, Verdict};
use super::plots::{Drawn, Source};
use super::{Computed, Reproduced, Status};
use crate::chart::Frame;
use std::path::{Path, PathBuf};

/// What the report shows of one entry.
pub enum Outcome {
    /// Run and judged, its charts drawn.
    Done { reproduced: Box<Reproduced>, drawn: Vec<Drawn> },
    /// Not run: why (an ACT or a config is missing).
    NotRun { entry: Box<Entry>, status: Status },
}

impl Outcome {
    pub fn entry(&self) -> &Entry {
        match self {
            Outcome::Done { reproduced, .. } => &reproduced.entry,
            Outcome::NotRun { entry, .. } => entry,
        }
    }
}

/// How a value is shown: three significant digits, no exponent for the report's magnitudes.
pub fn number(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (2 - v.abs().log10().floor() as i32).clamp(0, 4) as usize;
    format!("{v:.digits$}")
}

fn with_unit(v: f64, unit: &str) -> String {
    if unit.is_empty() { number(v) } else { format!("{} {unit}", number(v)) }
}

/// The measured value with its unit, or why there is none.
pub fn measured(j: &Judged) -> String {
    match &j.value {
        Ok(v) => with_unit(*v, &j.unit()),
        Err(e) => format!("none: {e}"),
    }
}

/// The relation, with the value of the rows it compares with.
pub fn expected(j: &Judged) -> String {
    let plain = |e: &dyn std::fmt::Display| format!("{e} {}", j.unit()).trim_end().to_string();
    match (&j.row.expect, j.against) {
        (None, _) => String::new(),
        (Some(e), Some(a)) if e.rhs.references().next().is_some() => match e.rhs.single_row() {
            Some((factor, _)) if factor != 1.0 => {
                format!("{e} ({factor} × {} = {})", number(a / factor), with_unit(a, &j.unit()))
            }
            Some(_) => format!("{e} ({})", with_unit(a, &j.unit())),
            None => format!("{e} (= {})", with_unit(a, &j.unit())),
        },
        (Some(e), _) => plain(e),
    }
}

/// "measured …, expected …" (a failure's line).
pub fn value_and_expectation(j: &Judged) -> String {
    format!("measured {}, expected {}", measured(j), expected(j))
}

fn verdict_inline(v: Verdict) -> Inline {
    Inline::Tagged { class: v.text().replace(' ', "-"), text: v.text().into() }
}

/// Where links to `docs/thesis-notes.md` point from a page in `page_dir`.
struct Links {
    notes: String,
}

impl Links {
    fn note(&self, heading: &str) -> Inline {
        Inline::Link { text: heading.to_string(), href: format!("{}#{}", self.notes, slug(heading)) }
    }
}

/// The rows of the table of verdicts: one per claim with an expectation, one per entry not run.
fn verdict_rows(outcomes: &[Outcome], links: &Links) -> Vec<Vec<Vec<Inline>>> {
    let mut rows = Vec::new();
    for outcome in outcomes {
        let title = outcome.entry().title();
        match outcome {
            Outcome::Done { reproduced, .. } if !reproduced.claims.iter().any(|j| j.row.expect.is_some()) => {
                rows.push(vec![
                    vec![text(&title)],
                    vec![text("—")],
                    vec![text("—")],
                    vec![text("—")],
                    vec![Inline::Tagged { class: "not-built".into(), text: Status::NoClaims.describe() }],
                ]);
            }
            Outcome::Done { reproduced, .. } => {
                for j in reproduced.claims.iter().filter(|j| j.row.expect.is_some()) {
                    let mut verdict = vec![verdict_inline(j.verdict)];
                    if let Some(note) = &j.row.differs {
                        verdict.extend([text(": "), links.note(note)]);
                    }
                    rows.push(vec![
                        vec![text(&title)],
                        vec![text(&j.row.label)],
                        vec![text(measured(j))],
                        vec![text(expected(j))],
                        verdict,
                    ]);
                }
            }
            Outcome::NotRun { status, .. } => rows.push(vec![
                vec![text(&title)],
                vec![text("—")],
                vec![text("—")],
                vec![text("—")],
                vec![Inline::Tagged { class: "not-built".into(), text: status.describe() }],
            ]),
        }
    }
    rows
}

const VERDICT_HEADER: [&str; 5] = ["Figure", "Claim", "Measured", "Expected", "Verdict"];

/// The table of verdicts as `docs/reproduction.md` holds it (its links point into `docs/`).
pub fn verdict_table(outcomes: &[Outcome]) -> String {
    let links = Links { notes: "thesis-notes.md".into() };
    let doc = Document {
        title: "Reproducing the thesis: the table of verdicts".into(),
        blocks: vec![
            Block::Paragraph(vec![
                text(
                    "Each claim of Lau (1990) that a shipped scenario config reproduces, measured on this build's run. \
                      The claims are the tables in ",
                ),
                Inline::Code("configs/claims/".into()),
                text(", which the scenario tests check alike. Regenerate this file from the workspace root with "),
                Inline::Code("cargo run -- reproduce --verdicts docs/reproduction.md".into()),
                text(" (a test fails when it is stale); the full report with the plots is what "),
                Inline::Code("multicon reproduce".into()),
                text(" writes (by default "),
                Inline::Code("reproduction/index.html".into()),
                text(")."),
            ]),
            Block::Table { header: VERDICT_HEADER.map(String::from).to_vec(), rows: verdict_rows(outcomes, &links) },
        ],
    };
    doc.markdown()
}

/// The whole page, for a report written into `out` (links to the notes relative to it).
pub fn page(outcomes: &[Outcome], catalogue: &Catalogue, out: &Path) -> Document {
    let notes = catalogue.configs.join("..").join("docs").join("thesis-notes.md");
    let links = Links { notes: relative(out, &notes) };
    let mut blocks = vec![
        Block::Paragraph(vec![
            text("The figures of E.K.C. Lau, "),
            Inline::Strong("Predictive Control of Processes With Time Delays".into()),
            text(
                " (1990), redrawn from this build's runs of the scenario configs on simulated time, and the thesis's \
                  claims about them measured and judged: ",
            ),
            verdict_inline(Verdict::Reproduced),
            text(" (the run shows what the thesis says), "),
            verdict_inline(Verdict::Differs),
            text(" (it shows something else, for the reason the linked note derives), "),
            verdict_inline(Verdict::NotReproduced),
            text(". Each claim is a row of a table in "),
            Inline::Code("configs/claims/".into()),
            text(" (signal, window of samples, measure, expected relation); the scenario tests check the same rows."),
        ]),
        Block::Heading { level: 2, text: "Verdicts".into(), anchor: "verdicts".into() },
        Block::Table { header: VERDICT_HEADER.map(String::from).to_vec(), rows: verdict_rows(outcomes, &links) },
    ];
    for outcome in outcomes {
        blocks.extend(entry_blocks(outcome, &links));
    }
    Document { title: "Lau (1990) reproduced: figures and claims".into(), blocks }
}

fn entry_blocks(outcome: &Outcome, links: &Links) -> Vec<Block> {
    let entry = outcome.entry();
    let f = &entry.figure;
    let heading = match f.numbers.as_slice() {
        [_] => format!("{}: {}", entry.title(), f.captions[0]),
        _ => entry.title(),
    };
    let mut blocks = vec![Block::Heading { level: 2, anchor: entry.name.clone(), text: heading }];
    if f.numbers.len() > 1 {
        let items = f.numbers.iter().zip(&f.captions).map(|(n, c)| vec![text(format!("Fig. {n}: {c}"))]).collect();
        blocks.push(Block::List(items));
    }
    blocks.push(Block::Quote {
        paragraphs: f.says.split("\n\n").map(|p| p.split_whitespace().collect::<Vec<_>>().join(" ")).collect(),
        source: format!("Lau (1990), section {}", f.section),
    });
    let (reproduced, drawn) = match outcome {
        Outcome::NotRun { status, .. } => {
            blocks.push(Block::Paragraph(vec![Inline::Tagged { class: "not-built".into(), text: status.describe() }]));
            return blocks;
        }
        Outcome::Done { reproduced, drawn } => (reproduced, drawn),
    };
    let mut about = Vec::new();
    for c in &reproduced.computed {
        about.push(text(format!(
            "Computed '{}'{}: kind {}{}, in {:.2} s; tables: ",
            c.compute.name,
            if c.compute.what.is_empty() { String::new() } else { format!(" ({})", c.compute.what) },
            c.compute.kind_name(),
            c.compute.config().map(|f| format!(" of configs/{f}")).unwrap_or_default(),
            c.wall.as_secs_f64()
        )));
        for (k, (table, _)) in c.tables.iter().enumerate() {
            let csv = computed_csv(&entry.name, c, table);
            about.push(text(if k == 0 { "" } else { ", " }));
            about.push(Inline::Link { text: csv.clone(), href: csv });
        }
        let values: Vec<String> = c
            .values
            .iter()
            .map(|(n, v, u)| format!("{n} = {}", v.as_ref().map_or("none".into(), |v| with_unit(*v, u))))
            .collect();
        about.push(text(format!("; values: {}. ", values.join(", "))));
    }
    for ran in &reproduced.runs {
        let r = &ran.recording;
        let csv = ran.csv.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        about.push(text(format!(
            "Run '{}'{}: ",
            ran.section.name,
            if ran.section.what.is_empty() { String::new() } else { format!(" ({})", ran.section.what) }
        )));
        about.push(Inline::Code(format!("configs/{}", ran.section.config)));
        about.push(text(format!(
            ", {} samples of {} s, simulated in {:.2} s; recorded: ",
            r.samples(),
            r.period,
            r.wall.as_secs_f64()
        )));
        about.push(Inline::Link { text: csv.clone(), href: csv });
        about.push(text(". "));
    }
    if let Some(note) = &f.note {
        about.extend([text("How this figure was reproduced, and what does not match: "), links.note(note), text(".")]);
    }
    blocks.push(Block::Paragraph(about));
    for d in drawn {
        blocks.push(Block::Image { src: d.file.clone(), alt: d.title.clone() });
    }
    blocks.extend(claim_blocks(&reproduced.claims, links));
    let merits: Vec<&Judged> = reproduced.claims.iter().filter(|j| j.row.expect.is_none()).collect();
    if !merits.is_empty() {
        blocks.push(Block::Heading {
            level: 3,
            text: "Figures of merit".into(),
            anchor: format!("{}-merits", entry.name),
        });
        let rows =
            merits.iter().map(|j| vec![vec![text(&j.row.label)], measure_cell(j), vec![text(measured(j))]]).collect();
        blocks
            .push(Block::Table { header: ["Figure of merit", "Measure", "Measured"].map(String::from).to_vec(), rows });
    }
    blocks.push(Block::Heading { level: 3, text: "Run checks".into(), anchor: format!("{}-checks", entry.name) });
    let mark = |ok: bool| if ok { "ok" } else { "FAILED" };
    let mut items: Vec<Vec<Inline>> =
        reproduced.run_checks.iter().map(|c| vec![text(format!("{}: {}", mark(c.ok), c.what))]).collect();
    for j in &reproduced.setup {
        let mut item = vec![text(format!("{}: {}, ", mark(j.verdict.holds()), j.row.label))];
        item.extend(measure_cell(j));
        item.push(text(format!(": {}", value_and_expectation(j))));
        items.push(item);
    }
    blocks.push(Block::List(items));
    blocks
}

/// The measure, its signal and its window; or the computed value.
fn measure_cell(j: &Judged) -> Vec<Inline> {
    let r = &j.row;
    match &r.quantity {
        Quantity::Measured { table, signal, window, measure } => {
            let of = match table {
                Some(t) => format!("table '{t}' of '{}'", r.run),
                None => format!("'{}'", r.run),
            };
            let over = if table.is_some() || window.0.fract() != 0.0 || window.1.fract() != 0.0 {
                format!(", {of} over [{}, {})", window.0, window.1)
            } else {
                format!(", samples {}–{}", window.0, window.1)
            };
            vec![
                text(format!("{} of ", measure.describe(&j.signal_unit))),
                Inline::Code(signal.to_string()),
                text(over),
            ]
        }
        Quantity::Value(name) => vec![text("computed "), Inline::Code(name.clone()), text(format!(" of '{}'", r.run))],
    }
}

/// The CSV file a computed table is written to, in the report's folder.
pub fn computed_csv(entry: &str, c: &Computed, table: &str) -> String {
    format!("{entry}_{}_{table}.csv", c.compute.name)
}

/// The claims, grouped by the thesis's words they test.
fn claim_blocks(claims: &[Judged], links: &Links) -> Vec<Block> {
    let mut blocks = Vec::new();
    let judged: Vec<&Judged> = claims.iter().filter(|j| j.row.expect.is_some()).collect();
    let mut start = 0;
    while start < judged.len() {
        let says = &judged[start].row.says;
        let end = start + judged[start..].iter().take_while(|j| &j.row.says == says).count();
        match says {
            Some(s) => blocks
                .push(Block::Paragraph(vec![Inline::Strong("The thesis: ".into()), text(format!("“{}”", s.trim()))])),
            None => blocks.push(Block::Paragraph(vec![Inline::Strong("Checked here:".into())])),
        }
        let rows = judged[start..end]
            .iter()
            .map(|j| {
                let mut verdict = vec![verdict_inline(j.verdict)];
                if let Some(note) = &j.row.differs {
                    verdict.extend([text(": "), links.note(note)]);
                }
                vec![
                    vec![text(&j.row.label)],
                    measure_cell(j),
                    vec![text(measured(j))],
                    vec![text(expected(j))],
                    verdict,
                    vec![text(j.row.why.clone().unwrap_or_default())],
                ]
            })
            .collect();
        let header = ["Claim", "Measure", "Measured", "Expected", "Verdict", "Why this threshold"];
        blocks.push(Block::Table { header: header.map(String::from).to_vec(), rows });
        start = end;
    }
    blocks
}

/// `to` as a path relative to the folder `from` (both made absolute).
fn relative(from: &Path, to: &Path) -> String {
    let absolute = |p: &Path| {
        let p = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
        p.components().fold(PathBuf::new(), |mut acc, c| {
            match c {
                std::path::Component::ParentDir => {
                    acc.pop();
                }
                std::path::Component::CurDir => {}
                c => acc.push(c),
            }
            acc
        })
    };
    let (from, to) = (absolute(from), absolute(to));
    let common = from.components().zip(to.components()).take_while(|(a, b)| a == b).count();
    let ups = from.components().count() - common;
    let rest: PathBuf = to.components().skip(common).collect();
    let path: PathBuf = std::iter::repeat_n("..", ups).map(PathBuf::from).chain(std::iter::once(rest)).collect();
    path.to_string_lossy().into_owned()
}

/// The report's JSON twin: what each entry measured and judged, and where each chart's data went.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct JsonReport {
    pub entries: Vec<JsonEntry>,
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct JsonEntry {
    pub name: String,
    /// The thesis's figure numbers.
    pub figures: Vec<String>,
    /// "ready", or why it was not run (as `--list` says).
    pub status: String,
    pub runs: Vec<JsonRun>,
    pub computed: Vec<JsonComputed>,
    /// Each run check and whether it passed.
    pub run_checks: Vec<(String, bool)>,
    /// Setup rows, then claims, in table order.
    pub rows: Vec<JsonRow>,
    pub plots: Vec<JsonPlot>,
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct JsonRun {
    pub name: String,
    pub config: String,
    /// The historian's file, in the report's folder.
    pub csv: String,
    pub samples: usize,
    /// The historian loop's period, s.
    pub period: f64,
    /// Wall time of the run, s.
    pub wall_s: f64,
    pub faults: Vec<String>,
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct JsonComputed {
    pub name: String,
    pub kind: String,
    /// Its tables' CSV files, in the report's folder.
    pub csv: Vec<String>,
    /// (name, value; none when it has none).
    pub values: Vec<(String, Option<f64>)>,
    /// Wall time, s.
    pub wall_s: f64,
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct JsonRow {
    /// "setup" or "claim".
    pub kind: String,
    pub name: Option<String>,
    pub label: String,
    /// The run or computation it reads.
    pub run: String,
    /// The signal measured and its window (none for a computed value).
    pub signal: Option<String>,
    pub window: Option<(f64, f64)>,
    /// The computed value it is (none for a measured signal).
    pub value_of: Option<String>,
    /// The measure as the report names it ("computed" for a value).
    pub measure: String,
    /// The measured value, or `error` says why there is none.
    pub value: Option<f64>,
    pub error: Option<String>,
    /// The value's unit.
    pub unit: String,
    /// The expected relation, as the report shows it.
    pub expect: Option<String>,
    pub verdict: Verdict,
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct JsonPlot {
    /// The PNG, in the report's folder.
    pub file: String,
    /// Its size in pixels.
    pub width: u32,
    pub height: u32,
    pub panels: Vec<JsonPanel>,
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct JsonPanel {
    /// Where the panel's data landed in pixels.
    pub frame: Frame,
    /// What each series is, in drawing order.
    pub series: Vec<Source>,
}

/// The JSON twin of the outcomes.
pub fn json(outcomes: &[Outcome]) -> JsonReport {
    let entries = outcomes
        .iter()
        .map(|o| {
            let e = o.entry();
            let mut entry = JsonEntry {
                name: e.name.clone(),
                figures: e.figure.numbers.clone(),
                status: Status::Ready.describe(),
                runs: Vec::new(),
                computed: Vec::new(),
                run_checks: Vec::new(),
                rows: Vec::new(),
                plots: Vec::new(),
            };
            match o {
                Outcome::NotRun { status, .. } => entry.status = status.describe(),
                Outcome::Done { reproduced, drawn } => {
                    if reproduced.claims.is_empty() {
                        entry.status = Status::NoClaims.describe();
                    }
                    entry.runs = reproduced
                        .runs
                        .iter()
                        .map(|r| JsonRun {
                            name: r.section.name.clone(),
                            config: r.section.config.clone(),
                            csv: r.csv.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
                            samples: r.recording.samples(),
                            period: r.recording.period,
                            wall_s: r.recording.wall.as_secs_f64(),
                            faults: r.recording.faults.clone(),
                        })
                        .collect();
                    entry.computed = reproduced
                        .computed
                        .iter()
                        .map(|c| JsonComputed {
                            name: c.compute.name.clone(),
                            kind: c.compute.kind_name().into(),
                            csv: c.tables.iter().map(|(t, _)| computed_csv(&e.name, c, t)).collect(),
                            values: c.values.iter().map(|(n, v, _)| (n.clone(), v.as_ref().ok().copied())).collect(),
                            wall_s: c.wall.as_secs_f64(),
                        })
                        .collect();
                    entry.run_checks = reproduced.run_checks.iter().map(|c| (c.what.clone(), c.ok)).collect();
                    let rows = reproduced
                        .setup
                        .iter()
                        .map(|j| ("setup", j))
                        .chain(reproduced.claims.iter().map(|j| ("claim", j)));
                    entry.rows = rows
                        .map(|(kind, j)| JsonRow {
                            kind: kind.into(),
                            name: j.row.name.clone(),
                            label: j.row.label.clone(),
                            run: j.row.run.clone(),
                            signal: match &j.row.quantity {
                                Quantity::Measured { signal, .. } => Some(signal.to_string()),
                                Quantity::Value(_) => None,
                            },
                            window: match &j.row.quantity {
                                Quantity::Measured { window, .. } => Some(*window),
                                Quantity::Value(_) => None,
                            },
                            value_of: match &j.row.quantity {
                                Quantity::Value(v) => Some(v.clone()),
                                Quantity::Measured { .. } => None,
                            },
                            measure: match &j.row.quantity {
                                Quantity::Measured { measure, .. } => measure.describe(&j.signal_unit),
                                Quantity::Value(_) => "computed".into(),
                            },
                            value: j.value.as_ref().ok().copied(),
                            error: j.value.as_ref().err().cloned(),
                            unit: j.unit(),
                            expect: j.row.expect.as_ref().map(|e| e.to_string()),
                            verdict: j.verdict,
                        })
                        .collect();
                    entry.plots = drawn
                        .iter()
                        .map(|d| JsonPlot {
                            file: d.file.clone(),
                            width: d.rendered.width,
                            height: d.rendered.height,
                            panels: d
                                .rendered
                                .frames
                                .iter()
                                .zip(&d.sources)
                                .map(|(frame, series)| JsonPanel { frame: frame.clone(), series: series.clone() })
                                .collect(),
                        })
                        .collect();
                }
            }
            entry
        })
        .collect();
    JsonReport { entries }
}

/// Write the page (`index.md`, `index.html`), its PNGs and `report.json` into `out`; the runs'
/// CSVs are there already.
pub fn write(outcomes: &[Outcome], catalogue: &Catalogue, out: &Path) -> Result<(), String> {
    let write = |name: &str, bytes: &[u8]| {
        let path = out.join(name);
        std::fs::write(&path, bytes).map_err(|e| format!("{}: {e}", path.display()))
    };
    for outcome in outcomes {
        if let Outcome::Done { drawn, reproduced } = outcome {
            for d in drawn {
                write(&d.file, &d.rendered.png)?;
            }
            for c in &reproduced.computed {
                for (table, recording) in &c.tables {
                    write(&computed_csv(&reproduced.entry.name, c, table), recording.table.to_csv().as_bytes())?;
                }
            }
        }
    }
    let doc = page(outcomes, catalogue, out);
    write("index.md", doc.markdown().as_bytes())?;
    write("index.html", doc.html().as_bytes())?;
    let json = serde_json::to_string_pretty(&json(outcomes)).map_err(|e| format!("report.json: {e}"))?;
    write("report.json", json.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_keep_three_significant_digits() {
        assert_eq!(number(116.73), "117");
        assert_eq!(number(35.94), "35.9");
        assert_eq!(number(1.1734), "1.17");
        assert_eq!(number(0.0573), "0.0573");
        assert_eq!(number(0.0), "0");
        assert_eq!(number(-0.5), "-0.500");
    }

    #[test]
    fn links_are_relative_to_the_page() {
        assert_eq!(relative(Path::new("/a/b/out"), Path::new("/a/b/configs/../docs/n.md")), "../docs/n.md");
        assert_eq!(relative(Path::new("/a/docs"), Path::new("/a/docs/n.md")), "n.md");
    }
}
