//! Drawing a [`Chart`] with plotters into an RGB buffer, and encoding it as PNG.

use super::{Chart, Frame, PALETTE, Panel, Rendered, Style, font};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Height of the chart's title, and of the legend row above each panel, in pixels.
const TITLE_HEIGHT: u32 = 36;
const LEGEND_HEIGHT: i32 = 24;
/// Series are drawn 2 px wide: solid pixels (plotters anti-aliases only 1 px lines).
const STROKE: u32 = 2;
/// Radius of a marker, and half the size of a cross, in pixels.
const MARKER: u32 = 4;
const CROSS: u32 = 7;
/// Width of the y axis's labels and description, in pixels.
const Y_LABEL_AREA: i32 = 76;

/// Draw `chart` and encode it as PNG. Fails without a font (see [`font::ensure`]), with a chart
/// that has no panel or no column, or a panel with nothing finite to draw.
pub fn render(chart: &Chart) -> Result<Rendered, String> {
    font::ensure()?;
    if chart.panels.is_empty() || chart.columns == 0 {
        return Err(format!("chart '{}' has no panel or no column", chart.title));
    }
    let rows = chart.panels.len().div_ceil(chart.columns as usize);
    let (width, height) = (chart.width, TITLE_HEIGHT + chart.panel_height * rows as u32);
    let mut rgb = vec![255u8; width as usize * height as usize * 3];
    let mut frames = Vec::new();
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        let (title, rest) = root.split_vertically(TITLE_HEIGHT);
        let style = TextStyle::from((font::FAMILY, 22).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
        title.draw_text(&chart.title, &style, (width as i32 / 2, TITLE_HEIGHT as i32 / 2)).map_err(drawing)?;
        for (panel, area) in chart.panels.iter().zip(rest.split_evenly((rows, chart.columns as usize))) {
            frames.push(draw_panel(panel, &area).map_err(|e| format!("chart '{}': {e}", chart.title))?);
        }
        root.present().map_err(drawing)?;
    }
    Ok(Rendered { png: encode_png(&rgb, width, height)?, width, height, frames })
}

fn drawing(e: impl std::fmt::Display) -> String {
    format!("drawing failed: {e}")
}

/// An axis's (first, last) value.
type Range = (f64, f64);

/// The ranges a panel shows: given, or the finite data's with 5 % room above and below (a flat
/// series gets ±1, or ±10 % of its value).
fn ranges(panel: &Panel) -> Result<(Range, Range), String> {
    let finite = || panel.series.iter().flat_map(|s| &s.points).filter(|(x, y)| x.is_finite() && y.is_finite());
    let extent = |values: &mut dyn Iterator<Item = f64>| {
        values.fold(None, |r: Option<(f64, f64)>, v| Some(r.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v)))))
    };
    let (Some(x), Some(y)) = (extent(&mut finite().map(|p| p.0)), extent(&mut finite().map(|p| p.1))) else {
        return Err(format!("panel '{}' has no finite point to draw", panel.y.label));
    };
    let widen = |(lo, hi): (f64, f64), room: f64| {
        if hi > lo {
            (lo - room * (hi - lo), hi + room * (hi - lo))
        } else {
            let half = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
            (lo - half, hi + half)
        }
    };
    // Markers need room at the ends; a recorded signal fills the width.
    let markers = panel.series.iter().any(|s| s.style != Style::Line);
    let x_room = if markers { 0.05 } else { 0.0 };
    Ok((panel.x.range.unwrap_or_else(|| widen(x, x_room)), panel.y.range.unwrap_or_else(|| widen(y, 0.05))))
}

