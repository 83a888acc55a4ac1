//! Where each value of a run goes in the recording.
//!
//! | entity path | what |
//! |---|---|
//! | `/<loop>/<instance>/<port>` | a port's variable: an output, a parameter, or an input nothing writes |
//! | `/pool/<variable>` | a variable no instance of a loop writes (`[variables]`); `/` in its name nests |
//! | `/<loop>/mode` | 1 in auto, 0 in manual |
//! | `/<loop>/timing/exec`, `/<loop>/timing/jitter` | whole tick's execution time, start lateness (µs) |
//! | `/<loop>/timing/step/<instance>` | one task's step time (µs) |
//! | `/<loop>/timing/overruns` | overruns of the loop so far |
//! | `<tf path>/bode/magnitude`, `<tf path>/bode/phase` | a transfer function's frequency response |
//! | `<tf path>/pole_zero` | its poles and zeros in the z-plane, with the unit circle |
//! | `/run/config`, `/run/versions` | the resolved config; Multicon, plugin and Rerun SDK versions |
//! | `/run/recorder/dropped` | samples the recorder dropped because its queue was full |
//!
//! Each variable is logged once, at its writer's path, on the ticks of the loop that writes it
//! (a `[variables]` entry on the ticks of the first loop that reads it). Outputs are logged
//! every tick; parameters, `[variables]` and unwritten inputs, which only an operator changes,
//! when they change and at the end of the run, drawn as steps. A loop may not be named
//! `pool` or `run` without its paths mixing with those.

use crate::observe::RunInfo;
use crate::pool::{Pool, VarId, Writer, column_names};
use multicon_sdk::Kind;
use std::collections::HashMap;
use std::ops::Range;

/// Top-level paths that are not loops.
pub const POOL: &str = "/pool";
pub const RUN: &str = "/run";
pub const DROPPED: &str = "/run/recorder/dropped";

/// Which default panel a series belongs in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Panel {
    /// Scalars and flags that instances compute, and setpoints: setpoint, output, control action.
    Signals,
    /// Vectors and matrices instances compute: parameter estimates, gains, state estimates.
    Parameters,
    /// Parameter ports and unwritten inputs: constant unless an operator changes them.
    Settings,
    /// The loop's mode and overrun count.
    Status,
}

/// What the recording says about a variable, once.
#[derive(Debug, Clone, PartialEq)]
pub struct VarMeta {
    pub variable: String,
    pub unit: String,
    pub description: String,
    pub shape: String,
    pub writer: String,
}

/// A variable logged as time series: one series per element.
#[derive(Debug, Clone)]
pub struct Series {
    pub var: VarId,
    pub path: String,
    pub meta: VarMeta,
    /// Where its elements are in a tick's copied values.
    pub range: Range<usize>,
    /// One name per element, as the historian names its columns.
    pub names: Vec<String>,
    pub flag: bool,
    pub panel: Panel,
    /// Logged only when it changes (and once more at the end): values that only an operator
    /// changes, which would otherwise repeat every tick.
    pub on_change: bool,
}

/// A transfer-function variable: logged when it changes.
#[derive(Debug, Clone)]
pub struct TfSeries {
    pub var: VarId,
    pub path: String,
    pub meta: VarMeta,
    pub range: Range<usize>,
    /// Numerator and denominator lengths; the sample time follows them.
    pub num_len: usize,
    pub den_len: usize,
}

#[derive(Debug, Clone)]
pub struct LoopLayout {
    pub name: String,
    pub period_s: f64,
    /// Variables copied out of the pool after each of this loop's ticks, in this order.
    pub copied: Vec<VarId>,
    /// Number of values copied per tick.
    pub value_len: usize,
    pub series: Vec<Series>,
    pub transfer_functions: Vec<TfSeries>,
    /// Instance names in task order.
    pub tasks: Vec<String>,
}

impl LoopLayout {
    pub fn root(&self) -> String {
        format!("/{}", self.name)
    }
    pub fn timing(&self, what: &str) -> String {
        format!("/{}/timing/{what}", self.name)
    }
    pub fn step_time(&self, instance: &str) -> String {
        format!("/{}/timing/step/{instance}", self.name)
    }
}

#[derive(Debug, Clone)]
pub struct Layout {
    pub loops: Vec<LoopLayout>,
}

