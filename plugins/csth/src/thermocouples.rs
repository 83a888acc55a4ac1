//! The thermocouples along the exit pipe: where each reads the tank's history, what heat loss
//! through the pipe wall does to its reading, and the FOPDT model Table 5.1 gives it.
//!
//! Thermocouple k reads the water that left the tank θ_k ago (transport delay). Table 5.1 gives
//! #3 a slightly lower gain (0.75 against 0.76 °C/%): read as heat loss to the room along the
//! pipe, Newton cooling gives `T_k − T_a = η_k (T_tank − T_a)` with `η_k = K_k / K_1`, which
//! keeps every thermocouple's gain exactly as tabulated (and makes #3 read 0.2 °C below #1 at the
//! operating point with T_a = 20 °C). #3's shorter time constant (68 against 70 s) cannot come
//! from a pipe fed by one tank, which only delays and attenuates; the 3 % difference is within
//! what fitting a FOPDT to noisy open-loop data resolves, and all taps share the tank's 70 s.

use crate::pipe::TankAndPipe;
use multicon_control::{DiscreteTf, fopdt};

pub const COUNT: usize = 3;

pub struct Thermocouples {
    /// Table 5.1's gains, °C/%.
    gains: [f64; COUNT],
    /// s.
    dead_times: [f64; COUNT],
    /// T_a, °C.
    ambient: f64,
}

impl Thermocouples {
    pub fn new(gains: &[f64], dead_times: &[f64], ambient: f64) -> Result<Thermocouples, String> {
        let gains: [f64; COUNT] =
            gains.try_into().map_err(|_| format!("gains needs {COUNT} values (one per thermocouple)"))?;
        let dead_times: [f64; COUNT] =
            dead_times.try_into().map_err(|_| format!("dead_times needs {COUNT} values (one per thermocouple)"))?;
        if gains.iter().any(|g| !(*g > 0.0 && *g <= gains[0])) {
            return Err(format!(
                "gains must be positive and none above thermocouple 1's (heat loss only lowers them), got {gains:?}"
            ));
        }
        if dead_times[0] < 0.0 || dead_times.windows(2).any(|w| w[1] < w[0]) {
            return Err(format!(
                "dead_times must be >= 0 and increasing along the pipe (#1, #2, #3), got {dead_times:?}"
            ));
        }
        Ok(Thermocouples { gains, dead_times, ambient })
    }

    /// The thermocouple a selector input names: 1, 2 or 3.
    pub fn select(value: f64) -> Result<usize, String> {
        let k = value.round();
        if (value - k).abs() < 1e-9 && (1.0..=COUNT as f64).contains(&k) {
            Ok(k as usize - 1)
        } else {
            Err(format!("thermocouple must be 1, 2 or 3, got {value}"))
        }
    }

    /// The farthest thermocouple's dead time: how much history the pipe must keep.
    pub fn longest_dead_time(&self) -> f64 {
        self.dead_times[COUNT - 1]
    }

    /// What thermocouple `k` (0-based) reads now.
    pub fn reading(&self, k: usize, line: &TankAndPipe) -> f64 {
        let attenuation = self.gains[k] / self.gains[0];
        self.ambient + attenuation * (line.temperature_ago(self.dead_times[k]) - self.ambient)
    }

    /// Thermocouple `k`'s FOPDT (gain, `time_constant`, dead time), exact ZOH at `period`.
    pub fn model(&self, k: usize, time_constant: f64, period: f64) -> Result<DiscreteTf, String> {
        fopdt(self.gains[k], time_constant, self.dead_times[k], period).map_err(|e| e.to_string())
    }
}

/// The models of all thermocouples as transfer-function values of one shape: delay folded into
/// the numerator as leading zeros, shorter numerators padded with trailing zeros (which add
/// nothing to the response).
pub fn model_values(models: &[DiscreteTf]) -> Vec<Vec<f64>> {
    let num_len = models.iter().map(|m| m.delay() + m.num().len()).max().unwrap_or(1);
    models
        .iter()
        .map(|m| {
            let mut num = m.folded_num();
            num.resize(num_len, 0.0);
            multicon_sdk::transfer_function_data(&num, m.den(), m.ts())
        })
        .collect()
}
