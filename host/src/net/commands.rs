//! Operator commands, server side: what a host does with a [`Request`]. Runs on the control
//! thread between ticks (the link calls it from its driver hooks), so every change is seen
//! whole by the next tick.

use super::protocol::{
    Assignment, Command, HostInfo, LoopState, LoopTiming, PROTOCOL_VERSION, PortInfo, Reply, Request, TaskPorts,
    VariableInfo,
};
use crate::engine::Engine;
use crate::plan::ParamChange;
use crate::pool::Writer;
use crate::settings::keys::KeySpace;
use multicon_sdk::{Mode, Role};

/// What a command did that the link must know.
#[derive(Debug, Default)]
pub struct Outcome {
    pub reply: Reply,
    /// The operator set this loop's mode: the link must not override it.
    pub mode_set: Option<usize>,
}

/// Parse and carry out one request.
pub fn handle(engine: &mut Engine, payload: &[u8], keys: &KeySpace, host: &str) -> Outcome {
    let request: Request = match serde_json::from_slice(payload) {
        Ok(r) => r,
        Err(e) => return refused(format!("not a command request (JSON like {{\"v\":1,\"cmd\":\"ls\"}}): {e}")),
    };
    if request.v != PROTOCOL_VERSION {
        return refused(format!(
            "command protocol version {} is not understood (this host speaks {PROTOCOL_VERSION})",
            request.v
        ));
    }
    match request.command {
        Command::Hello => done(Reply { host: Some(host_info(engine, keys, host)), ..Reply::done("hello") }),
        Command::Ls => done(Reply { variables: Some(variables(engine, keys)), ..Reply::done("variables") }),
        Command::Set { changes } => set(engine, &changes),
        Command::Mode { loop_name, mode } => set_mode(engine, &loop_name, &mode, host),
        Command::Pause => {
            engine.pause();
            done(Reply::done(format!("host '{host}' paused")))
        }
        Command::Resume => {
            engine.resume();
            done(Reply::done(format!("host '{host}' resumed")))
        }
        Command::Quit => {
            engine.request_stop();
            done(Reply::done(format!("host '{host}' stops after the current tick")))
        }
        Command::Snapshot { path } => {
            let path = path.map(std::path::PathBuf::from).unwrap_or_else(|| engine.snapshot_path());
            match engine.snapshot_to(&path) {
                Ok(t) => done(Reply::done(format!(
                    "host '{host}': snapshot at t = {} s in {} ({} bytes)",
                    t.time,
                    t.path.display(),
                    t.bytes
                ))),
                Err(e) => refused(format!("no snapshot written: {e}")),
            }
        }
        Command::Reload { instance, path } => match engine.reload(&instance, path.as_deref().map(std::path::Path::new))
        {
            Ok(message) => done(Reply::done(format!("host '{host}': {message}"))),
            Err(e) => refused(format!("'{instance}' not reloaded, it runs on as before: {e}")),
        },
    }
}

fn done(reply: Reply) -> Outcome {
    Outcome { reply, mode_set: None }
}

fn refused(error: String) -> Outcome {
    done(Reply::refused(error))
}

fn host_info(engine: &Engine, keys: &KeySpace, host: &str) -> HostInfo {
    let info = engine.info();
    let loops = info
        .loops
        .iter()
        .enumerate()
        .map(|(i, l)| LoopState {
            name: l.name.clone(),
            period: l.period.as_secs_f64(),
            mode: engine.loop_mode(i).name().into(),
            timing: Some(loop_timing(engine.loop_report(i), !info.simulated)),
        })
        .collect();
    let instances = info.loops.iter().flat_map(|l| l.tasks.iter().map(|t| t.instance.clone())).collect();
    let tasks = info
        .loops
        .iter()
        .flat_map(|l| {
            l.tasks.iter().map(|t| TaskPorts {
                instance: t.instance.clone(),
                plugin: t.plugin.clone(),
                loop_name: l.name.clone(),
                ports: t
                    .ports
                    .iter()
                    .map(|(name, role, var)| PortInfo {
                        name: name.clone(),
                        role: role.name().into(),
                        variable: engine.pool.get(*var).name.clone(),
                    })
                    .collect(),
            })
        })
        .collect();
    HostInfo { system: keys.system().into(), host: host.into(), paused: engine.is_paused(), loops, instances, tasks }
}

fn loop_timing(report: &crate::report::LoopReport, realtime: bool) -> LoopTiming {
    let late = |q: f64| if realtime { report.lateness.quantile(q) } else { 0 };
    LoopTiming {
        ticks: report.ticks,
        overruns: report.overruns,
        exec_p50_ns: report.exec.quantile(0.5),
        exec_p99_ns: report.exec.quantile(0.99),
        exec_max_ns: report.exec.max,
        late_p99_ns: late(0.99),
        late_max_ns: late(1.0),
        realtime,
    }
}

