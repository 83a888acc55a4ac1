//! Drawings for Rerun's 2D views, which have no Bode or z-plane plot: a curve in plot
//! coordinates with its own grid and tick labels.
//!
//! Rerun's 2D view has y pointing down, so plot rows grow downwards: a higher magnitude or
//! phase has a smaller y. The z-plane is drawn with `y = -Im z`, so +j is at the top; pole and
//! zero sets of real transfer functions are symmetric about the real axis anyway.

use multicon_control::{Complex, FreqPoint};

/// Size of a Bode plot's frame, in scene units.
pub const WIDTH: f64 = 600.0;
pub const HEIGHT: f64 = 260.0;

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Drawing {
    /// The curve(s), each a polyline.
    pub curves: Vec<Vec<[f32; 2]>>,
    /// Frame and grid lines.
    pub grid: Vec<Vec<[f32; 2]>>,
    /// Tick labels and axis titles, at their anchor points.
    pub labels: Vec<([f32; 2], String)>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PoleZeroDrawing {
    /// Display positions (x = Re, y = -Im).
    pub poles: Vec<[f32; 2]>,
    pub zeros: Vec<[f32; 2]>,
    /// Unit circle, axes and labels.
    pub frame: Drawing,
}

/// Magnitude in dB against log frequency.
pub fn magnitude(response: &[FreqPoint]) -> Drawing {
    bode(response, |p| p.mag_db, &[1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0], "|G| [dB]")
}

/// Phase in degrees against log frequency.
pub fn phase(response: &[FreqPoint]) -> Drawing {
    bode(response, |p| p.phase_deg, &[15.0, 30.0, 45.0, 90.0, 180.0, 360.0, 720.0, 1800.0, 3600.0], "phase [deg]")
}

fn bode(response: &[FreqPoint], value: impl Fn(&FreqPoint) -> f64, steps: &[f64], title: &str) -> Drawing {
    let finite: Vec<(f64, f64)> =
        response.iter().map(|p| (p.omega.log10(), value(p))).filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
    let (Some(first), Some(last)) = (finite.first(), finite.last()) else {
        return Drawing::default();
    };
    let (x0, x1) = (first.0, last.0.max(first.0 + 1e-9));
    let (lo, hi) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &(_, y)| (lo.min(y), hi.max(y)));
    let (y_lo, y_hi, step) = nice_range(lo, hi, steps);
    let px = |x: f64| WIDTH * (x - x0) / (x1 - x0);
    let py = |y: f64| HEIGHT * (y_hi - y) / (y_hi - y_lo);
    let point = |x: f64, y: f64| [px(x) as f32, py(y) as f32];

    let mut d = Drawing::default();
    // A break in the curve where a value is not finite (e.g. a zero on the unit circle).
    let mut strip = Vec::new();
    for p in response {
        let (x, y) = (p.omega.log10(), value(p));
        if x.is_finite() && y.is_finite() {
            strip.push(point(x, y));
        } else if !strip.is_empty() {
            d.curves.push(std::mem::take(&mut strip));
        }
    }
    if !strip.is_empty() {
        d.curves.push(strip);
    }
    let rows = ((y_hi - y_lo) / step).round() as i64;
    for i in 0..=rows {
        let y = y_lo + i as f64 * step;
        d.grid.push(vec![point(x0, y), point(x1, y)]);
        d.labels.push(([(px(x0) - 40.0) as f32, py(y) as f32], format_number(y)));
    }
    for decade in (x0.ceil() as i64)..=(x1.floor() as i64) {
        let x = decade as f64;
        d.grid.push(vec![point(x, y_lo), point(x, y_hi)]);
        d.labels.push(([px(x) as f32, (py(y_lo) + 14.0) as f32], format_number(10f64.powi(decade as i32))));
    }
    // The frame's sides where no decade line falls.
    d.grid.push(vec![point(x0, y_lo), point(x0, y_hi)]);
    d.grid.push(vec![point(x1, y_lo), point(x1, y_hi)]);
    d.labels.push(([(WIDTH / 2.0) as f32, (HEIGHT + 34.0) as f32], "ω [rad/s]".into()));
    d.labels.push(([-40.0, -45.0], title.into()));
    d
}

/// `lo..hi` widened to multiples of the first step that gives at most 8 intervals.
fn nice_range(lo: f64, hi: f64, steps: &[f64]) -> (f64, f64, f64) {
    let span = (hi - lo).max(1e-9);
    let step = steps.iter().copied().find(|s| span / s <= 8.0).unwrap_or_else(|| {
        let last = *steps.last().expect("steps");
        last * (span / last / 8.0).ceil()
    });
    let mut y_lo = (lo / step).floor() * step;
    let mut y_hi = (hi / step).ceil() * step;
    if y_hi - y_lo < step {
        y_lo -= step;
        y_hi += step;
    }
    (y_lo, y_hi, step)
}

