//! `multicon locus`: the zeros of RAC's augmented process as Q = λΔ/Qd grows (thesis section 3.4,
//! Figs. 3.3 and 3.10), the smallest λ beyond which they are all stable, and a drawing of the
//! locus. The mathematics is `multicon_control::augmented::ZeroLocus`; this module reports it.

use multicon_control::Complex;
use multicon_control::augmented::{Crossing, LocusPoint, ZeroLocus};
use std::path::Path;

/// What to analyse: the process `A y = B U(t−1−d)`, the RAC's model delay, P and Qd.
#[derive(Debug, Clone)]
pub struct LocusSpec {
    pub b: Vec<f64>,
    pub a: Vec<f64>,
    /// Process delay beyond the hold.
    pub delay: usize,
    /// The RAC's `delay` parameter (beyond the hold).
    pub model_delay: usize,
    pub p_num: Vec<f64>,
    pub p_den: Vec<f64>,
    pub q_den: Vec<f64>,
    pub lambda: Vec<f64>,
}

pub struct LocusReport {
    pub spec: LocusSpec,
    pub locus: ZeroLocus,
    pub points: Vec<LocusPoint>,
    pub crossings: Vec<Crossing>,
    pub threshold: Option<f64>,
}

/// `start:stop:step` (inclusive of `stop` when the steps land on it).
pub fn parse_grid(text: &str) -> Result<Vec<f64>, String> {
    let parts: Vec<&str> = text.split(':').collect();
    let [start, stop, step] = parts[..] else {
        return Err(format!("'{text}': give the range of λ as start:stop:step, e.g. 0:6:0.01"));
    };
    let num = |s: &str| s.trim().parse::<f64>().map_err(|_| format!("'{s}' in '{text}' is not a number"));
    let (start, stop, step) = (num(start)?, num(stop)?, num(step)?);
    if !(start.is_finite() && stop.is_finite() && step.is_finite() && step > 0.0 && stop > start) {
        return Err(format!("'{text}': need start < stop and step > 0"));
    }
    let n = ((stop - start) / step + 1e-9).floor() as usize;
    if n > 1_000_000 {
        return Err(format!("'{text}' is {n} points; at most 10^6"));
    }
    let mut grid: Vec<f64> = (0..=n).map(|i| start + i as f64 * step).collect();
    // The last point is `stop` when the steps land on it (rounding aside).
    if let Some(last) = grid.last_mut()
        && (*last - stop).abs() <= 1e-6 * step
    {
        *last = stop;
    }
    Ok(grid)
}

/// Compute the locus over the grid, its crossings and its threshold.
pub fn analyse(spec: LocusSpec) -> Result<LocusReport, String> {
    let k = spec.model_delay + 1;
    let locus = ZeroLocus::new(&spec.a, &spec.b, spec.delay, k, (&spec.p_num, &spec.p_den), &spec.q_den)
        .map_err(|e| e.to_string())?;
    let points = spec.lambda.iter().map(|&l| locus.at(l)).collect::<Result<Vec<_>, _>>().map_err(|e| e.to_string())?;
    let crossings = locus.crossings(&spec.lambda).map_err(|e| e.to_string())?;
    let threshold = locus.threshold(&spec.lambda).map_err(|e| e.to_string())?;
    Ok(LocusReport { spec, locus, points, crossings, threshold })
}

fn complex(z: &Complex<f64>) -> String {
    if z.im == 0.0 { format!("{:.6}", z.re) } else { format!("{:.6}{:+.6}j", z.re, z.im) }
}

fn zeros_line(p: &LocusPoint) -> String {
    match &p.zeros {
        None => "a zero at infinity (B'(0) = 0: g0 = 0)".into(),
        Some(z) if z.is_empty() => "none".into(),
        Some(z) => z.iter().map(complex).collect::<Vec<_>>().join(", "),
    }
}

impl LocusReport {
    /// The text `multicon locus` prints; `table` adds every grid point.
    pub fn text(&self, table: bool) -> String {
        let s = &self.spec;
        let e = 1 + s.delay - (s.model_delay + 1);
        let grid = &s.lambda;
        let mut out = format!(
            "augmented numerator B'(λ) = Pn Qd z^-{e} B + λ Pd Δ A  (Q = λΔ/Qd; process delay {} + hold, model delay {} + hold)\n",
            s.delay, s.model_delay
        );
        out += &format!("  Pn Qd z^-e B = {:?}\n  Pd Δ A       = {:?}\n", self.locus.base, self.locus.slope);
        out += &format!("λ from {} to {} ({} points)\n", grid[0], grid[grid.len() - 1], grid.len());
        if self.crossings.is_empty() {
            out += "no zero crosses the unit circle on this range\n";
        }
        for c in &self.crossings {
            let how = if c.becomes_stable { "all zeros stable above" } else { "a zero leaves the unit circle above" };
            out += &format!("crossing at λ = {:.12} ({how})\n", c.lambda);
        }
        match self.threshold {
            Some(t) if t == grid[0] => out += &format!("all zeros stable over the whole range (from λ = {t})\n"),
            Some(t) => {
                out += &format!("threshold: all zeros stable for λ > {t:.12} (to λ = {})\n", grid[grid.len() - 1])
            }
            None => out += &format!("no threshold on this range: a zero is unstable at λ = {}\n", grid[grid.len() - 1]),
        }
        if let Some(t) = self.threshold
            && let Ok(p) = self.locus.at(t)
        {
            out += &format!("zeros at the threshold: {}\n", zeros_line(&p));
        }
        if let Some(last) = self.points.last() {
            out += &format!(
                "zeros at λ = {}: {}  (largest modulus {:.6})\n",
                last.lambda,
                zeros_line(last),
                last.max_modulus
            );
        }
        if table {
            out += &format!("{:>12} {:>14}  zeros\n", "lambda", "max |z|");
            for p in &self.points {
                out += &format!("{:>12.6} {:>14.6}  {}\n", p.lambda, p.max_modulus, zeros_line(p));
            }
        }
        out
    }

