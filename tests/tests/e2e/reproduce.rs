//! `multicon reproduce`, the binary, on the shipped claims tables: its report judges every claim
//! as the scenario tests do (the same tables, the same measures), its charts draw the series its
//! historians recorded, `docs/reproduction.md` is its current table of verdicts, the figures
//! whose ACTs are missing are listed as such, and the thesis's words in the tables are the
//! thesis's.

use multicon::chart::Frame;
use multicon::reproduce::report::{JsonEntry, JsonReport};
use multicon::reproduce::{Status, Verdict};
use multicon_tests::{Csv, catalogue, multicon_bin, reproduce_figure, workspace_root};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// One run of `multicon reproduce --out DIR --verdicts DIR/reproduction.md` for the module's
/// tests: its folder and its report.
struct Run {
    dir: PathBuf,
    report: JsonReport,
}

fn shared_run() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| {
        // Kept for the life of the test program (removed by the OS's temp cleaning).
        let dir = tempfile::tempdir().expect("temp dir").keep();
        let out = reproduce(&[
            "--out".as_ref(),
            dir.as_os_str(),
            "--verdicts".as_ref(),
            dir.join("reproduction.md").as_os_str(),
        ]);
        assert!(out.status.success(), "multicon reproduce failed: {}", String::from_utf8_lossy(&out.stderr));
        let text = std::fs::read_to_string(dir.join("report.json")).expect("report.json");
        Run { report: serde_json::from_str(&text).expect("report.json parses"), dir }
    })
}

fn reproduce(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(multicon_bin()).arg("reproduce").args(args).output().expect("multicon runs")
}

fn entry<'a>(report: &'a JsonReport, name: &str) -> &'a JsonEntry {
    report.entries.iter().find(|e| e.name == name).unwrap_or_else(|| panic!("no {name} in the report"))
}

#[test]
fn the_reports_verdicts_are_the_scenario_tests_verdicts() {
    let run = shared_run();
    let catalogue = catalogue();
    let search = multicon::reproduce::plugin_path(&[]);
    let mut ready = 0;
    for e in &catalogue.entries {
        let json = entry(&run.report, &e.name);
        if multicon::reproduce::status(e, &catalogue.configs, &search) != Status::Ready {
            assert!(
                json.rows.is_empty() && json.status.starts_with("ACT not built yet"),
                "{}: {}",
                e.name,
                json.status
            );
            continue;
        }
        ready += 1;
        // What the scenario tests assert: every row holds.
        let tested = reproduce_figure(&e.name);
        assert!(tested.failures().is_empty(), "{}: {:?}", e.name, tested.failures());
        let rows: Vec<_> = tested.setup.iter().chain(&tested.claims).collect();
        assert_eq!(json.rows.len(), rows.len(), "{}", e.name);
        for (got, want) in json.rows.iter().zip(rows) {
            assert_eq!((&got.label, got.verdict), (&want.row.label, want.verdict), "{}", e.name);
            // The same run in another process: the same value, bit for bit.
            assert_eq!(got.value, want.value.as_ref().ok().copied(), "{}: {}", e.name, got.label);
        }
        assert!(json.run_checks.iter().all(|(_, ok)| *ok), "{}: {:?}", e.name, json.run_checks);
    }
    assert!(ready >= 2, "Figs 2.1 and 2.8 at least");
    // The page says so too: each claim's label beside its verdict, in both forms.
    let (md, html) = (read(&run.dir.join("index.md")), read(&run.dir.join("index.html")));
    for row in run.report.entries.iter().flat_map(|e| &e.rows).filter(|r| r.kind == "claim" && r.expect.is_some()) {
        // A table cell escapes Markdown's characters and the column bar (a |zero| in a label).
        let cell: String = row
            .label
            .chars()
            .flat_map(|c| {
                let escaped = matches!(c, '*' | '<' | '>' | '[' | ']' | '`' | '\\' | '|');
                escaped.then_some('\\').into_iter().chain([c])
            })
            .collect();
        let md_line =
            md.lines().find(|l| l.starts_with(&format!("| {cell} |"))).unwrap_or_else(|| panic!("a row for {cell}"));
        assert!(md_line.contains(&format!("| {}", row.verdict_text())), "{md_line}");
        let html_cell = format!("<span class=\"{}\">", row.verdict_text().replace(' ', "-"));
        assert!(html.contains(&html_cell) && html.contains(&html_escape(&row.label)), "{}", row.label);
    }
    // The one "differs" claim links to the note that derives it.
    assert!(
        md.contains("differs: [Fig. 2.8: PI + Smith predictor under delay mismatch](../"),
        "a link to thesis-notes.md"
    );
}