/// The polyline through `points` cut to the rectangle of the ranges: the pieces that lie inside
/// (each segment clipped by Liang–Barsky; a piece ends where the line leaves).
fn clip(points: &[(f64, f64)], (x0, x1): Range, (y0, y1): Range) -> Vec<Vec<(f64, f64)>> {
    let segment = |(ax, ay): (f64, f64), (bx, by): (f64, f64)| -> Option<((f64, f64), (f64, f64))> {
        let (dx, dy) = (bx - ax, by - ay);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (p, q) in [(-dx, ax - x0), (dx, x1 - ax), (-dy, ay - y0), (dy, y1 - ay)] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else if p < 0.0 {
                t0 = t0.max(q / p);
            } else {
                t1 = t1.min(q / p);
            }
        }
        (t0 <= t1).then_some(((ax + t0 * dx, ay + t0 * dy), (ax + t1 * dx, ay + t1 * dy)))
    };
    let inside = |(x, y): (f64, f64)| (x0..=x1).contains(&x) && (y0..=y1).contains(&y);
    let mut pieces: Vec<Vec<(f64, f64)>> = Vec::new();
    if let [only] = points
        && inside(*only)
    {
        pieces.push(vec![*only]);
    }
    let mut open = false;
    for w in points.windows(2) {
        match segment(w[0], w[1]) {
            Some((a, b)) => {
                if !open || a != w[0] {
                    pieces.push(vec![a]);
                }
                pieces.last_mut().expect("a piece").push(b);
                open = b == w[1];
            }
            None => open = false,
        }
    }
    pieces
}

/// A polyline split into lines that turn by a right angle at most, in the pixels `pixel` maps
/// the points to: plotters joins a wide line's segments with unlimited mitres, and the mitre of
/// a turn back (a PRBS, noise) reaches far beyond both ends. Each line after the first starts at
/// the corner the one before ends on; points on the pixel of the point before are dropped (no
/// direction to join).
fn without_reversals(points: &[(f64, f64)], pixel: impl Fn((f64, f64)) -> (i32, i32)) -> Vec<Vec<(f64, f64)>> {
    let Some(&first) = points.first() else { return Vec::new() };
    let mut lines = vec![vec![first]];
    let (mut at, mut heading) = (pixel(first), None::<(i64, i64)>);
    for &p in &points[1..] {
        let to = pixel(p);
        let step = (i64::from(to.0 - at.0), i64::from(to.1 - at.1));
        if step == (0, 0) {
            continue;
        }
        let line = lines.last_mut().expect("a line");
        if heading.is_some_and(|h| h.0 * step.0 + h.1 * step.1 < 0) {
            let corner = *line.last().expect("a point");
            lines.push(vec![corner]);
        }
        lines.last_mut().expect("a line").push(p);
        (at, heading) = (to, Some(step));
    }
    lines
}