fn variables(engine: &Engine, keys: &KeySpace) -> Vec<VariableInfo> {
    engine
        .pool
        .iter()
        .map(|(id, v)| VariableInfo {
            name: v.name.clone(),
            key: keys.variable(&v.name),
            type_name: v.shape.to_string(),
            unit: v.unit.clone(),
            description: v.description.clone(),
            writer: match &v.writer {
                Writer::Declared => "remote ([variables], subscribed)".into(),
                w => w.describe(),
            },
            quality: engine.pool.reported_quality(id).name().into(),
        })
        .collect()
}

/// Check every assignment (known instance, a parameter, a value of its shape), then apply all
/// at once; the plugin checks ranges, and a refusal undoes the whole set.
fn set(engine: &mut Engine, assignments: &[Assignment]) -> Outcome {
    if assignments.is_empty() {
        return refused("set needs at least one INSTANCE.PARAM VALUE".into());
    }
    let mut changes = Vec::new();
    for a in assignments {
        match param_change(engine, a) {
            Ok(c) => changes.push(c),
            Err(e) => return refused(format!("{e}; nothing was changed")),
        }
    }
    match engine.set_params(&changes) {
        Ok(()) => {
            let what: Vec<String> = assignments.iter().map(|a| format!("{} = {}", a.param, a.value)).collect();
            done(Reply::done(format!("set {}", what.join(", "))))
        }
        Err(reason) => refused(format!("{reason}; nothing was changed")),
    }
}

fn param_change(engine: &Engine, a: &Assignment) -> Result<ParamChange, String> {
    let (instance, param) = a.param.split_once('.').ok_or_else(|| format!("'{}' is not INSTANCE.PARAM", a.param))?;
    let info = engine.info();
    let task = info.loops.iter().flat_map(|l| &l.tasks).find(|t| t.instance == instance).ok_or_else(|| {
        let known: Vec<&str> = info.loops.iter().flat_map(|l| &l.tasks).map(|t| t.instance.as_str()).collect();
        format!("no running instance '{instance}' (instances: {})", known.join(", "))
    })?;
    let parameters =
        || task.ports.iter().filter(|p| p.1 == Role::Parameter).map(|p| p.0.as_str()).collect::<Vec<_>>().join(", ");
    let &(_, role, var) = task.ports.iter().find(|p| p.0 == param).ok_or_else(|| {
        format!("instance '{instance}' ({}) has no parameter '{param}' (parameters: {})", task.plugin, parameters())
    })?;
    if role != Role::Parameter {
        return Err(format!(
            "{instance}.{param} is an {} and read-only: only parameters can be set (parameters: {})",
            role.name(),
            parameters()
        ));
    }
    let shape = engine.pool.get(var).shape;
    let value = parse_value(&a.value).map_err(|e| format!("{}: {e}", a.param))?;
    // Whether the port takes NaN or infinity is the engine's to check, as for every set.
    let numbers = crate::values::Numbers::Any;
    let (_, data) = crate::values::value_for_port(&value, shape, numbers).map_err(|e| format!("{}: {e}", a.param))?;
    Ok(ParamChange { instance: instance.into(), param: param.into(), data })
}

/// A value in the config's syntax.
fn parse_value(text: &str) -> Result<toml::Value, String> {
    let not_a_value = || {
        format!(
            "'{text}' is not a value (a number, true/false, [1, 2], [[1, 2], [3, 4]] or {{ num = [..], den = [..] }})"
        )
    };
    let mut table: toml::Table = toml::from_str(&format!("value = {text}")).map_err(|_| not_a_value())?;
    match (table.remove("value"), table.is_empty()) {
        (Some(value), true) => Ok(value),
        _ => Err(not_a_value()),
    }
}

fn set_mode(engine: &mut Engine, loop_name: &str, mode: &str, host: &str) -> Outcome {
    let mode = match mode {
        "auto" => Mode::Auto,
        "manual" => Mode::Manual,
        other => return refused(format!("mode must be auto or manual, not '{other}'")),
    };
    let Some(li) = engine.loop_index(loop_name) else {
        let loops: Vec<&str> = engine.info().loops.iter().map(|l| l.name.as_str()).collect();
        return refused(format!("host '{host}' has no loop '{loop_name}' (loops: {})", loops.join(", ")));
    };
    if let Err(why) = engine.set_loop_mode(li, mode) {
        return refused(why);
    }
    Outcome { reply: Reply::done(format!("loop '{loop_name}' in {}", mode.name())), mode_set: Some(li) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_parse_in_config_syntax() {
        assert_eq!(parse_value("2.5").unwrap(), toml::Value::Float(2.5));
        assert!(parse_value("[[1, 2], [3, 4]]").unwrap().is_array());
        assert!(parse_value("{ num = [1.0], den = [1.0, -0.5] }").unwrap().is_table());
        assert!(parse_value("two").unwrap_err().contains("is not a value"));
        assert!(parse_value("1\nother = 2").is_err());
    }
}