    /// Draw the locus in the z-plane (each zero coloured by λ, the unit circle, the zeros at the
    /// threshold) beside the largest modulus against λ, as a PNG. `font` is a TrueType file
    /// (DejaVu Sans by default).
    pub fn draw_png(&self, path: &Path, font: &Path) -> Result<(), String> {
        register_font(font)?;
        draw(self, path).map_err(|e| format!("{}: {e}", path.display()))
    }
}

/// The one font the drawing uses, registered once for the process (plotters keeps it for good).
fn register_font(font: &Path) -> Result<(), String> {
    use plotters::style::{FontStyle, register_font};
    let bytes = std::fs::read(font).map_err(|e| {
        format!(
            "{}: cannot read the font for the PNG ({e}); give another TrueType file with --font \
             (Debian: apt-get install fonts-dejavu-core)",
            font.display()
        )
    })?;
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| format!("{}: not a usable font", font.display()))
}

/// Where the locus's largest modulus is clipped in the drawing (far zeros would flatten the rest).
const CLIP: f64 = 3.0;

fn draw(report: &LocusReport, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (1200, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(600);
    let grid = &report.spec.lambda;
    let (l0, l1) = (grid[0], grid[grid.len() - 1]);
    let colour = |l: f64| HSLColor(0.7 * (1.0 - (l - l0) / (l1 - l0).max(f64::MIN_POSITIVE)), 0.9, 0.45);

    let finite = report.points.iter().flat_map(|p| p.zeros.iter().flatten()).map(|z| z.norm());
    let r = finite.fold(1.2f64, f64::max).min(CLIP) * 1.05;
    let mut plane = ChartBuilder::on(&left)
        .caption(format!("zeros of B'(λ), λ = {l0} (blue) to {l1} (red)"), ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(32)
        .y_label_area_size(44)
        .build_cartesian_2d(-r..r, -r..r)?;
    plane.configure_mesh().x_desc("Re z").y_desc("Im z").draw()?;
    let circle = (0..=360).map(|i| {
        let w = (i as f64).to_radians();
        (w.cos(), w.sin())
    });
    plane.draw_series(LineSeries::new(circle, BLACK.stroke_width(1)))?;
    for p in &report.points {
        let c = colour(p.lambda);
        let zs = p.zeros.iter().flatten().filter(|z| z.norm() <= r);
        plane.draw_series(zs.map(|z| Circle::new((z.re, z.im), 2, c.filled())))?;
    }
    if let Some(t) = report.threshold
        && let Ok(p) = report.locus.at(t)
    {
        let zs = p.zeros.iter().flatten().filter(|z| z.norm() <= r);
        plane
            .draw_series(zs.map(|z| Cross::new((z.re, z.im), 6, BLACK.stroke_width(2))))?
            .label(format!("zeros at the threshold λ = {t:.4}"))
            .legend(|(x, y)| Cross::new((x, y), 5, BLACK.stroke_width(2)));
        plane
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }

    let top = report.points.iter().map(|p| p.max_modulus.min(CLIP)).fold(1.2f64, f64::max) * 1.05;
    let mut modulus = ChartBuilder::on(&right)
        .caption("largest |zero| against λ", ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(32)
        .y_label_area_size(44)
        .build_cartesian_2d(l0..l1, 0.0..top)?;
    modulus.configure_mesh().x_desc("λ").y_desc("max |z| (clipped at 3)").draw()?;
    modulus.draw_series(LineSeries::new([(l0, 1.0), (l1, 1.0)], BLACK.stroke_width(1)))?;
    modulus.draw_series(LineSeries::new(
        report.points.iter().map(|p| (p.lambda, p.max_modulus.min(CLIP))),
        BLUE.stroke_width(2),
    ))?;
    if let Some(t) = report.threshold {
        modulus
            .draw_series(LineSeries::new([(t, 0.0), (t, top)], RED.stroke_width(1)))?
            .label(format!("threshold λ = {t:.6}"))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED));
        modulus.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_parse_and_bad_ones_say_why() {
        assert_eq!(parse_grid("0:1:0.25").unwrap(), [0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(parse_grid("1:6:1").unwrap().len(), 6);
        for bad in ["0:1", "1:0:0.1", "0:1:0", "a:1:0.1", "0:1e9:1e-3"] {
            assert!(parse_grid(bad).is_err(), "{bad}");
        }
    }
}
