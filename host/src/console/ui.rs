//! Drawing the console: a header with the link's state, the loops table (mode, period, ticks,
//! overruns, execution time, lateness), the instances and the selected instance's ports (value,
//! unit, quality, staged change), the trend chart, and the staged changes, status and keys.
//! Draws any `ratatui` backend: the terminal, or a `TestBackend` in tests.

use super::app::{App, Confirm, KEYS, Pane, Status};
use super::model::{Freshness, HostState, Link, Model, ordered_ports};
use crate::net::protocol::LoopTiming;
use crate::net::wire;
use multicon_sdk::Kind;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Borders, Cell, Chart, Clear, Dataset, GraphType, Paragraph, Row, Table, Wrap};
use std::time::Instant;

/// Colours of the trend lines, in the order variables are picked.
const TREND_COLORS: [Color; 6] = [Color::Cyan, Color::Yellow, Color::Magenta, Color::Green, Color::Red, Color::Blue];
/// Seconds of history the trend shows.
const TREND_WINDOW_S: f64 = 120.0;

pub fn draw(frame: &mut Frame, app: &App, now: Instant) {
    let area = frame.area();
    let loops_height = (app.model.loops().len() as u16 + 3).clamp(4, 9);
    let trend_height = if app.model.trends.is_empty() { 3 } else { 12 };
    let [header, loops, middle, trend, staged, status, keys] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(loops_height),
        Constraint::Min(6),
        Constraint::Length(trend_height),
        Constraint::Length(1),
        Constraint::Length(1),
        Constraint::Length(2),
    ])
    .areas(area);
    draw_header(frame, header, app, now);
    draw_loops(frame, loops, app, now);
    let [instances, ports] = Layout::horizontal([Constraint::Length(26), Constraint::Min(30)]).areas(middle);
    draw_instances(frame, instances, app);
    draw_ports(frame, ports, app, now);
    draw_trend(frame, trend, &app.model);
    draw_staged(frame, staged, app);
    draw_status(frame, status, app);
    draw_keys(frame, keys);
    if let Some(confirm) = &app.confirm {
        draw_confirm(frame, area, confirm);
    }
}

fn focus_block(title: String, focused: bool) -> Block<'static> {
    let style = if focused { Style::new().fg(Color::Cyan).add_modifier(Modifier::BOLD) } else { Style::new() };
    Block::new().borders(Borders::ALL).border_style(style).title(Span::styled(title, style))
}

fn draw_header(frame: &mut Frame, area: Rect, app: &App, now: Instant) {
    let m = &app.model;
    let (state, style) = match &m.link {
        Link::Connecting => ("connecting".to_string(), Style::new().fg(Color::Yellow)),
        Link::Connected => {
            let lost = m.hosts.iter().filter(|h| h.lost_since.is_some()).count();
            if lost > 0 {
                (format!("connected, {lost} host(s) lost"), Style::new().fg(Color::Red))
            } else {
                ("connected".to_string(), Style::new().fg(Color::Green))
            }
        }
        Link::Unreachable(_, since) => {
            (format!("DISCONNECTED for {:.0} s, retrying", now.duration_since(*since).as_secs_f64()), red_bold())
        }
    };
    let busy = if app.pending > 0 { format!("  ({} request(s) under way)", app.pending) } else { String::new() };
    let line = Line::from(vec![
        Span::styled(" Multicon console ", Style::new().add_modifier(Modifier::REVERSED)),
        Span::raw(format!("  {}  ", m.endpoint)),
        Span::styled(state, style),
        Span::raw(format!("  {} host(s){busy}", m.hosts.len())),
    ]);
    frame.render_widget(Paragraph::new(line), area);
}

fn red_bold() -> Style {
    Style::new().fg(Color::Red).add_modifier(Modifier::BOLD)
}