trait VerdictText {
    fn verdict_text(&self) -> &'static str;
}

impl VerdictText for multicon::reproduce::report::JsonRow {
    fn verdict_text(&self) -> &'static str {
        self.verdict.text()
    }
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn docs_reproduction_md_is_the_commands_current_table_of_verdicts() {
    let run = shared_run();
    let fresh = read(&run.dir.join("reproduction.md"));
    let docs = workspace_root().join("docs/reproduction.md");
    let shipped = std::fs::read_to_string(&docs).unwrap_or_default();
    assert!(
        shipped == fresh,
        "docs/reproduction.md is stale: regenerate it from the workspace root with\n    \
         cargo run -- reproduce --verdicts docs/reproduction.md\n--- the command writes:\n{fresh}"
    );
    // Every figure is in it, the ones not built yet with the reason.
    for e in &catalogue().entries {
        assert!(fresh.contains(&format!("| {} |", e.title())), "{}", e.name);
    }
}

/// The RGB pixels of a PNG.
fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("a frame");
    assert_eq!((info.color_type, info.bit_depth), (png::ColorType::Rgb, png::BitDepth::Eight));
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// Share of `points` with a pixel of one of `colors` within 2 px of where `frame` maps them.
fn drawn_share(rgb: &[u8], width: u32, height: u32, frame: &Frame, points: &[(f64, f64)], colors: &[[u8; 3]]) -> f64 {
    let hit = |&(x, y): &(f64, f64)| {
        let (px, py) = frame.pixel(x, y);
        (-2..=2).any(|dx: i64| {
            (-2..=2).any(|dy: i64| {
                let (c, r) = (px.round() as i64 + dx, py.round() as i64 + dy);
                (0..width as i64).contains(&c) && (0..height as i64).contains(&r) && {
                    let i = 3 * (r as usize * width as usize + c as usize);
                    colors.iter().any(|color| rgb[i..i + 3] == *color)
                }
            })
        })
    };
    points.iter().filter(|p| hit(p)).count() as f64 / points.len() as f64
}

/// Whether a point lies in the frame's ranges (a zoomed panel does not draw the others).
fn in_frame(frame: &Frame, &(x, y): &(f64, f64)) -> bool {
    let within = |v: f64, (a, b): (f64, f64)| v >= a.min(b) && v <= a.max(b);
    within(x, frame.x_range) && within(y, frame.y_range)
}

