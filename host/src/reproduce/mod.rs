//! `multicon reproduce`: the thesis's figures regenerated from the shipped scenario configs, and
//! its claims about them judged, as a report a student can read.
//!
//! - [`catalogue`]: the claims tables (`configs/claims/*.toml`), one per entry: the thesis's
//!   captions and words, the runs, the rows (signal, window, measure, expected relation), the
//!   plots. The scenario tests read the same tables, so a test and the report cannot disagree.
//! - [`signal`], [`measures`], [`relation`]: a row's parts.
//! - [`run`]: a config run on simulated time in this process, its historian read back.
//! - [`compute`]: computed figures (a root locus, a study of many runs): tables, values, a chart.
//! - [`evaluate`]: rows judged ([`Verdict`]).
//! - [`plots`]: plot descriptions drawn as charts ([`crate::chart`]).
//! - [`document`], [`report`]: the page, in Markdown and HTML, and the table of verdicts.
//! - [`command`]: the command line.

pub mod catalogue;
pub mod command;
pub mod compute;
pub mod document;
pub mod evaluate;
pub mod measures;
pub mod plots;
pub mod relation;
pub mod report;
pub mod run;
pub mod signal;

pub use catalogue::{Catalogue, Entry};
pub use compute::Computed;
pub use evaluate::{Judged, Verdict};

use crate::ffi::plugin::{PluginRegistry, default_search_path, env_search_path};
use run::Recording;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Whether an entry can be reproduced here.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Status {
    /// Its configs and ACTs exist, and it has claims.
    Ready,
    /// Its configs and ACTs exist but its table has no claims yet.
    NoClaims,
    /// A config or an ACT plugin is missing (what is).
    NotBuilt(String),
}

impl Status {
    pub fn describe(&self) -> String {
        match self {
            Status::Ready => "ready".into(),
            Status::NoClaims => "runs, but no claims table yet (add [[claim]] rows)".into(),
            Status::NotBuilt(what) => format!("ACT not built yet: {what}"),
        }
    }
}

/// The plugin path a figure's runs use: `extra`, `MULTICON_PLUGIN_PATH`, next to the program.
pub fn plugin_path(extra: &[PathBuf]) -> Vec<PathBuf> {
    extra.iter().cloned().chain(env_search_path()).chain(default_search_path()).collect()
}

/// Whether `entry`'s configs exist in `configs` and its ACTs on the plugin path.
pub fn status(entry: &Entry, configs: &Path, plugin_path: &[PathBuf]) -> Status {
    let mut registry = PluginRegistry::new(plugin_path.to_vec());
    let acts: Vec<&str> =
        entry.figure.acts.iter().filter(|act| registry.get(act, configs).is_err()).map(String::as_str).collect();
    let named = entry.runs.iter().map(|r| r.config.as_str()).chain(entry.computes.iter().filter_map(|c| c.config()));
    let configs: Vec<&str> = named.filter(|c| !configs.join(c).is_file()).collect();
    let mut missing = Vec::new();
    if !acts.is_empty() {
        missing.push(format!("no plugin {} on the plugin path", acts.join(", ")));
    }
    if !configs.is_empty() {
        missing.push(format!("no {} in configs/", configs.join(", ")));
    }
    if !missing.is_empty() {
        Status::NotBuilt(missing.join("; "))
    } else if entry.claims.is_empty() {
        Status::NoClaims
    } else {
        Status::Ready
    }
}

/// A check of a run itself (its length, its faults), which the rows' windows rely on.
#[derive(Debug, Clone, PartialEq)]
pub struct RunCheck {
    pub what: String,
    pub ok: bool,
}

/// One run of an entry: its table section, what it recorded, and where its CSV is.
#[derive(Debug, Clone)]
pub struct Ran {
    pub section: catalogue::RunSection,
    pub recording: Recording,
    pub csv: PathBuf,
}

/// An entry reproduced: its runs and computations, its rows judged.
#[derive(Debug, Clone)]
pub struct Reproduced {
    pub entry: Entry,
    pub runs: Vec<Ran>,
    pub computed: Vec<Computed>,
    pub run_checks: Vec<RunCheck>,
    pub setup: Vec<Judged>,
    pub claims: Vec<Judged>,
}