fn draw_loops(frame: &mut Frame, area: Rect, app: &App, now: Instant) {
    let m = &app.model;
    let header = Row::new(["HOST", "LOOP", "MODE", "PERIOD", "TICKS", "OVERRUNS", "EXEC p50/p99/max", "LATE p99/max"])
        .style(Style::new().add_modifier(Modifier::BOLD));
    let rows = m.loops().into_iter().enumerate().map(|(i, (h, l))| {
        let host = &m.hosts[h];
        let lp = &host.info.loops[l];
        let timing = lp.timing.unwrap_or_default();
        let host_cell = match host.lost_since {
            Some(since) => Cell::from(format!("{} LOST {:.0}s", host.label(), now.duration_since(since).as_secs_f64()))
                .style(red_bold()),
            None if host.info.paused => {
                Cell::from(format!("{} paused", host.label())).style(Style::new().fg(Color::Yellow))
            }
            None => Cell::from(host.label()),
        };
        let mode_style = if lp.mode == "auto" { Style::new().fg(Color::Green) } else { Style::new().fg(Color::Yellow) };
        let row = Row::new(vec![
            host_cell,
            Cell::from(lp.name.clone()),
            Cell::from(lp.mode.clone()).style(mode_style),
            Cell::from(format!("{} s", short(lp.period))),
            Cell::from(timing.ticks.to_string()),
            Cell::from(timing.overruns.to_string()).style(if timing.overruns > 0 {
                Style::new().fg(Color::Red)
            } else {
                Style::new()
            }),
            Cell::from(exec(&timing)),
            Cell::from(lateness(&timing)),
        ]);
        if app.focus == Pane::Loops && i == app.loop_sel { row.style(selected()) } else { row }
    });
    let widths = [
        Constraint::Min(14),
        Constraint::Length(10),
        Constraint::Length(6),
        Constraint::Length(8),
        Constraint::Length(7),
        Constraint::Length(8),
        Constraint::Length(22),
        Constraint::Length(16),
    ];
    let table = Table::new(rows, widths).header(header).block(focus_block(" Loops ".into(), app.focus == Pane::Loops));
    frame.render_widget(table, area);
}

fn selected() -> Style {
    Style::new().add_modifier(Modifier::REVERSED)
}

fn exec(t: &LoopTiming) -> String {
    if t.ticks == 0 {
        return "-".into();
    }
    format!("{}/{}/{}", duration(t.exec_p50_ns), duration(t.exec_p99_ns), duration(t.exec_max_ns))
}

fn lateness(t: &LoopTiming) -> String {
    if !t.realtime || t.ticks == 0 {
        return "- (sim)".into();
    }
    format!("{}/{}", duration(t.late_p99_ns), duration(t.late_max_ns))
}

/// Nanoseconds in the unit that suits them, to 2-3 significant digits (the percentiles are
/// only known to 12.5 % anyway).
fn duration(ns: u64) -> String {
    let (value, unit) = match ns {
        0..1_000 => return format!("{ns} ns"),
        1_000..1_000_000 => (ns as f64 / 1e3, "µs"),
        1_000_000..1_000_000_000 => (ns as f64 / 1e6, "ms"),
        _ => (ns as f64 / 1e9, "s"),
    };
    if value >= 10.0 { format!("{value:.0} {unit}") } else { format!("{value:.1} {unit}") }
}

/// A number with at most 4 significant digits after the point, trailing zeros dropped.
pub fn short(x: f64) -> String {
    if !x.is_finite() {
        return x.to_string();
    }
    if x == x.trunc() && x.abs() < 1e9 {
        return format!("{x:.0}");
    }
    let magnitude = if x == 0.0 { 0 } else { x.abs().log10().floor() as i32 };
    let decimals = (4 - magnitude).clamp(0, 8) as usize;
    let text = format!("{x:.decimals$}");
    let text = if text.contains('.') { text.trim_end_matches('0').trim_end_matches('.').to_string() } else { text };
    if text == "-0" { "0".into() } else { text }
}

fn draw_instances(frame: &mut Frame, area: Rect, app: &App) {
    let m = &app.model;
    let mut lines = Vec::new();
    let mut last: Option<(usize, &str)> = None;
    for (i, (h, task)) in m.tasks().into_iter().enumerate() {
        if last.is_none_or(|(lh, _)| lh != h) {
            let style =
                if m.hosts[h].lost_since.is_some() { red_bold() } else { Style::new().add_modifier(Modifier::BOLD) };
            lines.push(Line::styled(m.hosts[h].label(), style));
        }
        if last.is_none_or(|(lh, ll)| lh != h || ll != task.loop_name) {
            lines.push(Line::styled(format!(" {}", task.loop_name), Style::new().fg(Color::DarkGray)));
        }
        last = Some((h, task.loop_name.as_str()));
        let text = format!("  {} ({})", task.instance, task.plugin);
        let style = if i == app.task_sel {
            if app.focus == Pane::Instances { selected() } else { Style::new().add_modifier(Modifier::BOLD) }
        } else {
            Style::new()
        };
        lines.push(Line::styled(text, style));
    }
    if lines.is_empty() {
        lines.push(Line::raw("no host answers yet"));
    }
    let block = focus_block(" Instances ".into(), app.focus == Pane::Instances);
    frame.render_widget(Paragraph::new(lines).block(block), area);
}

