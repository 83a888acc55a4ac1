//! `[[schedule]]`: changes a run makes by itself at given run times, so that an experiment of
//! several phases (the thesis' Fig. 2.8: kf = 0 for 450 periods, then kf = 0.95) is one config.
//!
//! ```toml
//! [[schedule]]
//! at = "3600s"                     # run time: simulated or process seconds
//! set = { "smith.kf" = 0.95 }      # instance.parameter = value, applied as one atomic set
//! mode = { main = "auto" }         # loop = "auto" | "manual"
//! ```
//!
//! An entry applies at the first tick boundary at or after `at`, before any loop's tick there,
//! exactly as an operator's `set` and `mode` would: its parameters change together through
//! [`Engine::set_params`](crate::engine::Engine::set_params), then the modes switch. Everything
//! the config can show is checked when it is built; a value the plugin itself refuses (out of
//! its range) is logged with the entry's place and the run goes on without that entry's sets.

use crate::config::ScheduleSection;
use crate::diag::{Reporter, Source};
use crate::plan::{LoopPlan, ParamChange};
use crate::pool::Pool;
use crate::values::{Numbers, value_for_port};
use multicon_sdk::{Mode, Role};
use std::collections::HashSet;
use std::time::Duration;

/// One `[[schedule]]` entry, checked.
#[derive(Debug, Clone)]
pub struct ScheduledChange {
    pub at: Duration,
    /// Applied together: all or none.
    pub set: Vec<ParamChange>,
    /// Loop index and the mode to switch it to, after the sets.
    pub modes: Vec<(usize, Mode)>,
    /// Where the entry is written (`file:line`), for the log.
    pub origin: String,
}

/// What a schedule is checked against: the built system.
pub struct Built<'a> {
    pub loops: &'a [LoopPlan],
    pub pool: &'a Pool,
    /// Instances in no loop: nothing can change them during a run.
    pub idle: &'a HashSet<&'a str>,
    /// Instances whose own errors are reported already: a schedule naming them adds none.
    pub failed: &'a HashSet<&'a str>,
    pub source: &'a Source,
}

/// Check the `[[schedule]]` sections; the result is sorted by time, entries of one time in
/// config order.
pub fn plan(sections: &[ScheduleSection], built: &Built, r: &mut Reporter) -> Vec<ScheduledChange> {
    let mut plans: Vec<ScheduledChange> = sections.iter().filter_map(|s| plan_one(s, built, r)).collect();
    plans.sort_by_key(|p| p.at);
    plans
}

fn plan_one(section: &ScheduleSection, built: &Built, r: &mut Reporter) -> Option<ScheduledChange> {
    let Built { loops, source, .. } = *built;
    let at = crate::values::duration_value(&section.at, "schedule.at", r);
    let mut ok = at.is_some();
    if section.set.is_empty() && section.mode.is_empty() {
        r.error(section.at.span(), "a schedule entry needs `set` or `mode` (or both)");
        ok = false;
    }
    let mut set = Vec::new();
    for (key, value) in &section.set {
        match parameter_change(key.get_ref(), value.get_ref(), built) {
            Ok(Some(change)) => set.push(change),
            Ok(None) => ok = false,
            Err(e) => {
                r.error(key.span(), format!("schedule: {e}"));
                ok = false;
            }
        }
    }
    let mut modes = Vec::new();
    for (name, mode) in &section.mode {
        let Some(li) = loops.iter().position(|l| &l.name == name.get_ref()) else {
            let names: Vec<&str> = loops.iter().map(|l| l.name.as_str()).collect();
            r.error(name.span(), format!("schedule: unknown loop '{}' (loops: {})", name.get_ref(), names.join(", ")));
            ok = false;
            continue;
        };
        match mode.get_ref().as_str() {
            "auto" => modes.push((li, Mode::Auto)),
            "manual" => modes.push((li, Mode::Manual)),
            other => {
                r.error(mode.span(), format!("schedule: a loop's mode is \"auto\" or \"manual\", not \"{other}\""));
                ok = false;
            }
        }
    }
    let (line, _) = source.line_column(section.at.span().start);
    let origin = format!("{}:{line}", source.name);
    ok.then(|| ScheduledChange { at: at.expect("checked"), set, modes, origin })
}

/// `instance.parameter` = `value` as a change the engine can apply; `Ok(None)` when the
/// instance failed to build (its own error says why).
fn parameter_change(key: &str, value: &toml::Value, built: &Built) -> Result<Option<ParamChange>, String> {
    let Built { loops, pool, idle, failed, .. } = *built;
    let Some((instance, param)) = key.rsplit_once('.') else {
        return Err(format!("'{key}' is not INSTANCE.PARAMETER"));
    };
    let Some(task) = loops.iter().flat_map(|l| &l.tasks).find(|t| t.instance.name() == instance) else {
        if failed.contains(instance) {
            return Ok(None);
        }
        if idle.contains(instance) {
            return Err(format!("instance '{instance}' is in no loop: nothing changes its parameters during a run"));
        }
        return Err(format!("unknown instance '{instance}'"));
    };
    let library = task.instance.library();
    let port = library.port_index(param).filter(|&p| library.ports[p].role == Role::Parameter).ok_or_else(|| {
        let names: Vec<&str> =
            library.ports.iter().filter(|p| p.role == Role::Parameter).map(|p| p.name.as_str()).collect();
        format!("'{instance}' ({}) has no parameter '{param}' (parameters: {})", library.name, names.join(", "))
    })?;
    if library.ports[port].fixed {
        return Err(format!("{key} is fixed once the instance is created"));
    }
    // The instance's own shape of the parameter (a vector's length is fixed at create).
    let &(_, var) = task.params.iter().find(|(p, _)| *p == port).expect("every parameter has a variable");
    let numbers = Numbers::of(&library.ports[port]);
    let (_, data) = value_for_port(value, pool.get(var).shape, numbers).map_err(|e| format!("{key}: {e}"))?;
    Ok(Some(ParamChange { instance: instance.to_string(), param: param.to_string(), data }))
}