impl Layout {
    pub fn new(info: &RunInfo, pool: &Pool) -> Layout {
        for l in &info.loops {
            if format!("/{}", l.name) == POOL || format!("/{}", l.name) == RUN {
                tracing::warn!("rerun: loop '{}' shares its entity path with the recorder's /{}", l.name, l.name);
            }
        }
        let owners = owners(info, pool);
        let mut loops: Vec<LoopLayout> = info
            .loops
            .iter()
            .map(|l| LoopLayout {
                name: l.name.clone(),
                period_s: l.period.as_secs_f64(),
                copied: Vec::new(),
                value_len: 0,
                series: Vec::new(),
                transfer_functions: Vec::new(),
                tasks: l.tasks.iter().map(|t| t.instance.clone()).collect(),
            })
            .collect();
        for (var, variable) in pool.iter() {
            let Some(&(li, ref path, panel)) = owners.get(&var) else {
                continue;
            };
            let l = &mut loops[li];
            let start = l.value_len;
            let range = start..start + pool.data(var).len();
            l.copied.push(var);
            l.value_len = range.end;
            let meta = VarMeta {
                variable: variable.name.clone(),
                unit: variable.unit.clone(),
                description: variable.description.clone(),
                shape: variable.shape.to_string(),
                writer: variable.writer.describe(),
            };
            if variable.shape.kind == Kind::TransferFunction {
                let (num_len, den_len) = (variable.shape.dim0 as usize, variable.shape.dim1 as usize);
                l.transfer_functions.push(TfSeries { var, path: path.clone(), meta, range, num_len, den_len });
            } else {
                let names = column_names(&variable.name, variable.shape);
                let flag = variable.shape.kind == Kind::Flag;
                let on_change =
                    matches!(variable.writer, Writer::Parameter { .. } | Writer::Default { .. } | Writer::Declared);
                l.series.push(Series { var, path: path.clone(), meta, range, names, flag, panel, on_change });
            }
        }
        Layout { loops }
    }
}

/// Every variable's owning loop, path and panel. Variables of instances in no loop have none:
/// they never change.
fn owners(info: &RunInfo, pool: &Pool) -> HashMap<VarId, (usize, String, Panel)> {
    let mut task_loop: HashMap<&str, usize> = HashMap::new();
    let mut first_reader: HashMap<VarId, usize> = HashMap::new();
    for (li, l) in info.loops.iter().enumerate() {
        for t in &l.tasks {
            task_loop.insert(&t.instance, li);
            for &(_, role, var) in &t.ports {
                if role == multicon_sdk::Role::Input {
                    first_reader.entry(var).or_insert(li);
                }
            }
        }
    }
    let mut owners = HashMap::new();
    for (li, l) in info.loops.iter().enumerate() {
        owners.insert(l.mode_var, (li, format!("/{}/mode", l.name), Panel::Status));
        owners.insert(l.overruns_var, (li, format!("/{}/timing/overruns", l.name), Panel::Status));
    }
    for (var, variable) in pool.iter() {
        let computed =
            if matches!(variable.shape.kind, Kind::Scalar | Kind::Flag) { Panel::Signals } else { Panel::Parameters };
        let owner = match &variable.writer {
            Writer::Output { instance, port } => {
                task_loop.get(instance.as_str()).map(|&li| (li, port_path(info, li, instance, port), computed))
            }
            Writer::Parameter { instance, port } | Writer::Default { instance, port } => {
                task_loop.get(instance.as_str()).map(|&li| (li, port_path(info, li, instance, port), Panel::Settings))
            }
            Writer::Declared | Writer::Driver { .. } if !info.loops.is_empty() => {
                let li = first_reader.get(&var).copied().unwrap_or(0);
                Some((li, format!("{POOL}/{}", variable.name), computed))
            }
            Writer::Declared | Writer::Driver { .. } | Writer::Host => None,
        };
        if let Some(owner) = owner {
            owners.entry(var).or_insert(owner);
        }
    }
    owners
}

