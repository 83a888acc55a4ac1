//! The layout the viewer opens with, stored in the recording as a blueprint.
//!
//! One tab per loop, then one with the config and the versions:
//! ```text
//! | signals, one panel per unit                | |G| dB vs ω      | pole-zero |
//! | parameters (estimates, gains)              | phase deg vs ω  |   map     |
//! | timing (µs)                                |   (one tab per transfer     |
//! | status (mode, overruns, dropped samples)   |    function of the loop)    |
//! ```
//!
//! Rerun 0.36's Rust SDK has a blueprint builder (`re_sdk::blueprint`), but it cannot set a
//! view's properties, and a time-series view without them opens on a minute around the time
//! cursor instead of the whole run. So this module logs the blueprint archetypes itself, as
//! that builder does (containers, views and their contents, the viewport, the panels, all at
//! `blueprint = 0` in a blueprint store), and adds each time series' `TimeAxis` with an
//! unbounded range.

use super::paths::{self, LoopLayout, Panel, TfSeries};
use re_sdk::external::re_log_types::{BlueprintActivationCommand, LogMsg};
use re_sdk::{RecordingStream, RecordingStreamBuilder, RecordingStreamResult};
use re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, PanelBlueprint, TimeAxis, TimePanelBlueprint, ViewBlueprint, ViewContents, ViewportBlueprint,
};
use re_sdk_types::blueprint::components::{
    AutoLayout, AutoViews, ColumnShare, ContainerKind, IncludedContent, PanelState, PlayState, QueryExpression,
    RootContainer, RowShare, TimeRange, TimelineName, ViewClass,
};
use re_sdk_types::datatypes;
use re_sdk_types::external::uuid::Uuid;

/// Build the blueprint and send it through `rec` (into the .rrd, or to the viewer), active at once.
pub fn send(rec: &RecordingStream, loops: &[LoopLayout]) -> RecordingStreamResult<()> {
    let (bp, storage) = RecordingStreamBuilder::new("multicon").blueprint().memory()?;
    bp.set_time_sequence("blueprint", 0);
    let w = Writer { bp };
    let mut tabs = Vec::new();
    for l in loops {
        tabs.push(loop_tab(&w, l)?);
    }
    let config = w.view("TextDocument", "config", &format!("{}/config", paths::RUN), &[])?;
    let versions = w.view("TextDocument", "versions", &format!("{}/versions", paths::RUN), &[])?;
    tabs.push(w.container(ContainerKind::Horizontal, "run", &[config, versions], Shares::None)?);
    let root = w.container(ContainerKind::Tabs, "multicon", &tabs, Shares::None)?;
    w.bp.log(
        "viewport",
        &ViewportBlueprint::new()
            .with_root_container(RootContainer(root.id.into()))
            .with_auto_layout(AutoLayout(datatypes::Bool(false)))
            .with_auto_views(AutoViews(datatypes::Bool(false))),
    )?;
    w.bp.log("blueprint_panel", &PanelBlueprint::new().with_state(PanelState::Collapsed))?;
    w.bp.log("selection_panel", &PanelBlueprint::new().with_state(PanelState::Collapsed))?;
    // Following: the cursor at the newest data (the end of a finished recording), so the
    // Bode and pole-zero panels show the last transfer functions; on the run's own time.
    w.bp.log(
        "time_panel",
        &TimePanelBlueprint::new()
            .with_state(PanelState::Collapsed)
            .with_timeline(TimelineName("time".into()))
            .with_play_state(PlayState::Following),
    )?;
    let msgs = storage.take();
    let Some(blueprint_id) = msgs.iter().find_map(|m| match m {
        LogMsg::SetStoreInfo(info) => Some(info.info.store_id.clone()),
        _ => None,
    }) else {
        return Ok(());
    };
    rec.send_blueprint(msgs, BlueprintActivationCommand { blueprint_id, make_active: true, make_default: true });
    Ok(())
}

/// A logged container or view, as a parent refers to it.
struct Item {
    id: Uuid,
    path: String,
}

enum Shares {
    None,
    Columns(Vec<f32>),
    Rows(Vec<f32>),
}

struct Writer {
    bp: RecordingStream,
}

impl Writer {
    fn container(
        &self,
        kind: ContainerKind,
        name: &str,
        children: &[Item],
        shares: Shares,
    ) -> RecordingStreamResult<Item> {
        let id = Uuid::new_v4();
        let mut arch = ContainerBlueprint::new(kind)
            .with_display_name(name)
            .with_contents(children.iter().map(|c| IncludedContent(c.path.as_str().into())));
        match shares {
            Shares::None => {}
            Shares::Columns(s) => {
                arch = arch.with_col_shares(s.into_iter().map(|s| ColumnShare(datatypes::Float32(s))))
            }
            Shares::Rows(s) => arch = arch.with_row_shares(s.into_iter().map(|s| RowShare(datatypes::Float32(s)))),
        }
        let path = format!("container/{id}");
        self.bp.log(path.as_str(), &arch)?;
        Ok(Item { id, path })
    }

