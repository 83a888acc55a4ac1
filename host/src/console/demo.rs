//! A console with one demo host (a PI loop on a heater) as `hello`, `ls` and a tick's values
//! would fill it: for the tests, the README's screenshot and the drawing benchmark.

use super::app::App;
use super::model::{Model, Update};
use crate::net::protocol::{HostInfo, LoopState, LoopTiming, PortInfo, TaskPorts, VariableInfo};
use crate::net::wire::WireValue;
use crate::pool::Quality;
use multicon_sdk::Shape;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use std::time::Instant;

fn port(name: &str, role: &str, variable: &str) -> PortInfo {
    PortInfo { name: name.into(), role: role.into(), variable: variable.into() }
}

fn variable(name: &str, unit: &str, writer: &str) -> VariableInfo {
    VariableInfo {
        name: name.into(),
        key: format!("multicon/demo/{name}"),
        type_name: "scalar".into(),
        unit: unit.into(),
        description: String::new(),
        writer: writer.into(),
        quality: "good".into(),
    }
}

/// One host running a PI loop on a heater: what `hello` and `ls` would say.
pub fn host_info() -> (HostInfo, Vec<VariableInfo>) {
    let timing = LoopTiming {
        ticks: 42,
        overruns: 0,
        exec_p50_ns: 31_000,
        exec_p99_ns: 44_000,
        exec_max_ns: 61_000,
        late_p99_ns: 180_000,
        late_max_ns: 420_000,
        realtime: true,
    };
    let info = HostInfo {
        system: "demo".into(),
        host: "ctl".into(),
        paused: false,
        loops: vec![LoopState { name: "main".into(), period: 8.0, mode: "auto".into(), timing: Some(timing) }],
        instances: vec!["plant".into(), "pi".into()],
        tasks: vec![
            TaskPorts {
                instance: "plant".into(),
                plugin: "csth".into(),
                loop_name: "main".into(),
                ports: vec![port("valve", "input", "u"), port("temperature", "output", "y")],
            },
            TaskPorts {
                instance: "pi".into(),
                plugin: "pid".into(),
                loop_name: "main".into(),
                ports: vec![
                    port("kc", "parameter", "pi.kc"),
                    port("sp", "input", "sp"),
                    port("y", "input", "y"),
                    port("u", "output", "u"),
                    port("ki", "parameter", "pi.ki"),
                ],
            },
        ],
    };
    let variables = vec![
        variable("u", "%", "output pi.u"),
        variable("y", "degC", "output plant.y"),
        variable("sp", "degC", "[variables]"),
        variable("pi.kc", "", "parameter pi.kc"),
        variable("pi.ki", "1/s", "parameter pi.ki"),
    ];
    (info, variables)
}

pub fn scalar(v: f64, period: f64, quality: Quality) -> WireValue {
    WireValue { shape: Shape::scalar(), quality, time_ns: 0, period, data: vec![v] }
}

pub fn value(app: &mut App, name: &str, v: f64, period: f64, now: Instant) {
    app.apply(Update::Value { key: format!("multicon/demo/{name}"), value: scalar(v, period, Quality::Good) }, now);
}

/// The console after the host answered and a tick's values arrived, the `pi` instance selected.
pub fn fixture(now: Instant) -> App {
    let mut app = App::new(Model::new("multicon", "tcp/127.0.0.1:7447", now));
    let (info, variables) = host_info();
    app.apply(Update::Connected, now);
    app.apply(Update::Hosts(vec![info]), now);
    app.apply(Update::Variables { system: "demo".into(), host: "ctl".into(), variables }, now);
    for (name, v, period) in
        [("u", 52.5, 8.0), ("y", 35.2, 8.0), ("sp", 35.0, 0.0), ("pi.kc", 3.0, 8.0), ("pi.ki", 0.019, 8.0)]
    {
        value(&mut app, name, v, period, now);
    }
    app.on_key(KeyEvent::new(KeyCode::Down, KeyModifiers::NONE));
    app
}