fn draw_ports(frame: &mut Frame, area: Rect, app: &App, now: Instant) {
    let m = &app.model;
    let Some((h, task)) = app.selected_task() else {
        frame.render_widget(Paragraph::new("").block(focus_block(" Ports ".into(), app.focus == Pane::Ports)), area);
        return;
    };
    let host = &m.hosts[h];
    let title = format!(" {} ({}) · loop {} · {} ", task.instance, task.plugin, task.loop_name, host.label());
    let header = Row::new(["PORT", "ROLE", "VARIABLE", "VALUE", "UNIT", "QUALITY"])
        .style(Style::new().add_modifier(Modifier::BOLD));
    let rows = ordered_ports(task).into_iter().enumerate().map(|(i, port)| {
        let param = format!("{}.{}", task.instance, port.name);
        let mut value = value_text(m, host, &port.variable);
        if let Some(v) = app.staged_value(&host.info.system, &host.info.host, &param) {
            value = format!("{value} → {v}");
        }
        if i == app.port_sel
            && let Some(text) = &app.editing
        {
            value = format!("{text}▏");
        }
        let freshness = m.freshness(host, &port.variable, now);
        let unit = host.variable(&port.variable).map(|v| v.unit.clone()).unwrap_or_default();
        let trend = if m.trends.iter().any(|t| t.key == host.key(&m.prefix, &port.variable)) { " ~" } else { "" };
        let role = match port.role.as_str() {
            "input" => "in",
            "output" => "out",
            _ => "param",
        };
        let row = Row::new(vec![
            Cell::from(format!("{}{trend}", port.name)),
            Cell::from(role),
            Cell::from(port.variable.clone()),
            Cell::from(value),
            Cell::from(unit),
            Cell::from(freshness.name()).style(freshness_style(freshness)),
        ]);
        if app.focus == Pane::Ports && i == app.port_sel {
            row.style(if app.editing.is_some() { Style::new().fg(Color::Black).bg(Color::Yellow) } else { selected() })
        } else {
            row
        }
    });
    let widths = [
        Constraint::Length(15),
        Constraint::Length(5),
        Constraint::Length(18),
        Constraint::Min(16),
        Constraint::Length(8),
        Constraint::Length(7),
    ];
    let table = Table::new(rows, widths).header(header).block(focus_block(title, app.focus == Pane::Ports));
    frame.render_widget(table, area);
}

fn freshness_style(f: Freshness) -> Style {
    match f {
        Freshness::Fresh => Style::new().fg(Color::Green),
        Freshness::Stale => Style::new().fg(Color::Yellow),
        Freshness::Bad => red_bold(),
        Freshness::Missing => Style::new().fg(Color::DarkGray),
    }
}

/// The latest value of a variable, short.
fn value_text(m: &Model, host: &HostState, variable: &str) -> String {
    match m.sample(host, variable) {
        None => "-".into(),
        Some(s) => match s.value.shape.kind {
            Kind::Scalar => short(s.value.data[0]),
            _ => wire::format_value(s.value.shape, &s.value.data),
        },
    }
}