/// A tick label: no trailing zeros, no exponent for the usual decades.
fn format_number(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-4..1e6).contains(&a) {
        let s = format!("{v:.6}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:e}")
    }
}

/// Poles and zeros in the z-plane with the unit circle and the axes, sized to show them all.
pub fn pole_zero(poles: &[Complex<f64>], zeros: &[Complex<f64>]) -> PoleZeroDrawing {
    let at = |z: &Complex<f64>| [z.re as f32, -z.im as f32];
    let reach = poles.iter().chain(zeros).map(|z| z.norm()).filter(|r| r.is_finite()).fold(1.0, f64::max) * 1.15;
    let mut frame = Drawing::default();
    let circle = (0..=128)
        .map(|i| {
            let a = i as f64 / 128.0 * std::f64::consts::TAU;
            [a.cos() as f32, a.sin() as f32]
        })
        .collect();
    frame.grid.push(circle);
    let r = reach as f32;
    frame.grid.push(vec![[-r, 0.0], [r, 0.0]]);
    frame.grid.push(vec![[0.0, -r], [0.0, r]]);
    // Just off the axes, so that marks on them stay visible.
    let off = 0.08 * r;
    frame.labels.push(([r, -off], "Re".into()));
    frame.labels.push(([off, -r], "+j".into()));
    frame.labels.push(([1.0, off], "1".into()));
    frame.labels.push(([-1.0, off], "-1".into()));
    PoleZeroDrawing {
        poles: poles.iter().filter(|z| z.re.is_finite() && z.im.is_finite()).map(at).collect(),
        zeros: zeros.iter().filter(|z| z.re.is_finite() && z.im.is_finite()).map(at).collect(),
        frame,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use multicon_control::{DiscreteTf, log_frequency_grid};

    fn response() -> Vec<FreqPoint> {
        let g = DiscreteTf::new(&[0.2], &[1.0, -0.8], 0, 1.0).unwrap();
        g.freq_response(&log_frequency_grid(1.0, 100, 3.0).unwrap())
    }

    #[test]
    fn the_curve_spans_the_frame_and_falls_with_frequency() {
        let d = magnitude(&response());
        assert_eq!(d.curves.len(), 1);
        let c = &d.curves[0];
        assert_eq!(c.len(), 100);
        assert_eq!(c[0][0], 0.0);
        assert!((c[99][0] as f64 - WIDTH).abs() < 1e-3);
        assert!(c.iter().all(|p| p[1] >= 0.0 && p[1] as f64 <= HEIGHT), "inside the frame");
        // Low-pass: magnitude falls, so y (pointing down) grows.
        assert!(c.windows(2).all(|w| w[1][1] >= w[0][1]));
        // DC gain 0 dB, Nyquist 20 log10(0.2/1.8) = -19.1 dB: a grid of 5 dB steps -20..0.
        let ticks: Vec<&str> = d.labels.iter().map(|(_, l)| l.as_str()).collect();
        for t in ["0", "-5", "-20", "0.01", "0.1", "1", "ω [rad/s]", "|G| [dB]"] {
            assert!(ticks.contains(&t), "{t} in {ticks:?}");
        }
    }

    #[test]
    fn nice_ranges_cover_the_values() {
        assert_eq!(nice_range(-19.1, 0.0, &[1.0, 2.0, 5.0, 10.0]), (-20.0, 0.0, 5.0));
        assert_eq!(nice_range(3.0, 3.0, &[1.0]), (2.0, 4.0, 1.0), "a flat curve still gets a frame");
        let (lo, hi, step) = nice_range(-7200.0, 0.0, &[15.0, 3600.0]);
        assert!(lo <= -7200.0 && hi >= 0.0 && (hi - lo) / step <= 8.0);
    }

    #[test]
    fn pole_zero_flips_imaginary_parts_for_the_down_pointing_view() {
        let pz = pole_zero(&[Complex::new(0.5, 0.25), Complex::new(0.5, -0.25)], &[Complex::new(-2.0, 0.0)]);
        assert_eq!(pz.poles, [[0.5, -0.25], [0.5, 0.25]]);
        assert_eq!(pz.zeros, [[-2.0, 0.0]]);
        let axis = &pz.frame.grid[1];
        assert!(axis[1][0] > 2.0, "the axes reach past the farthest zero");
    }
}
