//! `multicon reproduce [FIGURE...] [--out DIR] [--list] [--verdicts FILE]`.
//!
//! Exit codes: 0 the report is written and every claim holds as its table says; 1 a failure while
//! running (a config that does not build, I/O, a chart); 2 an invalid command line or claims
//! table (nothing was run); 3 the report is written but a claim or a run check does not hold.

use super::catalogue::Catalogue;
use super::report::{self, Outcome};
use super::{Status, plots, plugin_path, reproduce, status};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct ReproduceArgs {
    /// Figures to reproduce: entry names (fig2_8) or the thesis's numbers (2.8); all when none.
    figures: Vec<String>,
    /// The report's folder: index.html and index.md, the charts (PNG), each run's CSV, report.json.
    #[arg(long, default_value = "reproduction")]
    out: PathBuf,
    /// List the figures known and whether each can be reproduced here; run nothing.
    #[arg(long)]
    list: bool,
    /// Also write the table of verdicts of every figure to FILE: docs/reproduction.md (its links
    /// point into docs/).
    #[arg(long, value_name = "FILE")]
    verdicts: Option<PathBuf>,
    /// The configs folder, with the claims tables in claims/ (default: the configs/ of the
    /// source tree this program was built from).
    #[arg(long, value_name = "DIR")]
    configs: Option<PathBuf>,
    /// Also look for plugins here (before MULTICON_PLUGIN_PATH and the default).
    #[arg(long = "plugin-path", value_name = "DIR")]
    plugin_dirs: Vec<PathBuf>,
}

pub fn run(args: ReproduceArgs) -> ExitCode {
    let configs = args.configs.clone().unwrap_or_else(super::built_in_configs);
    let catalogue = match Catalogue::load(&configs).and_then(|c| check_notes(&c).map(|_| c)) {
        Ok(c) => c,
        Err(e) => return fail(2, &e),
    };
    let mut selected = Vec::new();
    for name in &args.figures {
        match catalogue.find(name) {
            Some(e) if !selected.iter().any(|s: &&super::Entry| s.name == e.name) => selected.push(e),
            Some(_) => {}
            None => return fail(2, &format!("unknown figure '{name}'; known figures: {}", catalogue.known())),
        }
    }
    if selected.is_empty() {
        selected = catalogue.entries.iter().collect();
    } else if args.verdicts.is_some() {
        return fail(2, "--verdicts writes the table of every figure: give no FIGURE with it");
    }
    let search = plugin_path(&args.plugin_dirs);
    if args.list {
        println!("{:<10} {:<24} status", "figure", "thesis");
        for e in &selected {
            let figures = e.figure.numbers.iter().map(|n| format!("Fig. {n}")).collect::<Vec<_>>().join(", ");
            println!("{:<10} {:<24} {}", e.name, figures, status(e, &configs, &search).describe());
        }
        return ExitCode::SUCCESS;
    }
    if let Err(e) = std::fs::create_dir_all(&args.out) {
        return fail(1, &format!("{}: {e}", args.out.display()));
    }
    let started = Instant::now();
    let mut outcomes = Vec::new();
    for entry in selected {
        let status = status(entry, &configs, &search);
        if !matches!(status, Status::Ready | Status::NoClaims) {
            println!("{:<8} {}: {}", entry.name, entry.title(), status.describe());
            outcomes.push(Outcome::NotRun { entry: Box::new(entry.clone()), status });
            continue;
        }
        let one = Instant::now();
        let done = reproduce(entry, &configs, &search, &args.out).and_then(|reproduced| {
            let recordings = reproduced.recordings();
            let rows: Vec<_> = reproduced.setup.iter().chain(&reproduced.claims).cloned().collect();
            let drawn = entry
                .plots
                .iter()
                .map(|p| plots::draw(p, &recordings, &rows, &reproduced.computed))
                .collect::<Result<Vec<_>, _>>()?;
            Ok((reproduced, drawn))
        });
        let (reproduced, drawn) = match done {
            Ok(d) => d,
            Err(e) => return fail(1, &format!("{}: {e}", entry.name)),
        };
        println!("{:<8} {}: {} ({:.2} s)", entry.name, entry.title(), tally(&reproduced), one.elapsed().as_secs_f64());
        for failure in reproduced.failures() {
            println!("         {failure}");
        }
        outcomes.push(Outcome::Done { reproduced: Box::new(reproduced), drawn });
    }
    if let Err(e) = report::write(&outcomes, &catalogue, &args.out) {
        return fail(1, &e);
    }
    if let Some(path) = &args.verdicts {
        if let Err(e) = std::fs::write(path, report::verdict_table(&outcomes)) {
            return fail(1, &format!("{}: {e}", path.display()));
        }
        println!("verdicts: {}", path.display());
    }
    println!(
        "report: {} (open it in a browser), in {:.1} s",
        args.out.join("index.html").display(),
        started.elapsed().as_secs_f64()
    );
    let all_hold = outcomes.iter().all(|o| match o {
        Outcome::Done { reproduced, .. } => reproduced.failures().is_empty(),
        Outcome::NotRun { .. } => true,
    });
    if all_hold { ExitCode::SUCCESS } else { ExitCode::from(3) }
}

/// "12 claims: 11 reproduced, 1 differs".
fn tally(r: &super::Reproduced) -> String {
    use super::Verdict;
    let judged: Vec<Verdict> = r.claims.iter().map(|j| j.verdict).filter(|v| *v != Verdict::Measured).collect();
    let count = |v: Verdict| judged.iter().filter(|&&x| x == v).count();
    let mut parts = vec![format!("{} reproduced", count(Verdict::Reproduced))];
    for v in [Verdict::Differs, Verdict::NotReproduced] {
        if count(v) > 0 {
            parts.push(format!("{} {}", count(v), v.text()));
        }
    }
    format!("{} claims: {}", judged.len(), parts.join(", "))
}

/// Every `note` and `differs` of the tables names a heading of `docs/thesis-notes.md` (beside
/// the configs folder), so the report's links lead somewhere.
pub fn check_notes(catalogue: &Catalogue) -> Result<(), String> {
    let path = catalogue.configs.join("..").join("docs").join("thesis-notes.md");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let headings: Vec<&str> =
        text.lines().filter(|l| l.starts_with('#')).map(|l| l.trim_start_matches('#').trim()).collect();
    for entry in &catalogue.entries {
        let rows = entry.setup.iter().chain(&entry.claims).filter_map(|r| r.differs.as_deref());
        for note in entry.figure.note.as_deref().into_iter().chain(rows) {
            if !headings.contains(&note) {
                return Err(format!("{}: no heading \"{note}\" in {}", entry.file.display(), path.display()));
            }
        }
    }
    Ok(())
}

fn fail(code: u8, message: &str) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(code)
}
