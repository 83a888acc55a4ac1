//! One experiment: a quiet phase at the operating point, then the relay or the step, sample by
//! sample; what it measured when it ends. No ports here: the ACT feeds samples in and writes the
//! output this returns. Buffers are sized when the experiment is set up (between ticks, by the
//! operator's `set`), so a step appends without allocating.

use multicon_control::identify::{StepData, fit_fopdt_step, fundamental_amplitude};
use multicon_control::tuning::{Fopdt, Ultimate, relay_ultimate_gain};

/// Which experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Relay,
    Step,
}

/// The experiment's settings, checked by the ACT before it starts.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub kind: Kind,
    /// Relay amplitude d: the output goes u0 ± d.
    pub relay_amplitude: f64,
    /// ε; 0: three times the noise's standard deviation measured in the quiet phase.
    pub hysteresis: f64,
    pub step_size: f64,
    /// +1: y rises with u; −1: y falls with u (the sign of the process gain).
    pub direction: f64,
    pub quiet_samples: usize,
    /// Cycles the limit cycle is measured over (after one cycle to settle at least).
    pub cycles: usize,
    /// Relative spread allowed between cycles, and asymmetry of the half periods.
    pub tolerance: f64,
    pub max_samples: usize,
    pub band: f64,
    pub u_min: f64,
    pub u_max: f64,
}

/// What a finished experiment found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Finding {
    /// The limit cycle: its ultimate point, the fundamental amplitude a and the hysteresis ε.
    Relay {
        ultimate: Ultimate,
        amplitude: f64,
        hysteresis: f64,
    },
    Step {
        fit: Fopdt,
    },
}

/// What a sample led to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// Hold the output at this value and go on.
    Output(f64),
    Done(Finding),
    /// Stopped: why (the output goes back to u0).
    Aborted(Abort),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Abort {
    NotFinite(f64),
    OutOfBand { y: f64, y0: f64, band: f64 },
    OutputLimits { u: f64, u_min: f64, u_max: f64 },
    TooLong { samples: usize, cycles: usize },
    NoOscillation { amplitude: f64, hysteresis: f64 },
    Fit,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Quiet,
    Relay { high: bool },
    Step,
}

pub struct Experiment {
    pub settings: Settings,
    pub u0: f64,
    /// Mean and noise of y in the quiet phase (valid once it is over).
    pub y0: f64,
    pub sigma: f64,
    /// The hysteresis in use.
    pub eps: f64,
    pub period: f64,
    phase: Phase,
    /// Every sample of y since the start.
    y: Vec<f64>,
    /// Where the relay or the step began.
    started_at: usize,
    /// Sample indices of the relay's switches to high (u0 + d·direction, driving y up) and low.
    ups: Vec<usize>,
    downs: Vec<usize>,
}

impl Experiment {
    /// Set up an experiment for samples `period` apart, sized for `settings.max_samples`; it
    /// begins at the first sample after [`Experiment::begin`].
    pub fn new(settings: Settings, period: f64) -> Experiment {
        let n = settings.max_samples + settings.quiet_samples + 1;
        Experiment {
            settings,
            u0: f64::NAN,
            y0: f64::NAN,
            sigma: 0.0,
            eps: 0.0,
            period,
            phase: Phase::Quiet,
            y: Vec::with_capacity(n),
            started_at: 0,
            ups: Vec::with_capacity(n / 2 + 2),
            downs: Vec::with_capacity(n / 2 + 2),
        }
    }

    /// Everything the experiment holds, for a saved state: its settings, what it measured so
    /// far, its phase and every sample.
    pub fn save(&self, out: &mut Vec<f64>) {
        let s = &self.settings;
        out.extend([
            match s.kind {
                Kind::Relay => 0.0,
                Kind::Step => 1.0,
            },
            s.relay_amplitude,
            s.hysteresis,
            s.step_size,
            s.direction,
            s.quiet_samples as f64,
            s.cycles as f64,
            s.tolerance,
            s.max_samples as f64,
            s.band,
            s.u_min,
            s.u_max,
            self.u0,
            self.y0,
            self.sigma,
            self.eps,
            self.period,
            match self.phase {
                Phase::Quiet => 0.0,
                Phase::Relay { high: false } => 1.0,
                Phase::Relay { high: true } => 2.0,
                Phase::Step => 3.0,
            },
            self.started_at as f64,
        ]);
        for v in
            [&self.y, &self.ups.iter().map(|&i| i as f64).collect(), &self.downs.iter().map(|&i| i as f64).collect()]
        {
            out.push(v.len() as f64);
            out.extend_from_slice(v);
        }
    }

