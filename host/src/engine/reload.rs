//! Hot swap: a running instance replaced by its rebuilt plugin at a tick boundary, its loop
//! never stopped (operator `reload`).
//!
//! The rebuilt library is loaded under a file name of its own (a copy): the dynamic loader hands
//! back the library it already has for a path it has loaded, whatever the file holds now. No
//! library is ever unloaded (Rust libraries with thread-local destructors crash when they are:
//! rust-lang/rust#59629, nagisa/rust_libloading#41), so the old instance's code stays mapped
//! after it is destroyed; the copy is removed from the disk once loaded.
//!
//! The new instance must have the old one's ports (names, roles, kinds and shapes, in order):
//! the loop's bindings are the old one's. It is created with the parameters the pool holds now,
//! takes the old instance's saved state, and is told the loop's mode with the current values, as
//! on a switch to auto, so a controller takes over from the output it finds. Until all of that
//! has succeeded nothing is replaced: a library that does not load, an instance the plugin does
//! not create, or a state it refuses leaves the old instance running, and the reason comes back.

use super::{Engine, tell_task_mode};
use crate::act::{Act, Inputs};
use crate::ffi::plugin::PluginLibrary;
use crate::isolate::create_act;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// Copies made so far by this process: each load gets a name of its own.
static COPIES: AtomicU64 = AtomicU64::new(0);

impl Engine {
    /// Replace instance `name` with one of the plugin at `path` (default: the file its plugin
    /// was loaded from, rebuilt). Returns what was done; on an error the old instance runs on.
    pub fn reload(&mut self, name: &str, path: Option<&Path>) -> Result<String, String> {
        let (li, k) = self.locate_task(name).ok_or_else(|| format!("no running instance '{name}'"))?;
        let old_library = self.loops[li].plan.tasks[k].instance.library().clone();
        let path = path.map_or_else(|| old_library.path.clone(), Path::to_path_buf);
        let library = Arc::new(load_copy(&path)?);
        check_same_ports(&old_library, &library)?;
        let mut new = self.create_like(li, k, library.clone())?;
        let l = &mut self.loops[li];
        let tick = l.next_tick_at(l.mode);
        let task = &mut l.plan.tasks[k];
        let old = &mut task.instance;
        if new.input_shapes() != old.input_shapes() || new.output_shapes() != old.output_shapes() {
            return Err(format!(
                "the new instance's port shapes (inputs {:?}, outputs {:?}) are not the running one's ({:?}, {:?})",
                new.input_shapes(),
                new.output_shapes(),
                old.input_shapes(),
                old.output_shapes()
            ));
        }
        let state = old.save_state().map_err(|e| format!("the running instance did not save its state: {e}"))?;
        new.load_state(&state)
            .map_err(|e| format!("the new plugin refused the running instance's state ({} bytes): {e}", state.len()))?;
        // Bumpless: the new instance sees the loop's mode with the values the old one left.
        let time = tick.time;
        let io = &mut l.io[k];
        let inputs = Inputs::Placed { values: self.pool.values(), delayed: &l.delayed, places: &io.places };
        tell_task_mode(&mut *new, &task.outputs, &mut io.outs, &inputs, &self.pool, &tick)
            .map_err(|e| format!("the new instance refused the loop's mode: {e}"))?;
        let message = format!(
            "instance '{name}' (loop '{}') reloaded at t = {time} s: plugin {} {} → {} {} from {}",
            l.plan.name,
            old_library.name,
            old_library.version,
            library.name,
            library.version,
            path.display()
        );
        task.instance = new;
        l.restarts_seen[k] = task.instance.restarts();
        tracing::info!("{message}");
        Ok(message)
    }

    /// A new instance of `library` for task `k` of loop `li`: its name, the parameters the pool
    /// holds now, the loop's period.
    fn create_like(&self, li: usize, k: usize, library: Arc<PluginLibrary>) -> Result<Box<dyn Act>, String> {
        let l = &self.loops[li];
        let task = &l.plan.tasks[k];
        let params: Vec<_> =
            task.params.iter().map(|&(_, var)| (self.pool.get(var).shape, self.pool.data(var).to_vec())).collect();
        let (name, period) = (task.instance.name(), l.plan.period.as_secs_f64());
        // An isolated instance's new plugin runs in a new process of its own.
        create_act(library, name, &params, period, task.isolation.as_ref())
            .map_err(|e| format!("the new plugin did not create the instance: {e}"))
    }

    /// Where snapshots go: `--snapshot`'s file, or `multicon.snapshot` here.
    pub fn snapshot_path(&self) -> PathBuf {
        self.snapshots.as_ref().map_or_else(|| PathBuf::from("multicon.snapshot"), |p| p.path.clone())
    }
}

/// Load `path` through a copy of its own name, removed once loaded.
fn load_copy(path: &Path) -> Result<PluginLibrary, String> {
    let dir = std::env::temp_dir().join(format!("multicon-reload-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let n = COPIES.fetch_add(1, Ordering::Relaxed);
    let name = path.file_name().map_or("plugin".into(), |f| f.to_string_lossy().into_owned());
    let copy = dir.join(format!("{n}-{name}"));
    std::fs::copy(path, &copy).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let loaded = PluginLibrary::load(&copy).map_err(|e| format!("the new plugin does not load: {e}"));
    let _ = std::fs::remove_file(&copy);
    let mut library = loaded?;
    library.path = path.to_path_buf();
    Ok(library)
}

/// The new library must have the old one's port table: names, roles and kinds, in order.
fn check_same_ports(old: &PluginLibrary, new: &PluginLibrary) -> Result<(), String> {
    if new.name != old.name {
        return Err(format!("{} is plugin '{}', not '{}'", new.path.display(), new.name, old.name));
    }
    let describe = |lib: &PluginLibrary| -> Vec<String> {
        lib.ports.iter().map(|p| format!("{} {} {:?}", p.role.name(), p.name, p.shape.kind)).collect()
    };
    let (a, b) = (describe(old), describe(new));
    if a != b {
        let first = a.iter().zip(&b).find(|(x, y)| x != y);
        let detail = match first {
            Some((x, y)) => format!("'{x}' became '{y}'"),
            None => format!("{} ports became {}", a.len(), b.len()),
        };
        return Err(format!("its ports are not the running instance's ({detail}): restart the run to change ports"));
    }
    Ok(())
}
