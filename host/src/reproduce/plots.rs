//! An entry's plot descriptions made into charts: recorded signals against the sample index,
//! rows' measured values against an x the table gives, or a computation's own chart.

use super::catalogue::{Plot, TimePanel};
use super::compute::Computed;
use super::evaluate::Judged;
use super::run::Recording;
use crate::chart::{Axis, Chart, Mark, Panel, Rendered, Series, Style};
use std::collections::HashMap;

/// Width of the report's images, and each panel's height, in pixels.
const WIDTH: u32 = 1100;
const PANEL_HEIGHT: u32 = 300;

/// Where a drawn series comes from, for the report's JSON (and the test that checks the pixels).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Source {
    pub label: String,
    /// The run whose historian the series was read from (time plots).
    pub run: Option<String>,
    /// The signal, as the table writes it (time plots).
    pub signal: Option<String>,
    /// The recorded column, when the signal is one column (its values are the CSV's).
    pub column: Option<String>,
    /// The first sample drawn: the series' x is the sample index (time plots).
    pub first_sample: Option<usize>,
    /// The points drawn (measure plots and computed charts).
    pub points: Option<Vec<(f64, f64)>>,
}

impl Source {
    /// A series drawn from points given (not read from a recording).
    fn points(label: &str, run: Option<&str>, points: &[(f64, f64)]) -> Source {
        Source {
            label: label.into(),
            run: run.map(str::to_string),
            signal: None,
            column: None,
            first_sample: None,
            points: Some(points.to_vec()),
        }
    }
}

/// A chart drawn for a plot.
#[derive(Debug, Clone)]
pub struct Drawn {
    pub file: String,
    pub title: String,
    pub rendered: Rendered,
    /// Per panel, per series.
    pub sources: Vec<Vec<Source>>,
}

/// Make and draw the chart of `plot`.
pub fn draw(
    plot: &Plot,
    recordings: &HashMap<String, Recording>,
    rows: &[Judged],
    computed: &[Computed],
) -> Result<Drawn, String> {
    let (chart, sources) = match plot {
        Plot::Computed { title, compute, .. } => {
            let c = computed.iter().find(|c| &c.compute.name == compute).ok_or_else(|| format!("no '{compute}'"))?;
            let chart = Chart { title: title.clone(), ..c.chart.clone() };
            let sources = chart
                .panels
                .iter()
                .map(|p| p.series.iter().map(|s| Source::points(&s.label, Some(compute), &s.points)).collect())
                .collect();
            (chart, sources)
        }
        Plot::Compare { title, computes, .. } => compare_chart(title, computes, computed)?,
        Plot::Time { title, run, window, marks, panels, .. } => {
            time_chart(title, &recordings[run], *window, marks, panels)?
        }
        Plot::Measures { title, x_label, x_unit, y_label, series, .. } => {
            let by_name: HashMap<&str, &Judged> =
                rows.iter().filter_map(|j| Some((j.row.name.as_deref()?, j))).collect();
            let units: Vec<String> =
                series.iter().flat_map(|s| &s.points).map(|(_, r)| by_name[r.as_str()].unit()).collect();
            let unit = one_unit(&units).map_err(|e| format!("plot '{}': {e}", plot.file()))?;
            let mut sources = Vec::new();
            let series: Vec<Series> = series
                .iter()
                .map(|s| {
                    let points: Vec<(f64, f64)> = s
                        .points
                        .iter()
                        .map(|(x, r)| (*x, by_name[r.as_str()].value.clone().unwrap_or(f64::NAN)))
                        .collect();
                    sources.push(Source::points(&s.label, None, &points));
                    Series { label: s.label.clone(), points, style: Style::LineAndMarkers }
                })
                .collect();
            let whole = series.iter().flat_map(|s| &s.points).all(|(x, _)| x.fract() == 0.0);
            let x = Axis { discrete: whole, ..Axis::new(x_label, x_unit) };
            let panel = Panel::new(x, Axis::new(y_label, unit), series);
            (Chart::stacked(title.clone(), WIDTH, PANEL_HEIGHT + 60, vec![panel]), vec![sources])
        }
    };
    let rendered = crate::chart::render(&chart).map_err(|e| format!("plot '{}': {e}", plot.file()))?;
    Ok(Drawn { file: plot.file().to_string(), title: chart.title, rendered, sources })
}

