//! What to stream to Rerun and how: the `[rerun]` config section, checked, plus the command
//! line's `--rrd` and `--spawn-viewer`.

use crate::config::RerunSection;
use crate::diag::Reporter;
use std::path::PathBuf;
use std::time::Duration;

/// What the recorder does when its queue is full: drop the tick's sample and count it (the
/// control path never waits), or wait for the recorder thread (every tick is recorded).
pub use crate::handoff::WhenFull;

/// Chunks per segment by default: about 10 MB of footer index at most; on the default job (17
/// entities a batch) a segment holds about 250 000 ticks.
pub const DEFAULT_SEGMENT_CHUNKS: usize = 4096;

/// Tasks are timed on ticks at least this far apart by default: every tick of a loop of 100 ms
/// or slower, every 100th of a 1 kHz one (a clock read per task, 100-350 ns each on a virtual
/// machine, would otherwise cost a loop of many small steps more than recording its values).
pub const DEFAULT_TASK_TIMING: Duration = Duration::from_millis(100);

#[derive(Debug, Clone, PartialEq)]
pub struct RerunSettings {
    /// Write a recording to this file.
    pub save: Option<PathBuf>,
    /// Start a viewer and stream to it.
    pub spawn: bool,
    /// Stream to a running viewer at this URL.
    pub connect: Option<String>,
    /// Most frequency-response/pole-zero updates per transfer function per second of run time.
    pub tf_rate: f64,
    pub bode_points: usize,
    pub bode_decades: f64,
    /// Samples (one per tick) the queue to the recorder thread holds.
    pub queue: usize,
    /// `None`: wait on simulated time, drop in real time.
    pub when_full: Option<WhenFull>,
    /// Chunks (one entity's rows of one batch) per segment of the saved file: the footer
    /// index of the open segment, held in memory, is about 2.5 KB per chunk.
    pub segment_chunks: usize,
    /// Each task's step time is measured and logged on ticks at least this far apart in run
    /// time (every tick of a loop this slow or slower); the whole tick's time on every tick.
    pub task_timing: Duration,
}

impl Default for RerunSettings {
    fn default() -> Self {
        RerunSettings {
            save: None,
            spawn: false,
            connect: None,
            tf_rate: 10.0,
            bode_points: 200,
            bode_decades: 3.0,
            queue: 4096,
            when_full: None,
            segment_chunks: DEFAULT_SEGMENT_CHUNKS,
            task_timing: DEFAULT_TASK_TIMING,
        }
    }
}

impl RerunSettings {
    /// True when there is somewhere to send the data.
    pub fn is_enabled(&self) -> bool {
        self.save.is_some() || self.spawn || self.connect.is_some()
    }

    /// The policy for a run on the simulated (`true`) or real-time clock.
    pub fn when_full_for(&self, simulated: bool) -> WhenFull {
        self.when_full.unwrap_or(if simulated { WhenFull::Wait } else { WhenFull::Drop })
    }
}