#[test]
fn the_charts_draw_the_series_the_historians_recorded() {
    let run = shared_run();
    let mut checked = 0;
    for e in &run.report.entries {
        for plot in &e.plots {
            let (w, h, rgb) = decode(&run.dir.join(&plot.file));
            assert_eq!((w, h), (plot.width, plot.height), "{}", plot.file);
            // Big enough to read: 1100 px wide, 300 px a panel.
            assert!(w >= 1000 && h >= 300 * plot.panels.len() as u32, "{}: {w}x{h}", plot.file);
            for panel in &plot.panels {
                for (k, source) in panel.series.iter().enumerate() {
                    let color = panel.frame.colors[k];
                    let all: Vec<(f64, f64)> = match (&source.column, &source.run, &source.points) {
                        // A recorded column: the CSV's values, at their sample index.
                        (Some(column), Some(run_name), _) => {
                            let csv_file = &e.runs.iter().find(|r| &r.name == run_name).expect("its run").csv;
                            let csv = Csv::read(&run.dir.join(csv_file));
                            let first = source.first_sample.expect("time series start");
                            csv.column(column).iter().enumerate().skip(first).map(|(i, &v)| (i as f64, v)).collect()
                        }
                        // Measured values and computed figures: the points in the report.
                        (_, _, Some(points)) => points.clone(),
                        _ => continue,
                    };
                    let points: Vec<(f64, f64)> = all.into_iter().filter(|p| in_frame(&panel.frame, p)).collect();
                    // A series is drawn under the ones after it: where a later one runs over it (a
                    // setpoint its output tracks) the pixel has the later one's colour.
                    let share = drawn_share(&rgb, w, h, &panel.frame, &points, &panel.frame.colors[k..]);
                    assert!(share >= 0.99, "{} '{}': {:.3} of its points drawn", plot.file, source.label, share);
                    // The check tells a series from a wrong one: shifted by a tenth of the axis, it
                    // meets its own line only where that crosses (at most 12 % of the points of
                    // Figs 2.1 and 2.8); only its own colour counts here. Time series only: a
                    // locus in the complex plane mirrors each branch about the real axis, and a
                    // branch near it meets its mirror image when shifted.
                    if points.len() > 1 && source.column.is_some() {
                        let span = panel.frame.y_range.1 - panel.frame.y_range.0;
                        let shift = 0.1 * span;
                        // Where the series itself swings through the shifted point within a few
                        // pixels (an oscillation), its own line is there by right: only points
                        // shifted clear of their neighbourhood's envelope tell a wrong series.
                        // The neighbourhood: 3 samples, and at least 4 pixels' worth of them.
                        let k = 3 + 4 * points.len() / w as usize;
                        let wrong: Vec<(f64, f64)> = (0..points.len())
                            .filter(|&i| {
                                let near = &points[i.saturating_sub(k)..(i + k + 1).min(points.len())];
                                let top = near.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
                                points[i].1 + shift > top + 0.02 * span
                            })
                            .map(|i| (points[i].0, points[i].1 + shift))
                            .collect();
                        if wrong.len() >= 10 {
                            let miss = drawn_share(&rgb, w, h, &panel.frame, &wrong, &[color]);
                            assert!(miss < 0.3, "{} '{}': shifted {miss:.3} vs {share:.3}", plot.file, source.label);
                        }
                    }
                    checked += 1;
                }
            }
        }
    }
    assert!(checked >= 7, "the series of Figs 2.1 and 2.8 at least ({checked} checked)");
    // Fig. 2.8's IAE chart shows the claims' IAE rows.
    let fig = entry(&run.report, "fig2_8");
    let iae = |name: &str| fig.rows.iter().find(|r| r.name.as_deref() == Some(name)).and_then(|r| r.value).expect(name);
    let chart = fig.plots.iter().find(|p| p.file == "fig2_8_iae.png").expect("the IAE chart");
    let drawn = chart.panels[0].series[0].points.as_ref().expect("points");
    assert_eq!(*drawn, [(1.0, iae("iae_tc1_off")), (2.0, iae("iae_tc2_off")), (3.0, iae("iae_tc3_off"))]);
}

