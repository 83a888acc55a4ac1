//! Snapshots: a run's whole state at a tick boundary, in one file, and a run resumed from it.
//!
//! A snapshot holds what the ticks to come depend on: every pool variable's value and quality;
//! each loop's next tick, mode, counts and faults; each instance's saved state (its plugin's
//! `save_state`), with its plugin's name and version; how far the `[[schedule]]` has got; each
//! historian's place in its file and each `[[summary]]` entry's sums. With these, a simulated run
//! resumed from a snapshot computes, from that tick on, the values the uninterrupted run
//! computes, bit for bit (`tests/tests/e2e/resume.rs` checks it for every shipped config).
//!
//! Parameters are in the pool, not in the instances' states: a resumed instance is created from
//! the config and then given the parameters the snapshot holds, all at once as an operator's
//! set is, before its state is loaded.
//!
//! The file is written whole to a temporary name beside it, synced, and renamed over the old
//! one: a run killed while writing leaves the previous snapshot. A checksum ends the file; a
//! snapshot of another config (its text differs), of other plugin versions, or whose states an
//! instance refuses, is refused with the reason, and nothing runs.

use super::{Engine, LoopRuntime};
use crate::bytes::{ByteReader, ByteWriter, fnv1a};
use crate::historian::Historian;
use crate::plan::ParamChange;
use crate::pool::Quality;
use multicon_sdk::{Mode, Role};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The file's first bytes, then the format's version.
const MAGIC: &[u8] = b"MULTICON SNAPSHOT\n";
const FORMAT: u64 = 1;

/// When and where a run writes snapshots (`--snapshot-every`, `--snapshot`).
#[derive(Debug, Clone)]
pub struct SnapshotPolicy {
    pub path: PathBuf,
    /// Every this much run time (at the first tick boundary at or after each multiple), and
    /// when the run ends; `None`: only when asked (operator `snapshot`).
    pub every: Option<Duration>,
}

/// A snapshot written: where, and the run time it resumes at.
#[derive(Debug, Clone)]
pub struct Taken {
    pub path: PathBuf,
    pub time: f64,
    pub bytes: usize,
}

/// A snapshot read back and checked for damage (not yet against a config).
#[derive(Debug)]
pub struct Snapshot {
    config_name: String,
    config_hash: u64,
    /// Run time of the tick boundary it was taken at (the next due tick), ns.
    pub time_ns: u128,
    scheduled: usize,
    variables: Vec<(String, Vec<f64>, Quality)>,
    loops: Vec<SavedLoop>,
    historians: Vec<(String, u64, u64)>,
    summaries: Vec<Vec<u8>>,
}

#[derive(Debug)]
struct SavedLoop {
    name: String,
    period_ns: u64,
    next_tick: u64,
    mode: Mode,
    ticks: u64,
    overruns: u64,
    faults: Vec<String>,
    tasks: Vec<SavedTask>,
}

#[derive(Debug)]
struct SavedTask {
    instance: String,
    plugin: String,
    version: String,
    faulted: Option<String>,
    held: bool,
    state: Vec<u8>,
}

impl Snapshot {
    /// Read and check a snapshot file: its format, its checksum, its structure.
    pub fn read(path: &Path) -> Result<Snapshot, String> {
        let bytes = std::fs::read(path).map_err(|e| format!("cannot read it: {e}"))?;
        Snapshot::parse(&bytes)
    }

