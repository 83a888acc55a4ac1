//! What a recording says once, as static data: the resolved config, the versions of Multicon,
//! its plugins and the Rerun SDK, each entity's unit, description and series names.

use super::paths::{self, Layout, Panel, VarMeta};
use crate::observe::RunInfo;
use re_sdk::external::arrow::array::{ArrayRef, Float64Array, StringArray};
use re_sdk::{RecordingStream, RecordingStreamResult};
use re_sdk_types::AnyValues;
use re_sdk_types::archetypes::{SeriesLines, TextDocument};
use re_sdk_types::components::Color;
use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

pub const MULTICON_VERSION: &str = env!("CARGO_PKG_VERSION");

/// The Rerun SDK this host was built with.
pub fn rerun_version() -> String {
    re_sdk::build_info().version.to_string()
}

/// Plugin name → version, of the run's tasks.
pub fn plugin_versions(info: &RunInfo) -> BTreeMap<String, String> {
    info.loops.iter().flat_map(|l| &l.tasks).map(|t| (t.plugin.clone(), t.plugin_version.clone())).collect()
}

pub fn text(values: &[&str]) -> ArrayRef {
    Arc::new(StringArray::from(values.to_vec()))
}

pub fn numbers(values: impl IntoIterator<Item = f64>) -> ArrayRef {
    Arc::new(Float64Array::from_iter_values(values))
}

pub fn log_run(rec: &RecordingStream, info: &RunInfo) -> RecordingStreamResult<()> {
    let clock = if info.simulated { "simulated" } else { "real time" };
    let config = format!(
        "# {}\n\nConfig `{}`, run on {clock}.\n\n```toml\n{}\n```\n",
        info.system,
        info.config_name,
        info.config_text.trim_end()
    );
    rec.log_static(format!("{}/config", paths::RUN), &TextDocument::from_markdown(config))?;
    rec.log_static(
        format!("{}/config", paths::RUN),
        &AnyValues::default()
            .with_component_from_data("config_name", text(&[&info.config_name]))
            .with_component_from_data("config_text", text(&[&info.config_text]))
            .with_component_from_data("clock", text(&[clock])),
    )?;

    let plugins = plugin_versions(info);
    let rerun = rerun_version();
    let mut table =
        format!("| component | version |\n|---|---|\n| multicon | {MULTICON_VERSION} |\n| rerun SDK | {rerun} |\n");
    for (name, version) in &plugins {
        table.push_str(&format!("| plugin {name} | {version} |\n"));
    }
    let names: Vec<&str> = plugins.keys().map(String::as_str).collect();
    let plugin_versions: Vec<&str> = plugins.values().map(String::as_str).collect();
    let versions = AnyValues::default()
        .with_component_from_data("multicon", text(&[MULTICON_VERSION]))
        .with_component_from_data("rerun_sdk", text(&[&rerun]))
        .with_component_from_data("plugins", text(&names))
        .with_component_from_data("plugin_versions", text(&plugin_versions));
    rec.log_static(format!("{}/versions", paths::RUN), &TextDocument::from_markdown(table))?;
    rec.log_static(format!("{}/versions", paths::RUN), &versions)?;
    rec.send_property("versions", &versions)?;
    rec.log_static(paths::DROPPED, &SeriesLines::new().with_names(["dropped samples"]))?;
    Ok(())
}

fn describe(meta: &VarMeta) -> AnyValues {
    AnyValues::default()
        .with_component_from_data("variable", text(&[&meta.variable]))
        .with_component_from_data("unit", text(&[&meta.unit]))
        .with_component_from_data("description", text(&[&meta.description]))
        .with_component_from_data("shape", text(&[&meta.shape]))
        .with_component_from_data("writer", text(&[&meta.writer]))
}

/// Distinct colours, handed out in order within each panel of a loop (Rerun's own pick by
/// entity path often gives neighbouring series near-identical hues).
const PALETTE: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

/// Series names and colours, step lines for flags and operator-set values, and each
/// variable's unit and description.
pub fn log_entities(rec: &RecordingStream, layout: &Layout) -> RecordingStreamResult<()> {
    for l in &layout.loops {
        let mut used: HashMap<Panel, usize> = HashMap::new();
        for s in &l.series {
            let next = used.entry(s.panel).or_default();
            let colors: Vec<Color> = (0..s.names.len())
                .map(|i| {
                    let [r, g, b] = PALETTE[(*next + i) % PALETTE.len()];
                    Color::from_rgb(r, g, b)
                })
                .collect();
            *next += s.names.len();
            let mut lines = SeriesLines::new().with_names(s.names.iter().map(String::as_str)).with_colors(colors);
            if s.flag || s.on_change {
                lines = lines.with_interpolation_mode(re_sdk_types::components::InterpolationMode::StepAfter);
            }
            rec.log_static(s.path.as_str(), &lines)?;
            rec.log_static(s.path.as_str(), &describe(&s.meta))?;
        }
        for t in &l.transfer_functions {
            rec.log_static(t.path.as_str(), &describe(&t.meta))?;
        }
        let micros = |rec: &RecordingStream, path: String, name: &str, description: &str| {
            rec.log_static(path.as_str(), &SeriesLines::new().with_names([name]))?;
            rec.log_static(
                path.as_str(),
                &AnyValues::default()
                    .with_component_from_data("unit", text(&["µs"]))
                    .with_component_from_data("description", text(&[description])),
            )
        };
        micros(rec, l.timing("exec"), "tick exec [µs]", "execution time of the whole tick")?;
        micros(
            rec,
            l.timing("jitter"),
            "start lateness [µs]",
            "how late the tick started after its deadline (0 on simulated time)",
        )?;
        for task in &l.tasks {
            micros(rec, l.step_time(task), &format!("{task} step [µs]"), "execution time of this task's step")?;
        }
    }
    Ok(())
}
