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

/// Draw `chart` and encode it as PNG. Fails without a font (see [`font::ensure`]), with a chart
/// that has no panel or a panel with nothing finite to draw.
pub fn render(chart: &Chart) -> Result<Rendered, String> {
    font::ensure()?;
    if chart.panels.is_empty() {
        return Err(format!("chart '{}' has no panel", chart.title));
    }
    let (width, height) = (chart.width, TITLE_HEIGHT + chart.panel_height * chart.panels.len() as u32);
    let mut rgb = vec![255u8; width as usize * height as usize * 3];
    let mut frames = Vec::new();
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        let (title, rest) = root.split_vertically(TITLE_HEIGHT);
        let style = TextStyle::from((font::FAMILY, 22).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
        title.draw_text(&chart.title, &style, (width as i32 / 2, TITLE_HEIGHT as i32 / 2)).map_err(drawing)?;
        for (panel, area) in chart.panels.iter().zip(rest.split_evenly((chart.panels.len(), 1))) {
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
    let markers = panel.series.iter().any(|s| s.style == Style::LineAndMarkers);
    let x_room = if markers { 0.05 } else { 0.0 };
    Ok((panel.x.range.unwrap_or_else(|| widen(x, x_room)), panel.y.range.unwrap_or_else(|| widen(y, 0.05))))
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
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .margin_top(LEGEND_HEIGHT + 4)
        .margin_right(24)
        .x_label_area_size(44)
        .y_label_area_size(76)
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
            chart.draw_series(LineSeries::new(run.iter().copied(), color.stroke_width(STROKE))).map_err(drawing)?;
            if series.style == Style::LineAndMarkers {
                chart.draw_series(run.iter().map(|&p| Circle::new(p, 4, color.filled()))).map_err(drawing)?;
            }
        }
    }
    draw_legend(panel, area, chart.plotting_area().get_pixel_range().0.start)?;
    // The image's pixels (the coordinate spec maps into the whole backend, not the area).
    let (x0, y0) = chart.backend_coord(&(x_range.0, y_range.0));
    let (x1, y1) = chart.backend_coord(&(x_range.1, y_range.1));
    Ok(Frame { x_range, x_pixels: (x0, x1), y_range, y_pixels: (y0, y1), colors })
}

/// A row above the plot: a short line in each series' colour and its label.
fn draw_legend(panel: &Panel, area: &DrawingArea<BitMapBackend<'_>, Shift>, left: i32) -> Result<(), String> {
    // The area's own pixels: `left` is the image's column where the plot starts.
    let font = TextStyle::from((font::FAMILY, 14).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    let (mut x, y) = (left - area.get_base_pixel().0, 4 + LEGEND_HEIGHT / 2);
    for (k, series) in panel.series.iter().enumerate() {
        let [r, g, b] = PALETTE[k % PALETTE.len()];
        let color = RGBColor(r, g, b);
        area.draw(&PathElement::new([(x, y), (x + 24, y)], color.stroke_width(STROKE))).map_err(drawing)?;
        area.draw(&Text::new(series.label.clone(), (x + 30, y), font.clone())).map_err(drawing)?;
        let (w, _) = area.estimate_text_size(&series.label, &font).map_err(drawing)?;
        x += 30 + w as i32 + 24;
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
            panels: vec![
                Panel {
                    x: Axis::new("time", "samples"),
                    y: Axis::new("temperature", "degC"),
                    series: vec![Series { label: "y".into(), points: sine.clone(), style: Style::Line }],
                    marks: vec![Mark { x: 100.0, label: "switch".into() }],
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
    fn tick_labels_are_short() {
        assert_eq!(tick_label(100.0), "100");
        assert_eq!(tick_label(36.5), "36.5");
        assert_eq!(tick_label(0.1 + 0.2), "0.3");
        assert_eq!(tick_label(-0.0), "0");
    }

    #[test]
    fn a_panel_with_nothing_finite_is_refused() {
        let chart = Chart {
            title: "empty".into(),
            width: 400,
            panel_height: 200,
            panels: vec![Panel {
                x: Axis::new("t", "s"),
                y: Axis::new("y", ""),
                series: vec![Series { label: "y".into(), points: vec![(0.0, f64::NAN)], style: Style::Line }],
                marks: vec![],
            }],
        };
        assert!(render(&chart).unwrap_err().contains("no finite point"));
    }
}
