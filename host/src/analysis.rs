//! Loop analysis (thesis section 2.6, with the exact delay rather than a Padé approximation):
//! the open loop is the series product of transfer-function variables of a running system
//! (plugins' `model` outputs: the plant's, the controller's), and from it the frequency
//! response, gain and phase margins, crossover frequencies and the delay margin.

use crate::pool::Pool;
use multicon_control::{DiscreteTf, FreqPoint, Margins, log_frequency_grid, stability_margins};
use multicon_sdk::Kind;

pub struct LoopAnalysis {
    /// Names of the factors, in order.
    pub factors: Vec<String>,
    pub open_loop: DiscreteTf,
    pub margins: Margins,
}

/// The transfer function held by pool variable `name` (leading numerator zeros become delay).
pub fn transfer_function(pool: &Pool, name: &str) -> Result<DiscreteTf, String> {
    let id = pool.id(name).ok_or_else(|| format!("no variable '{name}'"))?;
    let var = pool.get(id);
    if var.shape.kind != Kind::TransferFunction {
        return Err(format!("'{name}' is a {}, not a transfer function", var.shape));
    }
    let (n, d) = (var.shape.dim0 as usize, var.shape.dim1 as usize);
    let (num, rest) = pool.data(id).split_at(n);
    let (den, ts) = (&rest[..d], rest[d]);
    let delay = num.iter().take_while(|&&c| c == 0.0).count().min(n.saturating_sub(1));
    if ts <= 0.0 {
        return Err(format!("'{name}' has no sample time (ts = {ts}); has its writer run a step yet?"));
    }
    DiscreteTf::new(&num[delay..], den, delay, ts).map_err(|e| format!("'{name}': {e}"))
}

/// Multiply the named transfer functions into the open loop and compute its margins.
pub fn analyze(pool: &Pool, factors: &[String]) -> Result<LoopAnalysis, String> {
    let mut iter = factors.iter();
    let first = iter.next().ok_or("name at least one transfer-function variable")?;
    let mut open_loop = transfer_function(pool, first)?;
    for name in iter {
        let tf = transfer_function(pool, name)?;
        open_loop = open_loop.series(&tf).map_err(|e| format!("{first} · {name}: {e}"))?;
    }
    let margins = stability_margins(&open_loop).map_err(|e| e.to_string())?;
    Ok(LoopAnalysis { factors: factors.to_vec(), open_loop, margins })
}

impl LoopAnalysis {
    /// The open loop's frequency response on `points` log-spaced frequencies up to Nyquist.
    pub fn bode(&self, points: usize) -> Result<Vec<FreqPoint>, String> {
        let grid = log_frequency_grid(self.open_loop.ts(), points, 4.0).map_err(|e| e.to_string())?;
        Ok(self.open_loop.freq_response(&grid))
    }

    /// The report `multicon analyze` prints.
    pub fn report(&self) -> String {
        let l = &self.open_loop;
        let mut out = format!(
            "open loop L = {}  (sample time {} s, delay {} samples)\n",
            self.factors.join(" · "),
            l.ts(),
            l.delay()
        );
        match &self.margins.gain {
            Some(g) => {
                out += &format!(
                    "gain margin    {:.6} ({:.3} dB) at {:.6} rad/s\n",
                    g.gain_margin, g.gain_margin_db, g.omega
                )
            }
            None => out += "gain margin    infinite (no phase crossover below Nyquist)\n",
        }
        match &self.margins.phase {
            Some(p) => {
                out += &format!("phase margin   {:.4} deg at {:.6} rad/s\n", p.phase_margin_deg, p.omega);
                out += &format!("delay margin   {:.4} s ({:.4} samples)\n", p.delay_margin_s, p.delay_margin_samples);
            }
            None => out += "phase margin   infinite (|L| never crosses 1)\n",
        }
        out += &self.crossover_lines();
        out
    }

    /// Every crossover, not only the selected ones (a loop with a long delay has many phase
    /// crossovers), and the smallest delay margin over the gain crossovers.
    fn crossover_lines(&self) -> String {
        let ts = self.open_loop.ts();
        let m = &self.margins;
        let mut out = format!("gain crossovers (|L| = 1): {}\n", m.gain_crossovers.len());
        for c in &m.gain_crossovers {
            out += &format!(
                "  at {:.6} rad/s: phase margin {:.4} deg, delay margin {:.4} s ({:.4} samples)\n",
                c.omega, c.phase_margin_deg, c.delay_margin_s, c.delay_margin_samples
            );
        }
        out += &format!("phase crossovers (arg L = -180 deg): {}\n", m.phase_crossovers.len());
        for c in &m.phase_crossovers {
            out +=
                &format!("  at {:.6} rad/s: gain margin {:.6} ({:.3} dB)\n", c.omega, c.gain_margin, c.gain_margin_db);
        }
        match m.min_delay_margin_s() {
            Some(dm) => out += &format!("minimum delay margin {:.4} s ({:.4} samples)\n", dm, dm / ts),
            None => out += "minimum delay margin none (no gain crossover with a non-negative phase margin)\n",
        }
        out
    }
}
