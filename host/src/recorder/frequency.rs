//! A transfer-function value (any plugin's output) → frequency response, poles and zeros, all
//! through `multicon_control::DiscreteTf`, so every plugin's transfer functions are analysed by
//! the same code.

use multicon_control::{Complex, DiscreteTf, FreqPoint, log_frequency_grid};

/// What the recorder logs for one transfer-function value.
#[derive(Debug, Clone)]
pub struct TfAnalysis {
    /// Coefficients as the value holds them (ascending powers of z^-1) and the sample time used.
    pub num: Vec<f64>,
    pub den: Vec<f64>,
    pub ts: f64,
    /// Log-spaced up to Nyquist, π/ts.
    pub response: Vec<FreqPoint>,
    pub poles: Vec<Complex<f64>>,
    pub zeros: Vec<Complex<f64>>,
}

/// Analyse a value laid out as `num (num_len), den (den_len), sample time`. A sample time that
/// is not positive (an identity's "unset") takes `fallback_ts`, the writing loop's period.
pub fn analyse(
    data: &[f64],
    num_len: usize,
    den_len: usize,
    fallback_ts: f64,
    points: usize,
    decades: f64,
) -> Result<TfAnalysis, String> {
    if data.len() != num_len + den_len + 1 {
        return Err(format!("a transfer function of {num_len}/{den_len} coefficients has {} values", data.len()));
    }
    let (num, rest) = data.split_at(num_len);
    let (den, ts) = (&rest[..den_len], rest[den_len]);
    let ts = if ts > 0.0 && ts.is_finite() { ts } else { fallback_ts };
    // Plugins fold a delay into leading zeros of the numerator. The response is computed with
    // the delay split out, so its phase -d·ω·T is added exactly instead of being unwrapped
    // point to point (which fails on a coarse grid once d is a few dozen samples).
    let delay = num.iter().take_while(|&&c| c == 0.0).count().min(num_len.saturating_sub(1));
    let split = DiscreteTf::new(&num[delay..], den, delay, ts).map_err(|e| e.to_string())?;
    let grid = log_frequency_grid(ts, points, decades).map_err(|e| e.to_string())?;
    let response = split.freq_response(&grid);
    // Poles and zeros of the value as written: splitting the delay out would add a pole and a
    // zero at z = 0 that cancel whenever den is longer than num (DiscreteTf does not cancel).
    let whole = DiscreteTf::new(num, den, 0, ts).map_err(|e| e.to_string())?;
    let poles = whole.poles().map_err(|e| e.to_string())?;
    let zeros = whole.zeros().map_err(|e| e.to_string())?;
    Ok(TfAnalysis { num: num.to_vec(), den: den.to_vec(), ts, response, poles, zeros })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn residual_filter_has_unit_dc_gain_and_its_pole_at_kf() {
        // Thesis eq. 2.3.1: G_f = (1 - kf)/(1 - kf z^-1).
        let kf = 0.8;
        let a = analyse(&[1.0 - kf, 1.0, -kf, 8.0], 1, 2, 1.0, 50, 3.0).unwrap();
        assert_eq!(a.ts, 8.0);
        assert_eq!(a.response.len(), 50);
        assert!(close(a.response.last().unwrap().omega, PI / 8.0));
        assert!(a.response[0].mag_db.abs() < 0.01, "near DC the gain is 1: {}", a.response[0].mag_db);
        let nyquist = (1.0 - kf) / (1.0 + kf);
        assert!(close(a.response.last().unwrap().magnitude, nyquist));
        assert_eq!(a.poles.len(), 1);
        assert!(close(a.poles[0].re, kf) && a.poles[0].im == 0.0);
        assert_eq!(a.zeros, [Complex::new(0.0, 0.0)], "z (1-kf)/(z - kf): a zero at the origin");
    }

    #[test]
    fn a_folded_delay_is_exact_in_the_phase_and_adds_no_cancelling_pair() {
        // 40 samples of delay folded into the numerator, as the tf plugin writes its model.
        let mut data = vec![0.0; 40];
        data.extend([0.5, 1.0, -0.5, 1.0]);
        let a = analyse(&data, 41, 2, 1.0, 200, 3.0).unwrap();
        let delayed = DiscreteTf::new(&[0.5], &[1.0, -0.5], 40, 1.0).unwrap();
        for p in &a.response {
            let want = delayed.response_at(p.omega);
            assert!((p.response - want).norm() < 1e-12);
        }
        // A plain unwrap of the folded form would lose turns here; the phase must fall steadily.
        assert!(a.response.windows(2).all(|w| w[1].phase_deg < w[0].phase_deg));
        let last = a.response.last().unwrap();
        assert!(close(last.phase_deg, -40.0 * 180.0), "at Nyquist N/D = 1/3 > 0: only the delay: {}", last.phase_deg);
        // 0.5 z^-40/(1 - 0.5 z^-1) = 0.5/(z^39 (z - 0.5)): 40 poles, no finite zero.
        assert_eq!(a.poles.len(), 40);
        assert_eq!(a.poles.iter().filter(|p| p.norm() == 0.0).count(), 39);
        assert!(a.zeros.is_empty());
    }

    #[test]
    fn an_unset_sample_time_takes_the_loops_period() {
        let a = analyse(&[1.0, 1.0, 0.0], 1, 1, 0.5, 10, 2.0).unwrap();
        assert_eq!(a.ts, 0.5);
        assert!(close(a.response.last().unwrap().omega, PI / 0.5));
        assert!(a.response.iter().all(|p| close(p.magnitude, 1.0)));
    }

    #[test]
    fn bad_values_are_errors_not_panics() {
        assert!(analyse(&[1.0, 0.0, 1.0], 1, 1, 1.0, 10, 2.0).is_err(), "den[0] = 0");
        assert!(analyse(&[1.0, 1.0], 1, 1, 1.0, 10, 2.0).is_err(), "wrong length");
    }
}