    fn parse(bytes: &[u8]) -> Result<Snapshot, String> {
        if !bytes.starts_with(MAGIC) {
            return Err("not a Multicon snapshot (it does not start as one)".into());
        }
        if bytes.len() < MAGIC.len() + 16 {
            return Err("cut short: no room for its format and checksum".into());
        }
        let (body, sum) = bytes.split_at(bytes.len() - 8);
        if fnv1a(body) != u64::from_le_bytes(sum.try_into().expect("8 bytes")) {
            return Err("damaged: its checksum does not match its contents".into());
        }
        let mut r = ByteReader::new(&body[MAGIC.len()..]);
        let format = r.u64("the format")?;
        if format != FORMAT {
            return Err(format!("format {format}; this multicon reads format {FORMAT}"));
        }
        let config_name = r.str("the config's name")?;
        let config_hash = r.u64("the config's checksum")?;
        let time_ns = r.u128("the time")?;
        let scheduled = r.u64("the schedule's progress")? as usize;
        let n = r.len("the variables", 17)?;
        let mut variables = Vec::with_capacity(n);
        for _ in 0..n {
            let name = r.str("a variable's name")?;
            let data = r.f64s(&name)?;
            let code = r.u8(&name)?;
            let quality = Quality::from_code(code)
                .ok_or_else(|| format!("variable '{name}': quality {code} is none of good, stale, bad"))?;
            variables.push((name, data, quality));
        }
        let n = r.len("the loops", 8)?;
        let mut loops = Vec::with_capacity(n);
        for _ in 0..n {
            let name = r.str("a loop's name")?;
            let what = format!("loop '{name}'");
            let (period_ns, next_tick) = (r.u64(&what)?, r.u64(&what)?);
            let mode = if r.bool(&what)? { Mode::Auto } else { Mode::Manual };
            let (ticks, overruns) = (r.u64(&what)?, r.u64(&what)?);
            let faults = (0..r.len(&what, 8)?).map(|_| r.str(&what)).collect::<Result<_, _>>()?;
            let mut tasks = Vec::new();
            for _ in 0..r.len(&what, 8)? {
                let instance = r.str(&what)?;
                let what = format!("instance '{instance}'");
                tasks.push(SavedTask {
                    plugin: r.str(&what)?,
                    version: r.str(&what)?,
                    faulted: r.opt_str(&what)?,
                    held: r.bool(&what)?,
                    state: r.block(&what)?.to_vec(),
                    instance,
                });
            }
            loops.push(SavedLoop { name, period_ns, next_tick, mode, ticks, overruns, faults, tasks });
        }
        let mut historians = Vec::new();
        for _ in 0..r.len("the historians", 24)? {
            historians.push((r.str("a historian")?, r.u64("a historian's rows")?, r.u64("a historian's bytes")?));
        }
        let mut summaries = Vec::new();
        for _ in 0..r.len("the summaries", 8)? {
            summaries.push(r.block("a summary")?.to_vec());
        }
        if r.remaining() != 0 {
            return Err(format!("{} bytes after its end", r.remaining()));
        }
        Ok(Snapshot { config_name, config_hash, time_ns, scheduled, variables, loops, historians, summaries })
    }

    /// The run time it resumes at, s.
    pub fn time(&self) -> f64 {
        self.time_ns as f64 / 1e9
    }

    /// Where each historian was in its file: rows and bytes.
    fn historian_place(&self, index: usize) -> Option<(u64, u64)> {
        self.historians.get(index).map(|&(_, rows, bytes)| (rows, bytes))
    }
}

impl Engine {
    /// Write snapshots as `policy` says, from the next run on.
    pub fn set_snapshots(&mut self, policy: SnapshotPolicy) {
        self.snapshots = Some(policy);
    }