/// Check a `[rerun]` section, reporting each bad value at its place.
pub fn from_config(section: &RerunSection, r: &mut Reporter) -> RerunSettings {
    let mut s = RerunSettings {
        save: section.save.as_ref().map(|p| PathBuf::from(p.get_ref())),
        spawn: section.spawn.as_ref().is_some_and(|b| *b.get_ref()),
        connect: section.connect.as_ref().map(|c| c.get_ref().clone()),
        ..RerunSettings::default()
    };
    if let Some(rate) = &section.tf_rate {
        match *rate.get_ref() {
            v if v > 0.0 && v.is_finite() => s.tf_rate = v,
            v => r.error(rate.span(), format!("rerun.tf_rate must be a positive number per second, got {v}")),
        }
    }
    if let Some(points) = &section.bode_points {
        match *points.get_ref() {
            n @ 2..=100_000 => s.bode_points = n as usize,
            n => r.error(points.span(), format!("rerun.bode_points must be 2 to 100000, got {n}")),
        }
    }
    if let Some(decades) = &section.bode_decades {
        match *decades.get_ref() {
            v if v > 0.0 && v <= 12.0 => s.bode_decades = v,
            v => r.error(decades.span(), format!("rerun.bode_decades must be above 0 and at most 12, got {v}")),
        }
    }
    if let Some(queue) = &section.queue {
        match *queue.get_ref() {
            n @ 1..=1_000_000 => s.queue = n as usize,
            n => r.error(queue.span(), format!("rerun.queue must be 1 to 1000000 ticks, got {n}")),
        }
    }
    if let Some(chunks) = &section.segment_chunks {
        match *chunks.get_ref() {
            n @ 1..=1_000_000 => s.segment_chunks = n as usize,
            n => r.error(chunks.span(), format!("rerun.segment_chunks must be 1 to 1000000 chunks, got {n}")),
        }
    }
    if let Some(every) = &section.task_timing {
        match crate::duration::parse_duration(every.get_ref()) {
            Ok(d) => s.task_timing = d,
            Err(e) => r.error(every.span(), format!("rerun.task_timing: {e}")),
        }
    }
    if let Some(policy) = &section.when_full {
        match policy.get_ref().as_str() {
            "drop" => s.when_full = Some(WhenFull::Drop),
            "wait" => s.when_full = Some(WhenFull::Wait),
            other => r.error(policy.span(), format!("rerun.when_full must be \"drop\" or \"wait\", not \"{other}\"")),
        }
    }
    if let Some(url) = &section.connect
        && !url.get_ref().starts_with("rerun+http")
    {
        r.error(
            url.span(),
            format!("rerun.connect must be a URL like rerun+http://127.0.0.1:9876/proxy, not \"{}\"", url.get_ref()),
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::Source;

    fn settings(text: &str) -> Result<RerunSettings, String> {
        let source = Source::new("c.toml", text);
        let config = crate::config::parse(&source).map_err(|e| e.to_string())?;
        let mut r = Reporter::new(&source);
        let s = from_config(&config.rerun, &mut r);
        r.finish(s).map_err(|e| e.to_string())
    }

    #[test]
    fn no_section_logs_nothing() {
        let s = settings("").unwrap();
        assert!(!s.is_enabled());
        assert_eq!(s, RerunSettings::default());
    }

    #[test]
    fn sinks_and_knobs_are_read() {
        let s = settings(
            "[rerun]\nsave = \"a.rrd\"\nspawn = true\ntf_rate = 2.5\nbode_points = 50\nqueue = 8\nwhen_full = \"drop\"\n\
             segment_chunks = 100\ntask_timing = \"1s\"\n",
        )
        .unwrap();
        assert_eq!(s.save, Some(PathBuf::from("a.rrd")));
        assert!(s.spawn && s.is_enabled());
        assert_eq!((s.tf_rate, s.bode_points, s.queue, s.segment_chunks), (2.5, 50, 8, 100));
        assert_eq!(s.task_timing, Duration::from_secs(1));
        assert_eq!(s.when_full_for(true), WhenFull::Drop);
        assert_eq!(RerunSettings::default().when_full_for(true), WhenFull::Wait);
        assert_eq!(RerunSettings::default().when_full_for(false), WhenFull::Drop);
    }

    #[test]
    fn bad_values_are_reported_at_their_line() {
        let err = settings("[rerun]\nsave = \"a.rrd\"\nbode_points = 1\nwhen_full = \"block\"\n").unwrap_err();
        assert!(err.contains("c.toml:3") && err.contains("bode_points"), "{err}");
        assert!(err.contains("c.toml:4") && err.contains("\"drop\" or \"wait\""), "{err}");
        let err = settings("[rerun]\nconnect = \"localhost:9876\"\n").unwrap_err();
        assert!(err.contains("rerun+http"), "{err}");
    }
}
