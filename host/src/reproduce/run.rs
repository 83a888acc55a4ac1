//! Running a figure's config on simulated time, in this process, as the scenario tests do: its
//! first historian writes a CSV file, which is read back with the units its ports declare. A
//! computation's tables ([`super::compute`]) are recordings too, keyed by a column.

use crate::engine::{Engine, RunOptions};
use crate::historian::Table;
use crate::pool::column_names;
use crate::wiring::{ClockKind, System};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

/// One run of a config, as its historian recorded it, or a computation's table.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The run's (or computation's) name in its figure's table.
    pub run: String,
    pub table: Table,
    /// The column a window's bounds are values of (a computed table's λ or model delay);
    /// `None`: the row index, the sample of a run.
    pub key: Option<String>,
    /// Column → the unit its variable's ports declare (absent: none).
    units: HashMap<String, String>,
    /// The historian loop's period, in seconds.
    pub period: f64,
    /// Faults of tasks during the run (each names the instance).
    pub faults: Vec<String>,
    /// Changes of a `[[schedule]]` that a plugin refused.
    pub refused: Vec<String>,
    /// Wall time of the run.
    pub wall: Duration,
}

impl Recording {
    /// A recording from a table (tests, and files read back).
    pub fn from_table(run: &str, table: Table, units: HashMap<String, String>, period: f64) -> Recording {
        Recording {
            run: run.into(),
            table,
            key: None,
            units,
            period,
            faults: Vec::new(),
            refused: Vec::new(),
            wall: Duration::ZERO,
        }
    }

    /// A computed table whose windows select rows by the values of column `key` (in order).
    pub fn keyed(table: Table, units: HashMap<String, String>, key: &str) -> Recording {
        Recording { key: Some(key.into()), ..Recording::from_table("", table, units, 0.0) }
    }

    /// The same, called `run`.
    pub fn named(self, run: &str) -> Recording {
        Recording { run: run.into(), ..self }
    }

    /// The rows `from..to` a window `[first, one past the last)` selects: the samples of a run,
    /// the rows whose key lies in it for a computed table.
    pub fn rows_in(&self, (first, end): (f64, f64)) -> Result<(usize, usize), String> {
        let Some(key) = &self.key else { return Ok((first as usize, end as usize)) };
        let x = self.column(key)?;
        let (from, to) = (x.partition_point(|&v| v < first), x.partition_point(|&v| v < end));
        if from >= to {
            return Err(format!("no row of '{}' has {key} in [{first}, {end})", self.run));
        }
        Ok((from, to))
    }

    /// The values of a column, or an error listing the recorded ones.
    pub fn column(&self, name: &str) -> Result<Vec<f64>, String> {
        self.table.column(name).ok_or_else(|| {
            format!("no column '{name}' in run '{}' (recorded: {})", self.run, self.table.header.join(", "))
        })
    }

    /// The unit a column's ports declare ("" when none does).
    pub fn unit(&self, column: &str) -> &str {
        self.units.get(column).map_or("", String::as_str)
    }

    pub fn samples(&self) -> usize {
        self.table.rows.len()
    }
}

/// Build and run the config at `config` for its `run.duration` on simulated time, its first
/// historian's file replaced by `csv`.
pub fn run_config(run: &str, config: &Path, plugin_path: &[PathBuf], csv: &Path) -> Result<Recording, String> {
    let system = crate::wiring::load(Some(config), plugin_path)?;
    let until = system.duration.ok_or_else(|| format!("{}: sets no run.duration", config.display()))?;
    let Some(historian) = system.historians.first() else {
        return Err(format!("{}: has no [[historian]]: a figure's run must record its signals", config.display()));
    };
    let period = system.loops[historian.loop_index].period.as_secs_f64();
    let units = column_units(&system, &historian.variables);
    let mut engine = Engine::new(system, Some(csv)).map_err(|e| format!("{}: {e:#}", config.display()))?;
    let options = RunOptions {
        clock: ClockKind::Simulated,
        until: Some(until),
        stop: Arc::new(AtomicBool::new(false)),
        progress: false,
    };
    let started = Instant::now();
    let report = engine.run(&options);
    let wall = started.elapsed();
    drop(engine);
    let table = Table::read(csv)?;
    Ok(Recording {
        run: run.into(),
        table,
        key: None,
        units,
        period,
        faults: report.loops.iter().flat_map(|l| l.faults.iter().cloned()).collect(),
        refused: report.schedule_refused,
        wall,
    })
}

/// The unit of each recorded column: its variable's, as the wiring resolved it
/// ([`crate::units::resolve`]: the writer port's, or the unit of a port that reads it).
fn column_units(system: &System, variables: &[usize]) -> HashMap<String, String> {
    let mut units = HashMap::new();
    for &id in variables {
        let var = system.pool.get(id);
        if !var.unit.is_empty() {
            for column in column_names(&var.name, var.shape) {
                units.insert(column, var.unit.clone());
            }
        }
    }
    units
}