    /// Write the run's state now, at this tick boundary, to `path` (atomically).
    pub fn snapshot_to(&mut self, path: &Path) -> Result<Taken, String> {
        let (time_ns, bytes) = self.encode_snapshot()?;
        let len = bytes.len();
        write_atomically(path, &bytes).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Taken { path: path.to_path_buf(), time: time_ns as f64 / 1e9, bytes: len })
    }

    /// Before the tick due at `due_ns`: a periodic snapshot when one is due.
    pub(super) fn snapshot_if_due(&mut self, due_ns: u128) {
        let Some(every) = self.snapshots.as_ref().and_then(|p| p.every) else { return };
        let every_ns = every.as_nanos().max(1);
        if due_ns < self.next_snapshot_ns {
            return;
        }
        self.next_snapshot_ns = (due_ns / every_ns + 1) * every_ns;
        self.write_policy_snapshot();
    }

    /// At the end of a run with periodic snapshots: one more, where the run stopped.
    pub(super) fn snapshot_at_end(&mut self) {
        if self.snapshots.as_ref().is_some_and(|p| p.every.is_some()) {
            self.write_policy_snapshot();
        }
    }

    fn write_policy_snapshot(&mut self) {
        let path = self.snapshots.as_ref().expect("a policy").path.clone();
        match self.snapshot_to(&path) {
            Ok(taken) => {
                tracing::info!("snapshot at t = {} s: {} ({} bytes)", taken.time, path.display(), taken.bytes);
                self.snapshots_taken.push(taken);
            }
            Err(e) => tracing::error!("snapshot not written, the run goes on: {e}"),
        }
    }

    fn encode_snapshot(&mut self) -> Result<(u128, Vec<u8>), String> {
        let time_ns = self.next_due().map_or(0, |(_, due)| due);
        let mut w = ByteWriter::default();
        w.bytes.extend_from_slice(MAGIC);
        w.u64(FORMAT);
        w.str(&self.info.config_name);
        w.u64(fnv1a(self.info.config_text.as_bytes()));
        w.u128(time_ns);
        w.usize(self.scheduled);
        w.usize(self.pool.len());
        for (id, var) in self.pool.iter() {
            w.str(&var.name);
            w.f64s(self.pool.data(id));
            w.u8(self.pool.quality(id).code());
        }
        w.usize(self.loops.len());
        for l in &mut self.loops {
            w.str(&l.plan.name);
            w.u64(l.period_ns);
            w.u64(l.next_tick);
            w.bool(l.mode == Mode::Auto);
            w.u64(l.report.ticks);
            w.u64(l.report.overruns);
            w.usize(l.report.faults.len());
            l.report.faults.iter().for_each(|f| w.str(f));
            w.usize(l.plan.tasks.len());
            for (k, task) in l.plan.tasks.iter_mut().enumerate() {
                let state = task
                    .instance
                    .save_state()
                    .map_err(|e| format!("instance '{}' did not save its state: {e}", task.instance.name()))?;
                w.str(task.instance.name());
                w.str(&task.instance.library().name);
                w.str(&task.instance.library().version);
                w.opt_str(l.faulted[k].as_deref());
                w.bool(l.held[k]);
                w.block(&state);
            }
        }
        w.usize(self.historians.len());
        for h in &self.historians {
            w.str(&h.path.to_string_lossy());
            w.u64(h.rows);
            w.u64(h.bytes);
        }
        w.usize(self.summaries.len());
        for s in &self.summaries {
            let mut block = ByteWriter::default();
            s.save(&mut block);
            w.block(&block.bytes);
        }
        let sum = fnv1a(&w.bytes);
        w.u64(sum);
        Ok((time_ns, w.bytes))
    }

    /// The engine of `system` continued from the snapshot at `path`: historians continue their
    /// files, every instance its state. Refused, with the reason, when the snapshot is not of
    /// this config and these plugins.
    pub fn from_snapshot(
        system: crate::wiring::System,
        csv_override: Option<&Path>,
        path: &Path,
    ) -> anyhow::Result<Engine> {
        let snapshot = Snapshot::read(path).map_err(|e| anyhow::anyhow!("snapshot {}: {e}", path.display()))?;
        let config_hash = fnv1a(system.source.text.as_bytes());
        if snapshot.config_hash != config_hash {
            anyhow::bail!(
                "snapshot {}: taken of a different config: '{}' as it was then; '{}' now differs from it \
                 (resume with the config the run had)",
                path.display(),
                snapshot.config_name,
                system.source.name
            );
        }
        let mut engine = Engine::build(system, csv_override, Some(&snapshot))?;
        engine.restore(&snapshot).map_err(|e| anyhow::anyhow!("snapshot {}: {e}", path.display()))?;
        tracing::info!("resumed from {} at t = {} s", path.display(), snapshot.time());
        Ok(engine)
    }

    /// A historian of a resumed run: it continues its file from the snapshot's place.
    pub(super) fn resume_historian(
        snapshot: &Snapshot,
        index: usize,
        plan: crate::wiring::HistorianPlan,
        pool: &crate::pool::Pool,
    ) -> anyhow::Result<Historian> {
        let place = snapshot.historian_place(index).unwrap_or((0, 0));
        let file = plan.file.clone();
        if place == (0, 0) {
            return Historian::create(&file, plan.loop_index, plan.variables, pool)
                .map_err(|e| anyhow::anyhow!("historian {}: {e}", file.display()));
        }
        Historian::resume(&file, plan.loop_index, plan.variables, pool, place)
            .map_err(|e| anyhow::anyhow!("historian {}: cannot continue it from the snapshot: {e}", file.display()))
    }

    fn restore(&mut self, s: &Snapshot) -> Result<(), String> {
        let created: Vec<Vec<f64>> = self.pool.iter().map(|(id, _)| self.pool.data(id).to_vec()).collect();
        self.restore_pool(s)?;
        self.restore_parameters(&created)?;
        if s.loops.len() != self.loops.len() {
            return Err(format!("{} loops, the config has {}", s.loops.len(), self.loops.len()));
        }
        for (l, saved) in self.loops.iter_mut().zip(&s.loops) {
            restore_loop(l, saved)?;
            l.sync_outputs(&self.pool);
        }
        if s.scheduled > self.schedule.len() {
            return Err(format!("{} schedule entries applied, the config has {}", s.scheduled, self.schedule.len()));
        }
        self.scheduled = s.scheduled;
        for (summary, block) in self.summaries.iter_mut().zip(&s.summaries) {
            summary.load(&mut ByteReader::new(block))?;
        }
        self.resumed_at_ns = s.time_ns;
        Ok(())
    }

    fn restore_pool(&mut self, s: &Snapshot) -> Result<(), String> {
        if s.variables.len() != self.pool.len() {
            return Err(format!("{} variables, the config makes {}", s.variables.len(), self.pool.len()));
        }
        for (name, data, quality) in &s.variables {
            let id = self.pool.id(name).ok_or_else(|| format!("variable '{name}' is not in this config"))?;
            if data.len() != self.pool.data(id).len() {
                return Err(format!(
                    "'{name}' holds {} numbers, in this config {}",
                    data.len(),
                    self.pool.data(id).len()
                ));
            }
            self.pool.set(id, data);
            self.pool.set_quality(id, *quality);
        }
        Ok(())
    }

    /// Give every instance the parameters the pool (now the snapshot's) holds where they differ
    /// from the ones it was `created` with (the pool's values before): one atomic set, as an
    /// operator's is.
    fn restore_parameters(&mut self, created: &[Vec<f64>]) -> Result<(), String> {
        let mut changes = Vec::new();
        for l in &mut self.loops {
            for task in &mut l.plan.tasks {
                for &(port, var) in &task.params {
                    let meta = &task.instance.library().ports[port];
                    let now = self.pool.data(var);
                    let same = now.iter().zip(&created[var]).all(|(a, b)| a.to_bits() == b.to_bits());
                    if meta.role != Role::Parameter || same {
                        continue;
                    }
                    changes.push(ParamChange {
                        instance: task.instance.name().to_string(),
                        param: meta.name.clone(),
                        data: self.pool.data(var).to_vec(),
                    });
                }
            }
        }
        if changes.is_empty() {
            return Ok(());
        }
        self.set_params(&changes).map_err(|e| format!("an instance refused the snapshot's parameters: {e}"))
    }
}