/// A tick's number as short as it goes: 100, 36.5, 0.05 (six significant decimals at most).
fn tick_label(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

fn draw_panel(panel: &Panel, area: &DrawingArea<BitMapBackend<'_>, Shift>) -> Result<Frame, String> {
    let (x_range, y_range) = ranges(panel)?;
    let label_font = (font::FAMILY, 16).into_font();
    // The legend's rows sit above the plot; its entries wrap at the area's width.
    let legend = legend_layout(panel, area)?;
    let legend_rows = legend.iter().map(|e| e.row + 1).max().unwrap_or(1);
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .margin_top(LEGEND_HEIGHT * legend_rows as i32 + 4)
        .margin_right(24)
        .x_label_area_size(44)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
        .map_err(drawing)?;
    let tick = |v: &f64| tick_label(*v);
    let mut mesh = chart.configure_mesh();
    if panel.x.discrete {
        // One label per whole number in the range (a thermocouple, a model delay).
        mesh.x_labels((x_range.1.floor() - x_range.0.ceil()) as usize + 1);
    }
    mesh.x_desc(panel.x.description())
        .y_desc(panel.y.description())
        .axis_desc_style(label_font)
        .label_style((font::FAMILY, 13).into_font())
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .max_light_lines(2)
        .light_line_style(RGBColor(242, 242, 242))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(drawing)?;
    let grey = RGBColor(120, 120, 120);
    if panel.unit_circle {
        let circle = (0..=360).map(|i| {
            let w = (i as f64).to_radians();
            (w.cos(), w.sin())
        });
        chart.draw_series(LineSeries::new(circle, grey.stroke_width(1))).map_err(drawing)?;
    }
    for mark in &panel.marks {
        chart
            .draw_series(DashedLineSeries::new([(mark.x, y_range.0), (mark.x, y_range.1)], 6, 4, grey.into()))
            .map_err(drawing)?;
        let label = EmptyElement::at((mark.x, y_range.1))
            + Text::new(mark.label.clone(), (4, 2), (font::FAMILY, 13).into_font().color(&grey));
        chart.plotting_area().draw(&label).map_err(drawing)?;
    }
    let mut colors = Vec::new();
    for (k, series) in panel.series.iter().enumerate() {
        let [r, g, b] = PALETTE[k % PALETTE.len()];
        let color = RGBColor(r, g, b);
        colors.push([r, g, b]);
        // A non-finite point ends one line and the next finite one starts another.
        for run in series.points.split(|(x, y)| !(x.is_finite() && y.is_finite())).filter(|r| !r.is_empty()) {
            if matches!(series.style, Style::Line | Style::LineAndMarkers) {
                // Clipped to the ranges: plotters would pin what lies outside to the edges.
                for piece in clip(run, x_range, y_range) {
                    for line in without_reversals(&piece, |p| chart.backend_coord(&p)) {
                        chart.draw_series(LineSeries::new(line, color.stroke_width(STROKE))).map_err(drawing)?;
                    }
                }
            }
            if series.style != Style::Line {
                // Points outside the ranges given are not drawn (plotters would draw them over the axes).
                let inside = |&&(x, y): &&(f64, f64)| {
                    (x_range.0..=x_range.1).contains(&x) && (y_range.0..=y_range.1).contains(&y)
                };
                if series.style == Style::Crosses {
                    let crosses = run.iter().filter(inside).map(|&p| Cross::new(p, CROSS, color.stroke_width(STROKE)));
                    chart.draw_series(crosses).map_err(drawing)?;
                } else {
                    let markers = run.iter().filter(inside).map(|&p| Circle::new(p, MARKER, color.filled()));
                    chart.draw_series(markers).map_err(drawing)?;
                }
            }
        }
    }
    draw_legend(panel, area, &legend, chart.plotting_area().get_pixel_range().0.start)?;
    // The image's pixels (the coordinate spec maps into the whole backend, not the area).
    let (x0, y0) = chart.backend_coord(&(x_range.0, y_range.0));
    let (x1, y1) = chart.backend_coord(&(x_range.1, y_range.1));
    Ok(Frame { x_range, x_pixels: (x0, x1), y_range, y_pixels: (y0, y1), colors })
}

/// Where a series' legend entry goes: its row above the plot and its offset from the plot's left.
struct LegendEntry {
    row: usize,
    x: i32,
}

fn legend_font() -> TextStyle<'static> {
    TextStyle::from((font::FAMILY, 14).into_font()).pos(Pos::new(HPos::Left, VPos::Center))
}

/// The legend's entries in rows: a short line (or a marker) and the label, wrapped at the width.
fn legend_layout(panel: &Panel, area: &DrawingArea<BitMapBackend<'_>, Shift>) -> Result<Vec<LegendEntry>, String> {
    // The plot starts about a y-label area in; leave the same room on the right.
    let room = area.dim_in_pixel().0 as i32 - 2 * Y_LABEL_AREA;
    let (mut row, mut x) = (0, 0);
    let mut entries = Vec::new();
    for series in &panel.series {
        let (w, _) = area.estimate_text_size(&series.label, &legend_font()).map_err(drawing)?;
        let width = 30 + w as i32;
        if x > 0 && x + width > room {
            (row, x) = (row + 1, 0);
        }
        entries.push(LegendEntry { row, x });
        x += width + 24;
    }
    Ok(entries)
}