#[test]
fn list_shows_every_figure_and_those_whose_acts_are_missing_as_not_built() {
    let out = reproduce(&["--list".as_ref()]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for e in &catalogue().entries {
        assert!(text.lines().any(|l| l.starts_with(&e.name)), "{} missing from:\n{text}", e.name);
    }
    let line = |name: &str| text.lines().find(|l| l.starts_with(&format!("{name} "))).unwrap().to_string();
    assert!(line("fig2_8").ends_with("ready"), "{}", line("fig2_8"));
    // Each entry as its status says: ready, or what is missing (an ACT being built, its config).
    let (catalogue, search) = (catalogue(), multicon::reproduce::plugin_path(&[]));
    for e in &catalogue.entries {
        let status = multicon::reproduce::status(e, &catalogue.configs, &search);
        assert!(line(&e.name).ends_with(&status.describe()), "{}: {}", e.name, line(&e.name));
        if let Status::NotBuilt(what) = status {
            assert!(what.contains("no plugin") || what.contains("in configs/"), "{}: {what}", e.name);
        }
    }
    // The figures of chapters 2-4 whose ACTs exist are ready.
    for name in ["fig2_1", "fig3_3", "fig3_4", "fig3_9", "fig3_13", "fig3_16", "fig3_21", "fig4_3"] {
        assert!(line(name).ends_with("ready"), "{}", line(name));
    }
}

#[test]
fn an_unknown_figure_is_an_error_that_lists_the_known_ones_and_a_number_names_its_figure() {
    let out = reproduce(&["2.9".as_ref()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("unknown figure '2.9'; known figures: fig2_1 (Fig. 2.1), fig2_8 (Fig. 2.8)"), "{err}");
    assert!(err.contains("fig3_9 (Fig. 3.9, 3.10, 3.11, 3.12, 3.14, 3.15)"), "{err}");
    // "Fig. 2.1" names fig2_1: the report holds that figure only.
    let dir = tempfile::tempdir().unwrap();
    let out = reproduce(&["Fig. 2.1".as_ref(), "--out".as_ref(), dir.path().as_os_str()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: JsonReport = serde_json::from_str(&read(&dir.path().join("report.json"))).unwrap();
    assert_eq!(report.entries.iter().map(|e| e.name.as_str()).collect::<Vec<_>>(), ["fig2_1"]);
    // --verdicts is the whole table, never a part of it.
    let out = reproduce(&["2.1".as_ref(), "--verdicts".as_ref(), dir.path().join("v.md").as_os_str()]);
    assert_eq!(out.status.code(), Some(2));
}

/// A copy of the shipped configs folder (one figure's config, the claims tables given) with the
/// notes beside it, for tables the shipped ones must not be.
fn configs_with(tables: &[(&str, &str)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let (configs, docs) = (dir.path().join("configs"), dir.path().join("docs"));
    std::fs::create_dir_all(configs.join("claims")).unwrap();
    std::fs::create_dir_all(&docs).unwrap();
    let root = workspace_root();
    std::fs::copy(root.join("configs/fig2_1.toml"), configs.join("fig2_1.toml")).unwrap();
    std::fs::copy(root.join("docs/thesis-notes.md"), docs.join("thesis-notes.md")).unwrap();
    for (name, text) in tables {
        std::fs::write(configs.join("claims").join(name), text).unwrap();
    }
    dir
}

#[test]
fn a_claim_that_does_not_hold_is_reported_not_reproduced_and_the_command_exits_3() {
    let shipped = read(&workspace_root().join("configs/claims/fig2_1.toml"));
    // Before the switch the error RMS is 0.15 degC: a claim of 0.01 cannot hold.
    let edited = shipped.replacen("expect = \"< 0.25\"", "expect = \"< 0.01\"", 1);
    assert_ne!(edited, shipped);
    let dir = configs_with(&[("fig2_1.toml", &edited)]);
    let out_dir = dir.path().join("out");
    let configs = dir.path().join("configs");
    let out = reproduce(&["--configs".as_ref(), configs.as_os_str(), "--out".as_ref(), out_dir.as_os_str()]);
    assert_eq!(out.status.code(), Some(3), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.contains("3 claims: 2 reproduced, 1 not reproduced"), "{stdout}");
    assert!(
        stdout.contains("claim 'error RMS before the switch' does not hold: measured 0.147 degC, expected < 0.01 degC"),
        "{stdout}"
    );
    let report: JsonReport = serde_json::from_str(&read(&out_dir.join("report.json"))).unwrap();
    let row = report.entries[0].rows.iter().find(|r| r.label == "error RMS before the switch").unwrap();
    assert_eq!(row.verdict, Verdict::NotReproduced);
    assert!(read(&out_dir.join("index.md")).contains("| error RMS before the switch |"));
}

#[test]
fn a_bad_claims_table_is_refused_naming_its_file_and_row() {
    let shipped = read(&workspace_root().join("configs/claims/fig2_1.toml"));
    let cases = [
        ("measure = \"rms\"", "measure = \"rmss\"", "unknown measure 'rmss'"),
        (
            "expect = \"> 5 * rms_first\"",
            "expect = \"> 5 * rms_frist\"",
            "refers to 'rms_frist', which no row is named",
        ),
        ("signal = \"y - sp\"", "signal = \"y-sp\"", "is not a column name"),
        ("window = [100, 130]", "window = [130, 100]", "window [130, 100] is empty"),
    ];
    for (from, to, message) in cases {
        let dir = configs_with(&[("fig2_1.toml", &shipped.replacen(from, to, 1))]);
        let configs = dir.path().join("configs");
        let out = reproduce(&["--list".as_ref(), "--configs".as_ref(), configs.as_os_str()]);
        assert_eq!(out.status.code(), Some(2), "{to}");
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(err.contains("claims/fig2_1.toml: [[claim]]") && err.contains(message), "{to}: {err}");
    }
    // A column the run does not record is found when it runs, naming the row and the columns.
    let dir =
        configs_with(&[("fig2_1.toml", &shipped.replacen("signal = \"y - sp\"", "signal = \"y - setpoint\"", 1))]);
    let (configs, out_dir) = (dir.path().join("configs"), dir.path().join("out"));
    let out = reproduce(&["--configs".as_ref(), configs.as_os_str(), "--out".as_ref(), out_dir.as_os_str()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains(
            "'error RMS before the switch': no column 'setpoint' in run 'main' (recorded: t, sp, tc, y, valve)"
        ),
        "{err}"
    );
    // A note that is not a heading of docs/thesis-notes.md.
    let dir = configs_with(&[("fig2_1.toml", &shipped.replacen("note = \"Fig. 2.1:", "note = \"Fig 2.1:", 1))]);
    let configs = dir.path().join("configs");
    let out = reproduce(&["--list".as_ref(), "--configs".as_ref(), configs.as_os_str()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8(out.stderr).unwrap().contains("no heading \"Fig 2.1:"));
}

// Fig. 4.21 compares two filters at each R2/R1: a panel per ratio, each drawing that ratio's
// column of both computations' tables (the CSVs the report links), filter 1 first.
#[test]
fn a_compare_plot_draws_each_computations_column_of_one_ratio_per_panel() {
    let run = shared_run();
    let e = entry(&run.report, "fig4_15");
    let plot = e.plots.iter().find(|p| p.file == "fig4_21.png").expect("Fig. 4.21 drawn");
    let table = |name: &str| {
        let c = e.computed.iter().find(|c| c.name == name).expect("computed");
        Csv::read(&run.dir.join(&c.csv[0]))
    };
    let (tc1, tc2) = (table("tc1"), table("tc2"));
    let ratios: Vec<&String> = tc1.header.iter().filter(|h| h.starts_with("r_")).collect();
    assert_eq!(plot.panels.len(), ratios.len(), "a panel per ratio");
    for (panel, column) in plot.panels.iter().zip(ratios) {
        let labels: Vec<&str> = panel.series.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels, ["filter 1 (thermocouple 1)", "filter 2 (thermocouple 2)"]);
        for (source, csv) in panel.series.iter().zip([&tc1, &tc2]) {
            let drawn: Vec<(f64, f64)> = source.points.clone().expect("points");
            let tabled: Vec<(f64, f64)> = csv.column("omega").into_iter().zip(csv.column(column)).collect();
            assert_eq!(drawn.len(), tabled.len(), "{column}");
            for (d, t) in drawn.iter().zip(&tabled) {
                // The CSV holds the values as printed (shortest round trip).
                assert!((d.0 - t.0).abs() < 1e-12 && (d.1 - t.1).abs() < 1e-12, "{column}: {d:?} vs {t:?}");
            }
        }
        // Not the same curve twice: the filters differ (by 0.35 at 5 pi/180 for 30000).
        let gap = panel.series[0].points.as_ref().unwrap().iter().zip(panel.series[1].points.as_ref().unwrap());
        assert!(gap.map(|(a, b)| (a.1 - b.1).abs()).fold(0.0, f64::max) > 0.05, "{column}");
    }
}

#[test]
fn a_filter_of_an_estimate_names_the_variable_its_run_does_not_have() {
    let table = "[figure]\nnumbers = [\"2.1\"]\ncaptions = [\"c\"]\nsection = \"2.1\"\nacts = [\"pid\"]\nsays = \"s\"\n\n[[compute]]\nname = \"f\"\nkind = \"filter_response\"\ndelay = 1\nratios = [300.0]\nestimated = { config = \"fig2_1.toml\", a = \"y\", b = \"rls.b\", at = \"80s\" }\n\n[[claim]]\nlabel = \"dc\"\nsignal = \"r_300\"\nwindow = [0, 1e-9]\nmeasure = \"constant\"\n";
    let dir = configs_with(&[("fig2_1.toml", table)]);
    let (configs, out_dir) = (dir.path().join("configs"), dir.path().join("out"));
    let out = reproduce(&["--configs".as_ref(), configs.as_os_str(), "--out".as_ref(), out_dir.as_os_str()]);
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("fig2_1.toml: no variable 'rls.b'"), "{err}");
}

#[test]
fn a_figure_whose_config_runs_but_has_no_claims_yet_is_listed_as_such() {
    let table = "[figure]\nnumbers = [\"2.1\"]\ncaptions = [\"c\"]\nsection = \"2.1\"\nacts = [\"pid\"]\nsays = \"s\"\n\n[[run]]\nname = \"main\"\nconfig = \"fig2_1.toml\"\n";
    let dir = configs_with(&[("fig2_1.toml", table)]);
    let (configs, out_dir) = (dir.path().join("configs"), dir.path().join("out"));
    let out = reproduce(&["--list".as_ref(), "--configs".as_ref(), configs.as_os_str()]);
    assert!(String::from_utf8(out.stdout).unwrap().contains("runs, but no claims table yet"));
    // Reproduced, it is in the report with its run, not skipped.
    let out = reproduce(&["--configs".as_ref(), configs.as_os_str(), "--out".as_ref(), out_dir.as_os_str()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: JsonReport = serde_json::from_str(&read(&out_dir.join("report.json"))).unwrap();
    assert_eq!((report.entries[0].runs.len(), report.entries[0].rows.len()), (1, 0));
    assert!(report.entries[0].status.contains("no claims table yet"), "{}", report.entries[0].status);
    assert!(read(&out_dir.join("index.md")).contains("| Fig. 2.1 | — | — | — | runs, but no claims table yet"));
}

/// The thesis's text, where the workplace keeps it: `MULTICON_THESIS`, `shared/` beside the
/// checkout or one of its parents, or the workplace's `/work/shared` (a clone made elsewhere on
/// the machine, as CI's is).
fn thesis() -> String {
    let candidates: Vec<PathBuf> = std::env::var_os("MULTICON_THESIS")
        .map(PathBuf::from)
        .into_iter()
        .chain(workspace_root().ancestors().map(|d| d.join("shared/thesis-lau-1990.md")))
        .chain([PathBuf::from("/work/shared/thesis-lau-1990.md")])
        .collect();
    let path = candidates.iter().find(|p| p.is_file()).unwrap_or_else(|| {
        panic!("the thesis's text is not in any of {candidates:?}: set MULTICON_THESIS to thesis-lau-1990.md")
    });
    read(path)
}

/// ASCII letters and digits only, lower case, LaTeX commands dropped: `$\hat{d}=6$` and `d̂=6`,
/// `$\Delta b$` and `Δb` alike.
fn words(s: &str) -> String {
    let mut out = String::new();
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        if c == '\\' {
            while chars.peek().is_some_and(|c| c.is_ascii_alphabetic()) {
                chars.next();
            }
        } else if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        }
    }
    out
}

#[test]
fn the_tables_quote_the_thesis() {
    let thesis = words(&thesis());
    let mut quoted = 0;
    for e in &catalogue().entries {
        let f = &e.figure;
        let claims = e.claims.iter().filter_map(|r| r.says.as_deref());
        let captions = f.captions.iter().map(String::as_str);
        for quote in captions.chain(std::iter::once(f.says.as_str())).chain(claims) {
            // "[...]" leaves words out: the parts are the thesis's, in order.
            let mut from = 0;
            for part in quote.split("[...]").map(words).filter(|p| !p.is_empty()) {
                match thesis[from..].find(&part) {
                    Some(at) => from += at + part.len(),
                    None => panic!("{}: not the thesis's words: {quote:?} (from {part:?})", e.name),
                }
            }
            quoted += 1;
        }
    }
    assert!(quoted > 20, "{quoted}");
}