impl Reproduced {
    /// The recordings by run name.
    pub fn recordings(&self) -> HashMap<String, Recording> {
        self.runs.iter().map(|r| (r.section.name.clone(), r.recording.clone())).collect()
    }

    /// What does not hold: failed run checks, setup rows and claims, one line each with its
    /// value, and rows whose unit is a port's reference that the wiring left unresolved. Empty:
    /// the entry reproduces as its table says (what the scenario tests assert).
    pub fn failures(&self) -> Vec<String> {
        let checks = self.run_checks.iter().filter(|c| !c.ok).map(|c| format!("run check failed: {}", c.what));
        let rows = self.setup.iter().map(|j| ("setup", j)).chain(self.claims.iter().map(|j| ("claim", j)));
        let all = rows.clone();
        let rows = rows
            .filter(|(_, j)| !j.verdict.holds())
            .map(|(kind, j)| format!("{kind} '{}' does not hold: {}", j.row.label, report::value_and_expectation(j)));
        // A port's "=y" or "Δ=y" says how its unit relates to another port's: the wiring
        // resolves it, and an unresolved one is no unit to print.
        let units = all
            .filter(|(_, j)| !matches!(crate::units::declared(&j.signal_unit), crate::units::Declared::Unit(_)))
            .map(|(kind, j)| format!("{kind} '{}' has the unresolved unit '{}'", j.row.label, j.signal_unit));
        checks.chain(rows).chain(units).collect()
    }
}

/// Run an entry's configs (their CSVs written into `out`, as `<config stem>.csv`) and its
/// computations, and judge its rows. Drawing is separate ([`plots::draw`]).
pub fn reproduce(entry: &Entry, configs: &Path, plugin_path: &[PathBuf], out: &Path) -> Result<Reproduced, String> {
    let mut runs = Vec::new();
    let mut run_checks = Vec::new();
    for section in &entry.runs {
        let config = configs.join(&section.config);
        let stem = Path::new(&section.config).file_stem().map(|s| s.to_string_lossy().into_owned());
        let csv = out.join(format!("{}.csv", stem.unwrap_or_else(|| section.name.clone())));
        let recording = run::run_config(&section.name, &config, plugin_path, &csv)?;
        if let Some(samples) = section.samples {
            run_checks.push(RunCheck {
                what: format!("run '{}' records {samples} samples (recorded {})", section.name, recording.samples()),
                ok: recording.samples() == samples,
            });
        }
        let faults = if recording.faults.is_empty() { "none".to_string() } else { recording.faults.join("; ") };
        run_checks.push(if section.faults_expected {
            RunCheck {
                what: format!("run '{}': a task faults, as the thesis's does (faults: {faults})", section.name),
                ok: !recording.faults.is_empty(),
            }
        } else {
            RunCheck {
                what: format!("run '{}': no task faults (faults: {faults})", section.name),
                ok: recording.faults.is_empty(),
            }
        });
        if !recording.refused.is_empty() {
            run_checks.push(RunCheck {
                what: format!("run '{}': its schedule was refused: {}", section.name, recording.refused.join("; ")),
                ok: false,
            });
        }
        runs.push(Ran { section: section.clone(), recording, csv });
    }
    let computed = entry
        .computes
        .iter()
        .map(|c| c.run(configs, plugin_path).map_err(|e| format!("[[compute]] '{}': {e}", c.name)))
        .collect::<Result<Vec<_>, _>>()?;
    let recordings = runs.iter().map(|r| (r.section.name.clone(), r.recording.clone())).collect();
    let (setup, claims) = evaluate::judge(entry, &recordings, &computed)?;
    Ok(Reproduced { entry: entry.clone(), runs, computed, run_checks, setup, claims })
}

/// The configs folder of the source tree this program was built from (the default of
/// `--configs`).
pub fn built_in_configs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(|root| root.join("configs")).unwrap_or_else(|| "configs".into())
}
