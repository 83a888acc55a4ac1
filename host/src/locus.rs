//! `multicon locus`: the zeros of RAC's augmented process as Q = λΔ/Qd grows (thesis section 3.4,
//! Figs. 3.3 and 3.10), the smallest λ beyond which they are all stable, and a drawing of the
//! locus. The mathematics is `multicon_control::augmented::ZeroLocus`; this module reports it,
//! and draws it with [`crate::chart`].

use crate::chart::{Axis, Chart, Mark, Panel, Series, Style};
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

    /// The locus as a chart: the zeros in the z-plane (coloured by bands of λ, the unit circle,
    /// the zeros at the threshold on top) beside the largest modulus against λ, the threshold
    /// marked. What `multicon locus --png` draws and `multicon reproduce` shows.
    pub fn chart(&self, title: &str) -> Chart {
        let grid = &self.spec.lambda;
        let (l0, l1) = (grid[0], grid[grid.len() - 1]);
        let finite = self.points.iter().flat_map(|p| p.zeros.iter().flatten()).map(|z| z.norm());
        let r = finite.fold(1.2f64, f64::max).min(CLIP) * 1.05;
        let inside = |z: &&Complex<f64>| z.norm() <= r;
        let mut zeros: Vec<Series> = bands(l0, l1)
            .into_iter()
            .map(|(lo, hi, last)| Series {
                label: format!("λ {}–{}", short(lo), short(hi)),
                points: self
                    .points
                    .iter()
                    .filter(|p| p.lambda >= lo && (p.lambda < hi || last))
                    .flat_map(|p| p.zeros.iter().flatten().filter(inside).map(|z| (z.re, z.im)))
                    .collect(),
                style: Style::Markers,
            })
            .filter(|s| !s.points.is_empty())
            .collect();
        if let Some(t) = self.threshold
            && let Ok(p) = self.locus.at(t)
        {
            zeros.push(Series {
                label: format!("zeros at the threshold λ = {}", short(t)),
                points: p.zeros.iter().flatten().filter(inside).map(|z| (z.re, z.im)).collect(),
                style: Style::Crosses,
            });
        }
        let square = |label: &str| Axis { range: Some((-r, r)), ..Axis::new(label, "") };
        let mut plane = Panel::new(square("Re z"), square("Im z"), zeros);
        plane.unit_circle = true;
        let largest: Vec<(f64, f64)> = self.points.iter().map(|p| (p.lambda, p.max_modulus.min(CLIP))).collect();
        let top = largest.iter().map(|p| p.1).fold(1.2f64, f64::max) * 1.05;
        let mut modulus = Panel::new(
            Axis::new("λ", ""),
            Axis { range: Some((0.0, top)), ..Axis::new(format!("largest |zero| (at most {CLIP})"), "") },
            vec![
                Series { label: "largest |zero|".into(), points: largest, style: Style::Line },
                Series { label: "|z| = 1".into(), points: vec![(l0, 1.0), (l1, 1.0)], style: Style::Line },
            ],
        );
        if let Some(t) = self.threshold {
            modulus.marks.push(Mark { x: t, label: format!("threshold λ = {}", short(t)) });
        }
        Chart { title: title.into(), width: 1200, panel_height: 564, columns: 2, panels: vec![plane, modulus] }
    }

    /// Draw [`LocusReport::chart`] into a PNG file (the font: [`crate::chart::font`]).
    pub fn draw_png(&self, path: &Path) -> Result<(), String> {
        let (g0, g1) = (self.spec.lambda[0], self.spec.lambda[self.spec.lambda.len() - 1]);
        let title = format!("zeros of B′(λ) = Pn Qd B z^(−e) + λ Pd Δ A, λ from {g0} to {g1}");
        let rendered = crate::chart::render(&self.chart(&title))?;
        std::fs::write(path, rendered.png).map_err(|e| format!("{}: {e}", path.display()))
    }
}

/// Where the locus's largest modulus is clipped in the drawing (far zeros would flatten the rest).
const CLIP: f64 = 3.0;

/// Up to five bands of λ of round width covering `l0..=l1`: (from, to, whether the last).
fn bands(l0: f64, l1: f64) -> Vec<(f64, f64, bool)> {
    let raw = (l1 - l0) / 5.0;
    if raw.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return vec![(l0, l1, true)];
    }
    let magnitude = 10f64.powf(raw.log10().floor());
    let width = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * magnitude).find(|w| *w >= raw).unwrap_or(raw);
    let mut out = Vec::new();
    let mut lo = l0;
    while lo < l1 {
        let hi = ((lo / width).floor() + 1.0) * width;
        out.push((lo, hi.min(l1), hi >= l1));
        lo = hi;
    }
    out
}

/// A number as short as it reads: 4.386, 0.1765, 12.12 (four significant digits).
fn short(v: f64) -> String {
    let digits = (3 - v.abs().max(1e-12).log10().floor() as i32).clamp(0, 6) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_of_lambda_are_round_and_cover_the_grid() {
        assert_eq!(
            bands(1.0, 6.0),
            [(1.0, 2.0, false), (2.0, 3.0, false), (3.0, 4.0, false), (4.0, 5.0, false), (5.0, 6.0, true)]
        );
        assert_eq!(bands(0.0, 6.0), [(0.0, 2.0, false), (2.0, 4.0, false), (4.0, 6.0, true)]);
        assert_eq!(bands(0.01, 20.0).first(), Some(&(0.01, 5.0, false)));
        assert_eq!(bands(2.0, 2.0), [(2.0, 2.0, true)]);
        assert_eq!(
            (short(4.385795), short(0.1764706), short(12.11887), short(5.0)),
            ("4.386".into(), "0.1765".into(), "12.12".into(), "5".into())
        );
    }

    #[test]
    fn grids_parse_and_bad_ones_say_why() {
        assert_eq!(parse_grid("0:1:0.25").unwrap(), [0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(parse_grid("1:6:1").unwrap().len(), 6);
        for bad in ["0:1", "1:0:0.1", "0:1:0", "a:1:0.1", "0:1e9:1e-3"] {
            assert!(parse_grid(bad).is_err(), "{bad}");
        }
    }
}
