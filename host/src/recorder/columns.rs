//! Per-tick scalars gathered into columns and sent with one `send_columns` call per entity per
//! batch, rather than one `log` call per entity per tick.
//!
//! A `log` call costs the same fixed work (a row, its time context, the micro-batcher) for one
//! value as for many, and a 1 kHz loop of 50 signals makes 100 of them per tick: on a two-core
//! machine the recorder thread then takes a core from the control path. A column carries its own
//! timelines, so a batch logs exactly what the rows would have.

use re_sdk::log::TimeColumn;
use re_sdk::{EntityPath, RecordingStream, RecordingStreamResult};
use re_sdk_types::archetypes::Scalars;

/// The timelines of one row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowTime {
    /// `time`: the tick's nominal time in seconds.
    pub time: f64,
    /// `tick`: the loop's tick number.
    pub tick: u64,
    /// `wall_time` (ns since the epoch), in real-time runs only.
    pub wall_ns: Option<u128>,
}

/// The rows of one entity's `Scalars`, all of one width, not yet sent.
pub struct ScalarColumn {
    path: EntityPath,
    width: usize,
    times: Vec<f64>,
    ticks: Vec<i64>,
    walls: Vec<i64>,
    values: Vec<f64>,
}

impl ScalarColumn {
    /// A column of rows of `width` values each.
    pub fn new(path: EntityPath, width: usize) -> ScalarColumn {
        ScalarColumn { path, width, times: Vec::new(), ticks: Vec::new(), walls: Vec::new(), values: Vec::new() }
    }

    pub fn path(&self) -> &EntityPath {
        &self.path
    }

    pub fn rows(&self) -> usize {
        self.ticks.len()
    }

    /// Add a row. `values` must have the column's width: a series' width is fixed by the pool.
    pub fn push(&mut self, at: RowTime, values: &[f64]) {
        debug_assert_eq!(values.len(), self.width, "{}: row width", self.path);
        self.times.push(at.time);
        self.ticks.push(at.tick as i64);
        // Either every row of a run has a wall time or none has.
        if let Some(ns) = at.wall_ns {
            self.walls.push(ns as i64);
        }
        self.values.extend_from_slice(values);
    }

    /// Send the rows gathered so far as one chunk and start again (keeping the capacity).
    pub fn send(&mut self, rec: &RecordingStream) -> RecordingStreamResult<()> {
        if self.ticks.is_empty() {
            return Ok(());
        }
        let mut indexes = vec![
            TimeColumn::new_duration_secs("time", self.times.iter().copied()),
            TimeColumn::new_sequence("tick", self.ticks.iter().copied()),
        ];
        if self.walls.len() == self.ticks.len() {
            indexes.push(TimeColumn::new_timestamp_nanos_since_epoch("wall_time", self.walls.iter().copied()));
        }
        let scalars = Scalars::update_fields().with_scalars(self.values.iter().copied());
        let result = match scalars.columns(std::iter::repeat_n(self.width, self.ticks.len())) {
            Ok(columns) => rec.send_columns(self.path.clone(), indexes, columns),
            Err(e) => Err(e.into()),
        };
        self.times.clear();
        self.ticks.clear();
        self.walls.clear();
        self.values.clear();
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_gather_until_sent_and_the_column_starts_again() {
        let (rec, storage) = re_sdk::RecordingStreamBuilder::new("columns-test").memory().unwrap();
        let mut column = ScalarColumn::new("/a/b".into(), 2);
        for tick in 0..3u64 {
            let at = RowTime { time: tick as f64 * 0.5, tick, wall_ns: None };
            column.push(at, &[tick as f64, -(tick as f64)]);
        }
        assert_eq!(column.rows(), 3);
        column.send(&rec).unwrap();
        assert_eq!(column.rows(), 0, "sent rows are gone");
        column.send(&rec).unwrap(); // nothing to send: no empty chunk
        rec.flush_blocking().unwrap();

        let chunks: Vec<_> = storage
            .take()
            .into_iter()
            .filter_map(|msg| match msg {
                re_sdk::log::LogMsg::ArrowMsg(_, arrow) => re_sdk::log::Chunk::from_arrow_msg(&arrow).ok(),
                _ => None,
            })
            .filter(|c| c.entity_path() == &EntityPath::from("/a/b"))
            .collect();
        assert_eq!(chunks.len(), 1, "one chunk for the three rows");
        let chunk = &chunks[0];
        assert_eq!(chunk.num_rows(), 3);
        let timelines: Vec<String> = chunk.timelines().keys().map(|t| t.to_string()).collect();
        assert!(timelines.contains(&"time".into()) && timelines.contains(&"tick".into()), "{timelines:?}");
        assert!(!timelines.contains(&"wall_time".into()), "no wall time given, none logged");
    }
}