fn draw_trend(frame: &mut Frame, area: Rect, m: &Model) {
    if m.trends.is_empty() {
        let hint = Paragraph::new("t on a scalar port follows it here").block(Block::bordered().title(" Trend "));
        frame.render_widget(hint, area);
        return;
    }
    let latest = m.trends.iter().filter_map(|t| t.points.back().map(|p| p.0)).fold(0.0, f64::max);
    let from = (latest - TREND_WINDOW_S).max(0.0);
    let points: Vec<Vec<(f64, f64)>> =
        m.trends.iter().map(|t| t.points.iter().copied().filter(|p| p.0 >= from).collect()).collect();
    let (lo, hi) =
        points.iter().flatten().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
    let (lo, hi) = if lo.is_finite() { widen(lo, hi) } else { (0.0, 1.0) };
    let datasets = m
        .trends
        .iter()
        .zip(&points)
        .enumerate()
        .map(|(i, (t, p))| {
            Dataset::default()
                .name(t.label.clone())
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(Style::new().fg(TREND_COLORS[i % TREND_COLORS.len()]))
                .data(p)
        })
        .collect();
    let chart = Chart::new(datasets)
        .block(Block::bordered().title(format!(" Trend (last {TREND_WINDOW_S:.0} s) ")))
        .x_axis(Axis::default().bounds([from, from.max(latest).max(from + 1.0)]))
        .y_axis(Axis::default().bounds([lo, hi]).labels([short(lo), short(hi)]));
    frame.render_widget(chart, area);
}

/// A value range with some room above and below; a flat line gets a unit-wide band.
fn widen(lo: f64, hi: f64) -> (f64, f64) {
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(1.0) {
        return (lo - 0.5, hi + 0.5);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

fn draw_staged(frame: &mut Frame, area: Rect, app: &App) {
    let line = if app.staged.is_empty() {
        Line::styled(" staged: none", Style::new().fg(Color::DarkGray))
    } else {
        let list: Vec<String> = app.staged.iter().map(|s| format!("{} = {}", s.param, s.value)).collect();
        Line::from(vec![
            Span::styled(" staged: ", Style::new().add_modifier(Modifier::BOLD)),
            Span::styled(list.join(", "), Style::new().fg(Color::Yellow)),
            Span::raw("   s: send as one set, d: discard"),
        ])
    };
    frame.render_widget(Paragraph::new(line), area);
}

fn draw_status(frame: &mut Frame, area: Rect, app: &App) {
    let line = match &app.status {
        Status::None => Line::raw(""),
        Status::Info(m) => Line::raw(format!(" {m}")),
        Status::Error(m) => Line::styled(format!(" {m}"), red_bold()),
    };
    frame.render_widget(Paragraph::new(line).wrap(Wrap { trim: false }), area);
}

fn draw_keys(frame: &mut Frame, area: Rect) {
    let spans: Vec<Span> = KEYS
        .iter()
        .flat_map(|(k, what)| {
            [Span::styled(format!(" {k}"), Style::new().add_modifier(Modifier::BOLD)), Span::raw(format!(" {what} "))]
        })
        .collect();
    let help = Paragraph::new(Line::from(spans)).style(Style::new().fg(Color::Gray)).wrap(Wrap { trim: true });
    frame.render_widget(help, area);
}

fn draw_confirm(frame: &mut Frame, area: Rect, confirm: &Confirm) {
    let question = match confirm {
        Confirm::QuitHost { system, host } => {
            format!("End the run of host '{host}' (system '{system}')? Its historians are closed complete.")
        }
        Confirm::Leave => "Leave the console? The staged changes are not sent.".into(),
    };
    let width = (question.chars().count() as u16 + 4).min(area.width);
    let height = 4.min(area.height);
    let popup = Rect { x: area.x + (area.width - width) / 2, y: area.y + (area.height - height) / 2, width, height };
    frame.render_widget(Clear, popup);
    let text =
        vec![Line::raw(question), Line::styled("y: yes, any other key: no", Style::new().add_modifier(Modifier::BOLD))];
    frame.render_widget(
        Paragraph::new(text)
            .block(Block::bordered().title(" Confirm ").border_style(red_bold()))
            .wrap(Wrap { trim: true }),
        popup,
    );
}

/// The screen as text, one line per row (trailing blanks trimmed): what a `width`×`height`
/// terminal shows. For tests and the README's screenshot.
pub fn screen_text(app: &App, width: u16, height: u16, now: Instant) -> String {
    let mut terminal = ratatui::Terminal::new(ratatui::backend::TestBackend::new(width, height)).expect("test backend");
    terminal.draw(|frame| draw(frame, app, now)).expect("draw on a test backend");
    buffer_text(terminal.backend().buffer())
}

/// A buffer's symbols as lines.
pub fn buffer_text(buffer: &ratatui::buffer::Buffer) -> String {
    let area = buffer.area;
    let mut out = String::new();
    for y in 0..area.height {
        let line: String = (0..area.width).map(|x| buffer[(x, y)].symbol()).collect();
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}
