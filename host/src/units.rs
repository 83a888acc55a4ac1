//! Units through the wiring.
//!
//! A variable's unit is its writer's: the port that writes it, or its `[variables]` entry. A
//! generic plugin (a sum, a PID, a Smith predictor) cannot name the unit of what it computes,
//! only how it relates to its other ports, so a port's declared unit may be
//!
//! - `"=<port>"`: the unit of the variable port `<port>` of the same instance is wired to,
//!   whichever way it is known (a PID's setpoint is in the units of its measurement);
//! - `"Δ=<port>"`: a difference of two such values, `Δ` and that unit (a residual, an error).
//!
//! and a variable whose writer gives no unit takes the unit of an input that reads it (the
//! valve a plant reads in %). A config may give an instance's ports units (`units = { y =
//! "degC" }`), for a plugin that cannot know them (a `tf` standing for a plant). These facts are applied until nothing changes; a reference that
//! stays unknown leaves the variable without a unit. The recorder groups a loop's signals by
//! these units, one panel each, and `multicon ls` shows them.

use crate::config::InstanceSection;
use crate::diag::Reporter;
use crate::plan::{LoopPlan, Task};
use crate::pool::{Pool, VarId};
use multicon_sdk::Role;

/// What a port's declared unit says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Declared<'a> {
    /// A unit (empty: none).
    Unit(&'a str),
    /// The unit of another port of the instance.
    SameAs(&'a str),
    /// A difference of values in another port's unit.
    DeviationOf(&'a str),
}

/// Read a port's declared unit.
pub fn declared(unit: &str) -> Declared<'_> {
    if let Some(port) = unit.strip_prefix("Δ=") {
        Declared::DeviationOf(port)
    } else if let Some(port) = unit.strip_prefix('=') {
        Declared::SameAs(port)
    } else {
        Declared::Unit(unit)
    }
}

/// One port of a task as wired: its declared unit, its role, its variable.
struct Port<'a> {
    unit: &'a str,
    role: Role,
    var: VarId,
}

/// The config's `units = { port = "unit" }` of each instance: the unit of the port's variable,
/// before anything is inferred. A port the plugin does not have is an error at its name.
pub fn from_config(sections: &[InstanceSection], loops: &[LoopPlan], pool: &mut Pool, r: &mut Reporter) {
    for section in sections.iter().filter(|s| !s.units.is_empty()) {
        let task = loops.iter().flat_map(|l| &l.tasks).find(|t| t.instance.name() == *section.name.get_ref());
        // An instance in no loop is never stepped: its units name nothing recorded.
        let Some(task) = task else { continue };
        let ports = task_ports(task);
        for (port, unit) in &section.units {
            match ports.iter().find(|(name, _)| *name == port.get_ref()) {
                Some((_, p)) => pool.set_unit(p.var, unit.get_ref().clone()),
                None => {
                    let names: Vec<&str> = ports.iter().map(|(n, _)| *n).collect();
                    r.error(
                        port.span(),
                        format!(
                            "instance '{}' has no port '{}' to give a unit (ports: {})",
                            section.name.get_ref(),
                            port.get_ref(),
                            names.join(", ")
                        ),
                    );
                }
            }
        }
    }
}

/// Give every variable of the loops' tasks the unit the wiring implies (see the module).
pub fn resolve(pool: &mut Pool, loops: &[LoopPlan]) {
    let tasks: Vec<Vec<(&str, Port<'_>)>> = loops.iter().flat_map(|l| &l.tasks).map(task_ports).collect();
    // A reference a writer declared is not a unit yet.
    let mut units: Vec<String> = pool
        .iter()
        .map(|(_, v)| match declared(&v.unit) {
            Declared::Unit(u) => u.to_string(),
            _ => String::new(),
        })
        .collect();
    loop {
        let mut changed = false;
        for ports in &tasks {
            let var_of = |name: &str| ports.iter().find(|(n, _)| *n == name).map(|(_, p)| p.var);
            for (_, port) in ports {
                let mine = port.var;
                match declared(port.unit) {
                    Declared::Unit(u) => {
                        if !u.is_empty() && port.role == Role::Input && units[mine].is_empty() {
                            units[mine] = u.to_string();
                            changed = true;
                        }
                    }
                    Declared::SameAs(other) => {
                        let Some(other) = var_of(other) else { continue };
                        if units[mine].is_empty() && !units[other].is_empty() {
                            units[mine] = units[other].clone();
                            changed = true;
                        } else if units[other].is_empty() && !units[mine].is_empty() {
                            units[other] = units[mine].clone();
                            changed = true;
                        }
                    }
                    Declared::DeviationOf(other) => {
                        let Some(other) = var_of(other) else { continue };
                        if units[mine].is_empty() && !units[other].is_empty() {
                            units[mine] = format!("Δ{}", units[other]);
                            changed = true;
                        }
                    }
                }
            }
        }
        // Each change fills a variable without a unit: this ends.
        if !changed {
            break;
        }
    }
    for (var, unit) in units.into_iter().enumerate() {
        if pool.get(var).unit != unit {
            pool.set_unit(var, unit);
        }
    }
}

/// A task's ports by name, in port-table order.
fn task_ports(task: &Task) -> Vec<(&str, Port<'_>)> {
    let (mut inputs, mut outputs, mut params) = (task.inputs.iter(), task.outputs.iter(), task.params.iter());
    task.instance
        .library()
        .ports
        .iter()
        .filter_map(|p| {
            let var = match p.role {
                Role::Input => inputs.next().map(|b| b.var),
                Role::Output => outputs.next().copied(),
                Role::Parameter => params.next().map(|&(_, v)| v),
            }?;
            Some((p.name.as_str(), Port { unit: p.unit.as_str(), role: p.role, var }))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn declared_units_are_read() {
        assert_eq!(declared("degC"), Declared::Unit("degC"));
        assert_eq!(declared(""), Declared::Unit(""));
        assert_eq!(declared("=y"), Declared::SameAs("y"));
        assert_eq!(declared("Δ=y"), Declared::DeviationOf("y"));
    }
}
