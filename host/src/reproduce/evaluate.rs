//! Judging an entry's rows on its runs: each row's measured value, and its verdict.

use super::catalogue::{Entry, Quantity, Row};
use super::compute::Computed;
use super::relation::Expectation;
use super::run::Recording;
use std::collections::HashMap;

/// What became of a claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// The relation holds: the run shows what the thesis says.
    Reproduced,
    /// The relation holds, and it is where the run differs from the thesis's words, for the
    /// reason the row's `differs` note gives.
    Differs,
    /// The relation does not hold, or the measure has no value.
    NotReproduced,
    /// A figure of merit with no expectation.
    Measured,
}

impl Verdict {
    /// Whether the row is as its table expects (what the scenario tests assert).
    pub fn holds(self) -> bool {
        self != Verdict::NotReproduced
    }

    pub fn text(self) -> &'static str {
        match self {
            Verdict::Reproduced => "reproduced",
            Verdict::Differs => "differs",
            Verdict::NotReproduced => "not reproduced",
            Verdict::Measured => "measured",
        }
    }
}

/// One row judged.
#[derive(Debug, Clone)]
pub struct Judged {
    pub row: Row,
    /// The unit of the signal measured (of the value, for a computed value).
    pub signal_unit: String,
    /// The measured value, or why there is none.
    pub value: Result<f64, String>,
    /// The value the relation compares with (its terms with the rows' values), if it has one.
    pub against: Option<f64>,
    pub verdict: Verdict,
}

impl Judged {
    /// The unit of the measured value.
    pub fn unit(&self) -> String {
        match &self.row.quantity {
            Quantity::Measured { measure, .. } => measure.unit(&self.signal_unit),
            Quantity::Value(_) => self.signal_unit.clone(),
        }
    }
}

/// An entry's rows judged on its recordings (by run name) and computations. An error is a table
/// that does not fit its runs (a column that is not recorded, a window outside the run).
pub fn judge(
    entry: &Entry,
    recordings: &HashMap<String, Recording>,
    computed: &[Computed],
) -> Result<(Vec<Judged>, Vec<Judged>), String> {
    let measure = |row: &Row| -> Result<(Result<f64, String>, String), String> {
        let at = |e: String| format!("{}: '{}': {e}", entry.file.display(), row.label);
        let computation = computed.iter().find(|c| c.compute.name == row.run);
        match (&row.quantity, computation) {
            (Quantity::Value(name), Some(c)) => c.value(name).map_err(at),
            (Quantity::Value(_), None) => Err(at(format!("'{}' is not a computation", row.run))),
            (Quantity::Measured { table, signal, window, measure }, c) => {
                let recording = match c {
                    Some(c) => c.table(table.as_deref()).map_err(at)?,
                    None => &recordings[&row.run],
                };
                let (from, to) = recording.rows_in(*window).map_err(at)?;
                let x = signal.evaluate(recording, from, to).map_err(at)?;
                let unit = signal.unit(recording).map_err(at)?;
                Ok((measure.apply(&x).map_err(|e| e.to_string()), unit))
            }
        }
    };
    let all: Vec<&Row> = entry.setup.iter().chain(&entry.claims).collect();
    let measured = all.iter().map(|r| measure(r)).collect::<Result<Vec<_>, String>>()?;
    let by_name: HashMap<&str, &Result<f64, String>> =
        all.iter().zip(&measured).filter_map(|(r, (v, _))| Some((r.name.as_deref()?, v))).collect();
    let judged: Vec<Judged> = all
        .iter()
        .zip(&measured)
        .map(|(row, (value, signal_unit))| {
            let (verdict, against) = verdict(row, value, &by_name);
            Judged { row: (*row).clone(), signal_unit: signal_unit.clone(), value: value.clone(), against, verdict }
        })
        .collect();
    let (setup, claims) = judged.split_at(entry.setup.len());
    Ok((setup.to_vec(), claims.to_vec()))
}

fn verdict(
    row: &Row,
    value: &Result<f64, String>,
    rows: &HashMap<&str, &Result<f64, String>>,
) -> (Verdict, Option<f64>) {
    let Some(expect) = &row.expect else { return (Verdict::Measured, None) };
    let Ok(v) = value else { return (Verdict::NotReproduced, None) };
    let against = expect.rhs.value(|name| rows.get(name).and_then(|r| r.as_ref().ok()).copied());
    let holds = against.is_some_and(|a| Expectation::holds(expect, *v, a));
    let verdict = match (holds, &row.differs) {
        (false, _) => Verdict::NotReproduced,
        (true, Some(_)) => Verdict::Differs,
        (true, None) => Verdict::Reproduced,
    };
    (verdict, against)
}