    /// A view of `class` showing `origin`'s subtree, or exactly the `queries` when given.
    fn view(&self, class: &str, name: &str, origin: &str, queries: &[String]) -> RecordingStreamResult<Item> {
        let id = Uuid::new_v4();
        let path = format!("view/{id}");
        let contents: Vec<String> = if queries.is_empty() {
            vec!["$origin/**".into()]
        } else {
            queries.iter().map(|p| format!("+ {p}")).collect()
        };
        self.bp.log(
            format!("{path}/ViewContents"),
            &ViewContents::new(contents.into_iter().map(|q| QueryExpression(q.into()))),
        )?;
        self.bp.log(
            path.as_str(),
            &ViewBlueprint::new(ViewClass(class.into())).with_display_name(name).with_space_origin(origin),
        )?;
        if class == "TimeSeries" {
            let whole_run = datatypes::TimeRange {
                start: datatypes::TimeRangeBoundary::Infinite,
                end: datatypes::TimeRangeBoundary::Infinite,
            };
            self.bp.log(format!("{path}/TimeAxis"), &TimeAxis::new().with_view_range(TimeRange(whole_run)))?;
        }
        Ok(Item { id, path })
    }

    fn series(&self, name: String, entities: impl IntoIterator<Item = String>) -> RecordingStreamResult<Item> {
        let entities: Vec<String> = entities.into_iter().collect();
        self.view("TimeSeries", &name, "/", &entities)
    }
}

fn loop_tab(w: &Writer, l: &LoopLayout) -> RecordingStreamResult<Item> {
    let in_panel = |panel: Panel| -> Vec<String> {
        l.series.iter().filter(|s| s.panel == panel).map(|s| s.path.clone()).collect()
    };
    let mut left = Vec::new();
    let mut shares = Vec::new();
    // The first unit to appear (usually the setpoint's, which the measurement shares) gets the
    // most room: the loop's main figure.
    for (i, (unit, paths)) in signals_by_unit(l).into_iter().enumerate() {
        let name =
            if unit.is_empty() { format!("{}: signals", l.name) } else { format!("{}: signals [{unit}]", l.name) };
        left.push(w.series(name, paths)?);
        shares.push(if i == 0 { 3.0 } else { 1.5 });
    }
    let parameters = in_panel(Panel::Parameters);
    if !parameters.is_empty() {
        left.push(w.series(format!("{}: parameters", l.name), parameters)?);
        shares.push(2.0);
    }
    let timing = [l.timing("exec"), l.timing("jitter")].into_iter().chain(l.tasks.iter().map(|t| l.step_time(t)));
    left.push(w.series(format!("{}: timing [µs]", l.name), timing)?);
    let status = in_panel(Panel::Status).into_iter().chain([paths::DROPPED.to_string()]);
    left.push(w.series(format!("{}: status", l.name), status)?);
    shares.extend([2.0, 1.0]);
    let left =
        w.container(ContainerKind::Vertical, &format!("{}: time series", l.name), &left, Shares::Rows(shares))?;
    if l.transfer_functions.is_empty() {
        return w.container(ContainerKind::Horizontal, &l.name, &[left], Shares::None);
    }
    let mut tf_tabs = Vec::new();
    for tf in &l.transfer_functions {
        tf_tabs.push(tf_tab(w, tf)?);
    }
    let right = w.container(ContainerKind::Tabs, &format!("{}: transfer functions", l.name), &tf_tabs, Shares::None)?;
    w.container(ContainerKind::Horizontal, &l.name, &[left, right], Shares::Columns(vec![1.0, 1.4]))
}

/// A loop's signals by unit, one group per unit in the order the units first appear: each gets
/// its own axis, so a temperature near 35 degC is not drawn on the scale of a valve near 50 %,
/// a residual near 0 or a thermocouple number.
pub fn signals_by_unit(l: &LoopLayout) -> Vec<(String, Vec<String>)> {
    let mut groups: Vec<(String, Vec<String>)> = Vec::new();
    for s in l.series.iter().filter(|s| s.panel == Panel::Signals) {
        match groups.iter_mut().find(|(unit, _)| *unit == s.meta.unit) {
            Some((_, paths)) => paths.push(s.path.clone()),
            None => groups.push((s.meta.unit.clone(), vec![s.path.clone()])),
        }
    }
    if groups.is_empty() {
        groups.push((String::new(), Vec::new()));
    }
    groups
}

fn tf_tab(w: &Writer, tf: &TfSeries) -> RecordingStreamResult<Item> {
    let name = &tf.meta.variable;
    let magnitude = w.view("2D", &format!("{name}: |G| [dB]"), &format!("{}/bode/magnitude", tf.path), &[])?;
    let phase = w.view("2D", &format!("{name}: phase [deg]"), &format!("{}/bode/phase", tf.path), &[])?;
    let bode = w.container(ContainerKind::Vertical, &format!("{name}: Bode"), &[magnitude, phase], Shares::None)?;
    let pole_zero = w.view("2D", &format!("{name}: poles × zeros ○"), &format!("{}/pole_zero", tf.path), &[])?;
    w.container(ContainerKind::Horizontal, name, &[bode, pole_zero], Shares::Columns(vec![1.6, 1.0]))
}