/// A panel per series of the first computation's chart, holding that series of each computation
/// (matched by label), each labelled as the plot names its computation.
fn compare_chart(
    title: &str,
    computes: &[(String, String)],
    computed: &[Computed],
) -> Result<(Chart, Vec<Vec<Source>>), String> {
    let mut panels = Vec::new();
    for (name, _) in computes {
        let c = computed.iter().find(|c| &c.compute.name == name).ok_or_else(|| format!("no '{name}'"))?;
        match c.chart.panels.as_slice() {
            [panel] => panels.push((name.as_str(), panel)),
            more => return Err(format!("'{name}' draws {} panels: compare takes charts of one", more.len())),
        }
    }
    let (_, first) = panels[0];
    let mut chart_panels = Vec::new();
    let mut all_sources = Vec::new();
    for one in &first.series {
        let mut series = Vec::new();
        let mut sources = Vec::new();
        for ((name, panel), (_, label)) in panels.iter().zip(computes) {
            let s = panel.series.iter().find(|s| s.label == one.label).ok_or_else(|| {
                format!("'{name}' has no series '{}' (it draws {})", one.label, labels(&panel.series))
            })?;
            sources.push(Source::points(label, Some(name), &s.points));
            series.push(Series { label: label.clone(), points: s.points.clone(), style: s.style });
        }
        let y = Axis { label: format!("{}, {}", first.y.label, one.label), ..first.y.clone() };
        chart_panels.push(Panel::new(first.x.clone(), y, series));
        all_sources.push(sources);
    }
    Ok((Chart::stacked(title, WIDTH, PANEL_HEIGHT, chart_panels), all_sources))
}

fn labels(series: &[Series]) -> String {
    series.iter().map(|s| s.label.as_str()).collect::<Vec<_>>().join(", ")
}

fn time_chart(
    title: &str,
    recording: &Recording,
    window: Option<(usize, usize)>,
    marks: &[(f64, String)],
    panels: &[TimePanel],
) -> Result<(Chart, Vec<Vec<Source>>), String> {
    let (from, to) = window.unwrap_or((0, recording.samples()));
    let x_axis = Axis::new("sample period", format!("T = {} s", recording.period));
    let mut all_sources = Vec::new();
    let mut chart_panels = Vec::new();
    for panel in panels {
        let mut units = Vec::new();
        let mut series = Vec::new();
        let mut sources = Vec::new();
        for (signal, label) in &panel.series {
            let values = signal.evaluate(recording, from, to)?;
            units.push(signal.unit(recording)?);
            series.push(Series {
                label: label.clone(),
                points: values.iter().enumerate().map(|(k, &v)| ((from + k) as f64, v)).collect(),
                style: Style::Line,
            });
            sources.push(Source {
                label: label.clone(),
                run: Some(recording.run.clone()),
                signal: Some(signal.to_string()),
                column: signal.column().map(str::to_string),
                first_sample: Some(from),
                points: None,
            });
        }
        let unit = one_unit(&units).map_err(|e| format!("panel '{}': {e}", panel.label))?;
        let marks = marks.iter().map(|(x, label)| Mark { x: *x, label: label.clone() }).collect();
        let y = Axis { range: panel.y_range, ..Axis::new(&panel.label, unit) };
        chart_panels.push(Panel { marks, ..Panel::new(x_axis.clone(), y, series) });
        all_sources.push(sources);
    }
    Ok((Chart::stacked(title, WIDTH, PANEL_HEIGHT, chart_panels), all_sources))
}

/// The one unit the series of a panel are in ("" when none declares one).
fn one_unit(units: &[String]) -> Result<String, String> {
    let mut declared = units.iter().filter(|u| !u.is_empty());
    let first = declared.next().cloned().unwrap_or_default();
    match declared.find(|u| **u != first) {
        Some(other) => Err(format!("its series are in {first} and in {other}: one unit per panel")),
        None => Ok(first),
    }
}