fn port_path(info: &RunInfo, li: usize, instance: &str, port: &str) -> String {
    format!("/{}/{instance}/{port}", info.loops[li].name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::{LoopInfo, TaskInfo};
    use crate::pool::Variable;
    use multicon_sdk::{Role, Shape};
    use std::time::Duration;

    fn var(pool: &mut Pool, name: &str, shape: Shape, writer: Writer) -> VarId {
        let v = Variable { name: name.into(), shape, unit: String::new(), description: String::new(), writer };
        pool.add(v, &vec![0.0; shape.len()]).unwrap()
    }

    fn output(instance: &str, port: &str) -> Writer {
        Writer::Output { instance: instance.into(), port: port.into() }
    }

    /// Loop `main`: `est` (vector theta, parameter lambda) reading `sp` and `g`; loop `slow`: `plant`
    /// writing the transfer function `g`.
    fn system() -> (RunInfo, Pool) {
        let mut pool = Pool::default();
        let sp = var(&mut pool, "sp", Shape::scalar(), Writer::Declared);
        let y = var(&mut pool, "y", Shape::scalar(), output("plant", "y"));
        let g = var(&mut pool, "g", Shape::transfer_function(2, 2), output("plant", "model"));
        let theta = var(&mut pool, "theta", Shape::vector(2), output("est", "theta"));
        let lambda = var(
            &mut pool,
            "est.lambda",
            Shape::scalar(),
            Writer::Parameter { instance: "est".into(), port: "lambda".into() },
        );
        let host = |p: &mut Pool, n: &str| var(p, n, Shape::scalar(), Writer::Host);
        let (main_mode, main_over, slow_mode, slow_over) = (
            host(&mut pool, "main.mode"),
            host(&mut pool, "main.overruns"),
            host(&mut pool, "slow.mode"),
            host(&mut pool, "slow.overruns"),
        );
        let task = |instance: &str, ports: Vec<(&str, Role, VarId)>| TaskInfo {
            instance: instance.into(),
            plugin: "p".into(),
            plugin_version: "1".into(),
            ports: ports.into_iter().map(|(n, r, v)| (n.to_string(), r, v)).collect(),
        };
        let est = task(
            "est",
            vec![
                ("sp", Role::Input, sp),
                ("g", Role::Input, g),
                ("theta", Role::Output, theta),
                ("lambda", Role::Parameter, lambda),
            ],
        );
        let plant = task("plant", vec![("y", Role::Output, y), ("model", Role::Output, g)]);
        let l = |name: &str, tasks, mode_var, overruns_var| LoopInfo {
            name: name.into(),
            period: Duration::from_millis(100),
            tasks,
            mode_var,
            overruns_var,
        };
        let info = RunInfo {
            system: "t".into(),
            config_name: "t.toml".into(),
            config_text: String::new(),
            loops: vec![l("main", vec![est], main_mode, main_over), l("slow", vec![plant], slow_mode, slow_over)],
            simulated: true,
        };
        (info, pool)
    }

    #[test]
    fn variables_go_to_their_writers_paths_in_their_writers_loops() {
        let (info, pool) = system();
        let layout = Layout::new(&info, &pool);
        let paths = |li: usize| -> Vec<(String, Panel)> {
            layout.loops[li].series.iter().map(|s| (s.path.clone(), s.panel)).collect()
        };
        assert_eq!(
            paths(0),
            [
                ("/pool/sp".to_string(), Panel::Signals),
                ("/main/est/theta".to_string(), Panel::Parameters),
                ("/main/est/lambda".to_string(), Panel::Settings),
                ("/main/mode".to_string(), Panel::Status),
                ("/main/timing/overruns".to_string(), Panel::Status),
            ]
        );
        assert_eq!(paths(1)[0], ("/slow/plant/y".to_string(), Panel::Signals));
        let tf = &layout.loops[1].transfer_functions[0];
        assert_eq!((tf.path.as_str(), tf.num_len, tf.den_len), ("/slow/plant/model", 2, 2));
        assert!(layout.loops[0].transfer_functions.is_empty(), "g is logged once, by its writer's loop");
    }

    #[test]
    fn ranges_tile_the_copied_values_and_names_follow_the_historian() {
        let (info, pool) = system();
        let layout = Layout::new(&info, &pool);
        for l in &layout.loops {
            let mut ranges: Vec<Range<usize>> = l.series.iter().map(|s| s.range.clone()).collect();
            ranges.extend(l.transfer_functions.iter().map(|t| t.range.clone()));
            ranges.sort_by_key(|r| r.start);
            let mut at = 0;
            for r in ranges {
                assert_eq!(r.start, at);
                at = r.end;
            }
            assert_eq!(at, l.value_len);
            let copied: usize = l.copied.iter().map(|&v| pool.data(v).len()).sum();
            assert_eq!(copied, l.value_len);
        }
        let theta = layout.loops[0].series.iter().find(|s| s.path == "/main/est/theta").unwrap();
        assert_eq!(theta.names, ["theta[0]", "theta[1]"]);
        assert_eq!(layout.loops[1].transfer_functions[0].range.len(), 5);
    }
}