    /// The experiment [`save`](Self::save) wrote at the start of `s`, and how many numbers it
    /// took. Sized as [`Experiment::new`] sizes it, so its steps do not allocate.
    pub fn load(s: &[f64]) -> Result<(Experiment, usize), String> {
        const FIXED: usize = 19;
        let bad = || "an autotune experiment's state is cut short or not one this version wrote".to_string();
        if s.len() < FIXED {
            return Err(bad());
        }
        let count = |v: f64| if v >= 0.0 && v.fract() == 0.0 && v < 1e12 { Ok(v as usize) } else { Err(bad()) };
        let kind = match s[0] {
            0.0 => Kind::Relay,
            1.0 => Kind::Step,
            _ => return Err(bad()),
        };
        let settings = Settings {
            kind,
            relay_amplitude: s[1],
            hysteresis: s[2],
            step_size: s[3],
            direction: s[4],
            quiet_samples: count(s[5])?,
            cycles: count(s[6])?,
            tolerance: s[7],
            max_samples: count(s[8])?,
            band: s[9],
            u_min: s[10],
            u_max: s[11],
        };
        let mut e = Experiment::new(settings, s[16]);
        (e.u0, e.y0, e.sigma, e.eps) = (s[12], s[13], s[14], s[15]);
        e.phase = match s[17] {
            0.0 => Phase::Quiet,
            1.0 => Phase::Relay { high: false },
            2.0 => Phase::Relay { high: true },
            3.0 => Phase::Step,
            _ => return Err(bad()),
        };
        e.started_at = count(s[18])?;
        let mut at = FIXED;
        let mut next = |s: &[f64]| -> Result<Vec<f64>, String> {
            let n = count(*s.get(at).ok_or_else(bad)?)?;
            let v = s.get(at + 1..at + 1 + n).ok_or_else(bad)?.to_vec();
            at += 1 + n;
            Ok(v)
        };
        let (y, ups, downs) = (next(s)?, next(s)?, next(s)?);
        if y.len() > e.y.capacity() || ups.len() > e.ups.capacity() || downs.len() > e.downs.capacity() {
            return Err(bad());
        }
        e.y.extend_from_slice(&y);
        for (to, from) in [(&mut e.ups, ups), (&mut e.downs, downs)] {
            for v in from {
                to.push(count(v)?);
            }
        }
        Ok((e, at))
    }

    /// Start from the output `u0` the plant now has.
    pub fn begin(&mut self, u0: f64) {
        self.u0 = u0;
    }

    /// Samples taken so far.
    pub fn samples(&self) -> usize {
        self.y.len()
    }

    /// Complete relay cycles so far.
    pub fn cycles(&self) -> usize {
        self.ups.len().saturating_sub(1)
    }

    pub fn in_quiet_phase(&self) -> bool {
        self.phase == Phase::Quiet
    }

    /// One sample of y: what to output now.
    pub fn sample(&mut self, y: f64) -> Outcome {
        if !y.is_finite() {
            return Outcome::Aborted(Abort::NotFinite(y));
        }
        let s = self.settings;
        if self.y.len() >= s.max_samples + s.quiet_samples {
            return Outcome::Aborted(Abort::TooLong { samples: self.y.len(), cycles: self.cycles() });
        }
        self.y.push(y);
        if self.phase == Phase::Quiet {
            if self.y.len() < s.quiet_samples {
                return Outcome::Output(self.u0);
            }
            self.end_quiet_phase();
        } else if (y - self.y0).abs() > s.band {
            return Outcome::Aborted(Abort::OutOfBand { y, y0: self.y0, band: s.band });
        }
        let u = match self.phase {
            Phase::Quiet => unreachable!("left above"),
            Phase::Relay { .. } => match self.relay(y) {
                Ok(u) => u,
                Err(outcome) => return outcome,
            },
            Phase::Step => match self.step_settled() {
                true => return self.fit(),
                false => self.u0 + s.step_size,
            },
        };
        if u < s.u_min || u > s.u_max {
            return Outcome::Aborted(Abort::OutputLimits { u, u_min: s.u_min, u_max: s.u_max });
        }
        Outcome::Output(u)
    }

    /// The operating point and the noise: mean of the quiet samples, and σ from successive
    /// differences, σ² = Σ(Δy)²/(2(n − 1)), which a slow drift does not inflate.
    fn end_quiet_phase(&mut self) {
        let q = &self.y;
        let n = q.len() as f64;
        self.y0 = q.iter().sum::<f64>() / n;
        let d2: f64 = q.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum();
        self.sigma = if q.len() > 1 { (d2 / (2.0 * (n - 1.0))).sqrt() } else { 0.0 };
        self.eps = if self.settings.hysteresis > 0.0 { self.settings.hysteresis } else { 3.0 * self.sigma };
        self.started_at = self.y.len() - 1;
        self.phase = match self.settings.kind {
            // The first push is up: towards the side the relay would choose below y0 − ε.
            Kind::Relay => Phase::Relay { high: true },
            Kind::Step => Phase::Step,
        };
    }