/// The rows above the plot: each series' line (or marker) in its colour and its label.
fn draw_legend(
    panel: &Panel,
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    entries: &[LegendEntry],
    left: i32,
) -> Result<(), String> {
    // The area's own pixels: `left` is the image's column where the plot starts.
    let left = left - area.get_base_pixel().0;
    for (k, (series, entry)) in panel.series.iter().zip(entries).enumerate() {
        let [r, g, b] = PALETTE[k % PALETTE.len()];
        let color = RGBColor(r, g, b);
        let (x, y) = (left + entry.x, 4 + LEGEND_HEIGHT / 2 + LEGEND_HEIGHT * entry.row as i32);
        if series.style == Style::Markers {
            area.draw(&Circle::new((x + 12, y), MARKER, color.filled())).map_err(drawing)?;
        } else if series.style == Style::Crosses {
            area.draw(&Cross::new((x + 12, y), CROSS, color.stroke_width(STROKE))).map_err(drawing)?;
        } else {
            area.draw(&PathElement::new([(x, y), (x + 24, y)], color.stroke_width(STROKE))).map_err(drawing)?;
        }
        area.draw(&Text::new(series.label.clone(), (x + 30, y), legend_font())).map_err(drawing)?;
    }
    Ok(())
}

/// 8-bit RGB PNG of the buffer.
fn encode_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| format!("PNG: {e}"))?;
    writer.write_image_data(rgb).map_err(|e| format!("PNG: {e}"))?;
    writer.finish().map_err(|e| format!("PNG: {e}"))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chart::{Axis, Mark, Series};

    #[test]
    fn panels_side_by_side_with_markers_and_the_unit_circle() {
        // A z-plane beside a line: two columns of one row; the markers where the frame says.
        let zeros: Vec<(f64, f64)> =
            (0..12).map(|k| (0.8 * (k as f64 * 0.5).cos(), 0.8 * (k as f64 * 0.5).sin())).collect();
        let mut plane = Panel::new(
            Axis { range: Some((-1.2, 1.2)), ..Axis::new("Re z", "") },
            Axis { range: Some((-1.2, 1.2)), ..Axis::new("Im z", "") },
            vec![Series { label: "zeros".into(), points: zeros.clone(), style: Style::Markers }],
        );
        plane.unit_circle = true;
        let line = Panel::new(
            Axis::new("λ", ""),
            Axis::new("largest |z|", ""),
            vec![Series { label: "max".into(), points: vec![(0.0, 2.0), (1.0, 0.5)], style: Style::Line }],
        );
        let chart =
            Chart { title: "grid".into(), width: 1000, panel_height: 500, columns: 2, panels: vec![plane, line] };
        let drawn = render(&chart).unwrap();
        assert_eq!((drawn.width, drawn.height), (1000, TITLE_HEIGHT + 500));
        let (w, _, rgb) = decode(&drawn.png);
        let (left, right) = (&drawn.frames[0], &drawn.frames[1]);
        assert!(left.x_pixels.1 < right.x_pixels.0, "side by side: {left:?} {right:?}");
        assert_eq!(left.y_pixels, right.y_pixels, "one row");
        assert_eq!(left.x_range, (-1.2, 1.2), "the range given");
        assert_eq!(found(&rgb, w, left, &zeros, PALETTE[0]), 1.0);
        // The unit circle is grey, at radius 1: its pixel at (1, 0) is not white.
        let (px, py) = left.pixel(1.0, 0.0);
        let i = 3 * (py.round() as usize * w as usize + px.round() as usize);
        assert_ne!(rgb[i..i + 3], [255, 255, 255]);
    }

    fn decode(png_bytes: &[u8]) -> (u32, u32, Vec<u8>) {
        let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        (info.width, info.height, buf[..info.buffer_size()].to_vec())
    }

    /// Share of the points with a pixel of `color` within 2 px of where the frame puts them.
    fn found(rgb: &[u8], width: u32, frame: &Frame, points: &[(f64, f64)], color: [u8; 3]) -> f64 {
        let hit = |&(x, y): &(f64, f64)| {
            let (px, py) = frame.pixel(x, y);
            (-2..=2).any(|dx| {
                (-2..=2).any(|dy| {
                    let (c, r) = (px.round() as i64 + dx, py.round() as i64 + dy);
                    let i = 3 * (r as usize * width as usize + c as usize);
                    rgb[i..i + 3] == color
                })
            })
        };
        points.iter().filter(|p| hit(p)).count() as f64 / points.len() as f64
    }

    #[test]
    fn a_drawn_series_lies_where_the_frame_says_and_nowhere_else() {
        let sine: Vec<(f64, f64)> = (0..200).map(|k| (k as f64, 35.0 + (k as f64 / 15.0).sin())).collect();
        let chart = Chart {
            title: "test".into(),
            width: 800,
            panel_height: 300,
            columns: 1,
            panels: vec![
                Panel {
                    x: Axis::new("time", "samples"),
                    y: Axis::new("temperature", "degC"),
                    series: vec![Series { label: "y".into(), points: sine.clone(), style: Style::Line }],
                    marks: vec![Mark { x: 100.0, label: "switch".into() }],
                    unit_circle: false,
                },
                Panel {
                    x: Axis::new("thermocouple", ""),
                    y: Axis::new("IAE", "degC·samples"),
                    series: vec![Series {
                        label: "kf = 0".into(),
                        points: vec![(1.0, 36.0), (2.0, 66.0), (3.0, 117.0)],
                        style: Style::LineAndMarkers,
                    }],
                    marks: vec![],
                    unit_circle: false,
                },
            ],
        };
        let drawn = render(&chart).unwrap();
        let (w, h, rgb) = decode(&drawn.png);
        assert_eq!((w, h), (800, TITLE_HEIGHT + 600));
        assert_eq!((drawn.width, drawn.height), (w, h));
        let (top, bottom) = (&drawn.frames[0], &drawn.frames[1]);
        // The frame's ends: the data's x range, y with 5 % room; the lower panel below the upper.
        assert_eq!(top.x_range, (0.0, 199.0));
        assert!(top.y_range.0 < 34.0 && top.y_range.1 > 36.0);
        assert!(top.y_pixels.0 > top.y_pixels.1 && bottom.y_pixels.1 > top.y_pixels.0);
        assert_eq!(top.colors, [PALETTE[0]]);
        assert_eq!(found(&rgb, w, top, &sine, PALETTE[0]), 1.0);
        assert_eq!(found(&rgb, w, bottom, &chart.panels[1].series[0].points, PALETTE[0]), 1.0);
        // The check tells: the same series a quarter of its swing higher is not there.
        let shifted: Vec<(f64, f64)> = sine.iter().map(|&(x, y)| (x, y + 0.5)).collect();
        assert!(found(&rgb, w, top, &shifted, PALETTE[0]) < 0.2);
    }

    #[test]
    fn a_dense_square_wave_is_drawn_within_its_values() {
        // A PRBS of ±1, 2000 samples on 800 px: plotters joins a wide polyline's segments with
        // mitres, and a reversal's mitre reaches far beyond both values (Fig. 4.2's input).
        let mut register = 0b1_0110_0101u32;
        let prbs: Vec<(f64, f64)> = (0..2000)
            .map(|k| {
                let bit = ((register >> 8) ^ (register >> 4)) & 1;
                register = ((register << 1) | bit) & 0x1ff;
                (k as f64, if bit == 1 { 1.0 } else { -1.0 })
            })
            .collect();
        let series = vec![Series { label: "u".into(), points: prbs.clone(), style: Style::Line }];
        let y = Axis { range: Some((-3.0, 3.0)), ..Axis::new("u", "") };
        let chart = Chart::stacked("prbs", 800, 300, vec![Panel::new(Axis::new("t", "samples"), y, series)]);
        let drawn = render(&chart).unwrap();
        let (w, _, rgb) = decode(&drawn.png);
        let frame = &drawn.frames[0];
        let (_, top) = frame.pixel(0.0, 1.0);
        let (_, bottom) = frame.pixel(0.0, -1.0);
        // The plot's rows (the legend's sample line, above it, has the series' colour too).
        let rows = frame.y_pixels.1 as usize..=frame.y_pixels.0 as usize;
        let beyond = rows
            .filter(|&r| (r as f64) < top - 2.0 || (r as f64) > bottom + 2.0)
            .flat_map(|r| (0..w as usize).map(move |c| 3 * (r * w as usize + c)))
            .filter(|&i| rgb[i..i + 3] == PALETTE[0])
            .count();
        assert_eq!(beyond, 0, "pixels of the series more than 2 px beyond ±1 (rows {top:.0} to {bottom:.0})");
        assert_eq!(found(&rgb, w, frame, &prbs, PALETTE[0]), 1.0);
    }

    #[test]
    fn a_line_is_split_where_it_turns_back() {
        // Pixels are the points ×10: up, right (a right angle: kept), a point on the same pixel
        // (dropped), down (a right angle), up (back: split at the corner), right (kept).
        let pixel = |(x, y): (f64, f64)| ((10.0 * x) as i32, (10.0 * y) as i32);
        let points = [(0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 1.01), (1.0, 0.0), (1.0, 1.0), (2.0, 1.0)];
        let lines = without_reversals(&points, pixel);
        assert_eq!(
            lines,
            [vec![(0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 0.0)], vec![(1.0, 0.0), (1.0, 1.0), (2.0, 1.0)]]
        );
        // A reversal in one line: up then straight down.
        let spike = without_reversals(&[(0.0, 0.0), (0.0, 1.0), (0.0, 0.0)], pixel);
        assert_eq!(spike, [vec![(0.0, 0.0), (0.0, 1.0)], vec![(0.0, 1.0), (0.0, 0.0)]]);
        assert_eq!(without_reversals(&[(3.0, 3.0)], pixel), [vec![(3.0, 3.0)]]);
    }

    #[test]
    fn lines_are_cut_at_the_ranges() {
        // Inside, out above and back: two pieces, each ending on the edge y = 1.
        let line = [(0.0, 0.0), (1.0, 0.5), (2.0, 2.0), (3.0, 0.5)];
        let pieces = clip(&line, (0.0, 3.0), (0.0, 1.0));
        assert_eq!(pieces.len(), 2, "{pieces:?}");
        assert_eq!(pieces[0][..2], [(0.0, 0.0), (1.0, 0.5)]);
        assert!((pieces[0][2].0 - 4.0 / 3.0).abs() < 1e-12 && pieces[0][2].1 == 1.0);
        assert!((pieces[1][0].0 - 8.0 / 3.0).abs() < 1e-12 && pieces[1][1] == (3.0, 0.5));
        // All inside: the line itself; all outside: nothing.
        assert_eq!(clip(&line, (0.0, 3.0), (0.0, 2.0)), [line.to_vec()]);
        assert!(clip(&[(0.0, 5.0), (1.0, 6.0)], (0.0, 1.0), (0.0, 1.0)).is_empty());
    }

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick_label(100.0), "100");
        assert_eq!(tick_label(36.5), "36.5");
        assert_eq!(tick_label(0.1 + 0.2), "0.3");
        assert_eq!(tick_label(-0.0), "0");
    }

    #[test]
    fn a_panel_with_nothing_finite_is_refused() {
        let series = vec![Series { label: "y".into(), points: vec![(0.0, f64::NAN)], style: Style::Line }];
        let chart =
            Chart::stacked("empty", 400, 200, vec![Panel::new(Axis::new("t", "s"), Axis::new("y", ""), series)]);
        assert!(render(&chart).unwrap_err().contains("no finite point"));
    }
}