fn restore_loop(l: &mut LoopRuntime, saved: &SavedLoop) -> Result<(), String> {
    let name = &l.plan.name;
    if saved.name != *name || saved.period_ns != l.period_ns || saved.tasks.len() != l.plan.tasks.len() {
        return Err(format!(
            "loop '{}' ({} tasks every {} ns) where the config has loop '{name}' ({} tasks every {} ns)",
            saved.name,
            saved.tasks.len(),
            saved.period_ns,
            l.plan.tasks.len(),
            l.period_ns
        ));
    }
    for (k, (task, saved)) in l.plan.tasks.iter_mut().zip(&saved.tasks).enumerate() {
        let lib = task.instance.library().clone();
        if saved.instance != task.instance.name() || saved.plugin != lib.name {
            return Err(format!(
                "task {} of loop '{name}' was '{}' ({}); the config has '{}' ({})",
                k + 1,
                saved.instance,
                saved.plugin,
                task.instance.name(),
                lib.name
            ));
        }
        if saved.version != lib.version {
            return Err(format!(
                "instance '{}' was plugin {} {}; {} is {} now (a state is read by the version that wrote it)",
                saved.instance,
                lib.name,
                saved.version,
                lib.path.display(),
                lib.version
            ));
        }
        task.instance.load_state(&saved.state).map_err(|e| {
            format!("instance '{}' refused its saved state ({} bytes): {e}", saved.instance, saved.state.len())
        })?;
        l.faulted[k] = saved.faulted.clone();
        l.held[k] = saved.held;
    }
    l.next_tick = saved.next_tick;
    l.mode = saved.mode;
    l.report.mode = saved.mode;
    l.report.ticks = saved.ticks;
    l.report.overruns = saved.overruns;
    l.report.faults = saved.faults.clone();
    Ok(())
}

/// Write `bytes` to `path` so that a reader finds the old file or the new one, never a part:
/// a temporary file beside it, synced, renamed over it, and the directory synced.
fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "snapshot".into());
    let temporary = dir.join(format!(".{name}.{}.partial", std::process::id()));
    let result = (|| {
        let mut file = std::fs::File::create(&temporary)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&temporary, path)?;
        std::fs::File::open(dir)?.sync_all()
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn damage_is_found_before_anything_is_read() {
        assert!(Snapshot::parse(b"hello").unwrap_err().contains("not a Multicon snapshot"));
        let mut w = ByteWriter::default();
        w.bytes.extend_from_slice(MAGIC);
        w.u64(FORMAT + 1);
        let sum = fnv1a(&w.bytes);
        w.u64(sum);
        assert!(Snapshot::parse(&w.bytes).unwrap_err().contains("format 2"));
        let mut flipped = w.bytes.clone();
        flipped[MAGIC.len()] ^= 1;
        assert!(Snapshot::parse(&flipped).unwrap_err().contains("checksum"));
    }
}