    /// The relay with hysteresis around y0, e = y − y0: "high" drives y up (u0 + d·direction,
    /// direction being the sign of the process gain); e > ε switches to low, e < −ε back to
    /// high, in between it keeps its side. Each switch to high closes a cycle.
    fn relay(&mut self, y: f64) -> Result<f64, Outcome> {
        let Phase::Relay { high } = self.phase else { unreachable!("relay phase") };
        let s = self.settings;
        let e = y - self.y0;
        let now = self.y.len() - 1;
        let high = if high && e > self.eps {
            self.downs.push(now);
            false
        } else if !high && e < -self.eps {
            self.ups.push(now);
            if let Some(finding) = self.settled()? {
                return Err(Outcome::Done(finding));
            }
            true
        } else {
            high
        };
        self.phase = Phase::Relay { high };
        let d = s.direction * s.relay_amplitude;
        Ok(if high { self.u0 + d } else { self.u0 - d })
    }

    /// After a switch up: have the last `cycles` cycles settled (equal periods and amplitudes
    /// within the tolerance, one sample for the sampling) and are they symmetric (equal half
    /// periods)? Then the ultimate point from the fundamental over those cycles.
    fn settled(&self) -> Result<Option<Finding>, Outcome> {
        let s = self.settings;
        let m = s.cycles;
        // One cycle more than measured: the first, from the initial push, is a transient.
        if self.ups.len() < m + 2 {
            return Ok(None);
        }
        let ups = &self.ups[self.ups.len() - 1 - m..];
        let (mut p_min, mut p_max, mut a_min, mut a_max, mut asym) =
            (usize::MAX, 0, f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
        for w in ups.windows(2) {
            let (start, end) = (w[0], w[1]);
            p_min = p_min.min(end - start);
            p_max = p_max.max(end - start);
            let cycle = &self.y[start..end];
            let (lo, hi) = cycle.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
            a_min = a_min.min((hi - lo) / 2.0);
            a_max = a_max.max((hi - lo) / 2.0);
            // The switch down inside this cycle splits it into its high and low halves.
            let Some(&down) = self.downs.iter().find(|&&d| d > start && d < end) else { return Ok(None) };
            asym += (down - start) as f64 - (end - down) as f64;
        }
        let span = ups[m] - ups[0];
        let mean_period = span as f64 / m as f64;
        let mean_amplitude = (a_min + a_max) / 2.0;
        let periods_agree = (p_max - p_min) as f64 <= s.tolerance * mean_period + 1.0;
        let amplitudes_agree = a_max - a_min <= s.tolerance * mean_amplitude + 3.0 * self.sigma;
        let symmetric = (asym / m as f64).abs() <= s.tolerance * mean_period + 1.0;
        if !(periods_agree && amplitudes_agree && symmetric) {
            return Ok(None);
        }
        let amplitude = fundamental_amplitude(&self.y[ups[0]..ups[m]], m).map_err(|_| Outcome::Aborted(Abort::Fit))?;
        let gain = relay_ultimate_gain(s.relay_amplitude, amplitude, self.eps)
            .map_err(|_| Outcome::Aborted(Abort::NoOscillation { amplitude, hysteresis: self.eps }))?;
        let ultimate = Ultimate { gain, period: mean_period * self.period };
        Ok(Some(Finding::Relay { ultimate, amplitude, hysteresis: self.eps }))
    }

    /// The step response has settled: it has moved clear of the noise, and the means of the
    /// last two windows (each a tenth of the response, at least 5 samples) differ by less than
    /// a quarter of the tolerance of the change (or what the noise allows): for a first-order
    /// response the change still to come is about the windows' difference times τ/(window), so
    /// a quarter keeps it near the tolerance for responses up to ~4 windows slow.
    fn step_settled(&self) -> bool {
        let response = &self.y[self.started_at..];
        let w = (response.len() / 10).max(5);
        if response.len() < 4 * w {
            return false;
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let last = mean(&response[response.len() - w..]);
        let before = mean(&response[response.len() - 2 * w..response.len() - w]);
        let change = (last - self.y0).abs();
        let noise = 3.0 * self.sigma * (2.0 / w as f64).sqrt();
        change > 3.0 * self.sigma.max(f64::EPSILON * self.y0.abs())
            && (last - before).abs() <= (self.settings.tolerance / 4.0 * change).max(noise)
    }

    fn fit(&self) -> Outcome {
        let data = StepData { y: &self.y, ts: self.period, step: self.settings.step_size, step_at: self.started_at };
        match fit_fopdt_step(&data) {
            Ok(fit) => Outcome::Done(Finding::Step { fit: fit.model }),
            Err(_) => Outcome::Aborted(Abort::Fit),
        }
    }
}
