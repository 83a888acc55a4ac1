//! The measures a claims table can name, with their parameters: each one is a function of
//! `multicon_control::performance`, which the scenario tests and the report share.

use multicon_control::performance::{self as perf, MeasureError};

/// A measure and its parameters, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Measure {
    Iae,
    Rms,
    Offset,
    Variance,
    Peak,
    Max,
    Min,
    Constant,
    /// Of a response to a step of `step` (signed); half-cycles under `noise` do not count.
    Overshoot {
        step: f64,
        noise: f64,
    },
    DecayRatio {
        step: f64,
        noise: f64,
    },
    /// Samples until the signal stays within ±`band`.
    Settling {
        band: f64,
    },
    /// The smallest ratio of successive chunks' RMS.
    Growth {
        chunk: usize,
    },
    /// The largest |x| over the last `tail` samples of each `chunk`.
    Settled {
        chunk: usize,
        tail: usize,
    },
    /// The share of the samples at or beyond `limits`.
    Saturated {
        low: f64,
        high: f64,
    },
    Range,
    Travel,
}

/// Every measure's name, as a table writes it, and what it is.
pub const MEASURES: [(&str, &str); 16] = [
    ("iae", "integral of the absolute value, Σ|x| (unit·samples)"),
    ("rms", "root mean square"),
    ("offset", "the mean (of an error: its offset)"),
    ("variance", "variance about the mean (e.g. of a prediction error)"),
    ("peak", "the largest absolute value"),
    ("max", "the largest value"),
    ("min", "the smallest value"),
    ("constant", "the one value the signal keeps over the window (fails if it changes)"),
    ("overshoot", "first overshoot of a step response, in % of `step` (`noise`: smallest half-cycle counted)"),
    ("decay_ratio", "second overshoot over the first (`step`, `noise` as for overshoot)"),
    ("settling", "samples until the signal stays within ±`band`"),
    ("growth", "smallest ratio of one `chunk`'s RMS to the previous chunk's"),
    ("settled", "largest |x| over the last `tail` samples of each `chunk` (what is left when a setpoint moves)"),
    ("saturated", "share of the samples at or beyond `limits` = [low, high] (an actuator on its limits)"),
    ("range", "the largest value less the smallest"),
    ("travel", "Σ|x(k) − x(k−1)| (how far an actuator moves)"),
];

/// The parameters a row may give a measure.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Params {
    pub step: Option<f64>,
    pub noise: Option<f64>,
    pub band: Option<f64>,
    pub chunk: Option<usize>,
    pub tail: Option<usize>,
    pub limits: Option<[f64; 2]>,
}

impl Measure {
    /// The measure `name` with `params`: each required parameter present and meaningful, none
    /// given that it does not take.
    pub fn new(name: &str, params: Params) -> Result<Measure, String> {
        let Params { step, noise, band, chunk, tail, limits } = params;
        let positive = |what: &str, v: Option<f64>| match v {
            Some(v) if v.is_finite() && v > 0.0 => Ok(v),
            Some(v) => Err(format!("{name}: {what} = {v} must be positive")),
            None => Err(format!("{name} needs `{what}`")),
        };
        let samples = |what: &str, v: Option<usize>| match v {
            Some(c) if c > 0 => Ok(c),
            _ => Err(format!("{name} needs `{what}`, a number of samples above 0")),
        };
        let nonzero_step = || match step {
            Some(s) if s.is_finite() && s != 0.0 => Ok(s),
            Some(s) => Err(format!("{name}: step = {s} must be a non-zero step size (signed)")),
            None => Err(format!("{name} needs `step` (the setpoint step's size, signed)")),
        };
        let measure = match name {
            "iae" => Measure::Iae,
            "rms" => Measure::Rms,
            "offset" => Measure::Offset,
            "variance" => Measure::Variance,
            "peak" => Measure::Peak,
            "max" => Measure::Max,
            "min" => Measure::Min,
            "constant" => Measure::Constant,
            "overshoot" => Measure::Overshoot { step: nonzero_step()?, noise: positive("noise", noise)? },
            "decay_ratio" => Measure::DecayRatio { step: nonzero_step()?, noise: positive("noise", noise)? },
            "settling" => Measure::Settling { band: positive("band", band)? },
            "growth" => Measure::Growth { chunk: samples("chunk", chunk)? },
            "settled" => {
                let (chunk, tail) = (samples("chunk", chunk)?, samples("tail", tail)?);
                if tail > chunk {
                    return Err(format!("{name}: tail = {tail} is longer than chunk = {chunk}"));
                }
                Measure::Settled { chunk, tail }
            }
            "saturated" => match limits {
                Some([low, high]) if low.is_finite() && high.is_finite() && low < high => {
                    Measure::Saturated { low, high }
                }
                Some([low, high]) => {
                    return Err(format!("{name}: limits = [{low}, {high}] must be finite, low < high"));
                }
                None => return Err(format!("{name} needs `limits` = [low, high]")),
            },
            "range" => Measure::Range,
            "travel" => Measure::Travel,
            _ => {
                let known: Vec<&str> = MEASURES.iter().map(|(n, _)| *n).collect();
                return Err(format!("unknown measure '{name}' (known: {})", known.join(", ")));
            }
        };
        let takes = |p: &str| match measure {
            Measure::Overshoot { .. } | Measure::DecayRatio { .. } => p == "step" || p == "noise",
            Measure::Settling { .. } => p == "band",
            Measure::Growth { .. } => p == "chunk",
            Measure::Settled { .. } => p == "chunk" || p == "tail",
            Measure::Saturated { .. } => p == "limits",
            _ => false,
        };
        let given = [
            ("step", step.is_some()),
            ("noise", noise.is_some()),
            ("band", band.is_some()),
            ("chunk", chunk.is_some()),
            ("tail", tail.is_some()),
            ("limits", limits.is_some()),
        ];
        if let Some((p, _)) = given.iter().find(|(p, given)| *given && !takes(p)) {
            return Err(format!("{name} takes no `{p}`"));
        }
        Ok(measure)
    }

    /// The measure's value over a window of a signal.
    pub fn apply(&self, x: &[f64]) -> Result<f64, MeasureError> {
        match *self {
            Measure::Iae => perf::iae(x),
            Measure::Rms => perf::rms(x),
            Measure::Offset => perf::mean(x),
            Measure::Variance => perf::variance(x),
            Measure::Peak => perf::peak(x),
            Measure::Max => perf::max(x),
            Measure::Min => perf::min(x),
            Measure::Constant => perf::constant(x),
            Measure::Overshoot { step, noise } => perf::step_response(x, step, noise).map(|s| s.overshoot_percent),
            Measure::DecayRatio { step, noise } => perf::step_response(x, step, noise).map(|s| s.decay_ratio),
            Measure::Settling { band } => perf::settling_time(x, band).map(|k| k as f64),
            Measure::Growth { chunk } => perf::growth(x, chunk),
            Measure::Settled { chunk, tail } => perf::settled(x, chunk, tail),
            Measure::Saturated { low, high } => perf::saturated(x, low, high),
            Measure::Range => perf::range(x),
            Measure::Travel => perf::travel(x),
        }
    }

    /// The unit of the measure's value for a signal in `unit`.
    pub fn unit(&self, unit: &str) -> String {
        let with = |suffix: &str| if unit.is_empty() { suffix.to_string() } else { format!("{unit}{suffix}") };
        match self {
            Measure::Iae => with("·samples").trim_start_matches('·').to_string(),
            Measure::Variance if unit.is_empty() => String::new(),
            Measure::Variance => format!("({unit})²"),
            Measure::Overshoot { .. } => "%".into(),
            Measure::Settling { .. } => "samples".into(),
            Measure::DecayRatio { .. } | Measure::Growth { .. } => String::new(),
            Measure::Saturated { .. } => "share".into(),
            Measure::Rms
            | Measure::Offset
            | Measure::Peak
            | Measure::Max
            | Measure::Min
            | Measure::Constant
            | Measure::Settled { .. }
            | Measure::Range
            | Measure::Travel => unit.to_string(),
        }
    }

    /// The measure as the report names it, with its parameters.
    pub fn describe(&self, unit: &str) -> String {
        let u = |v: f64| if unit.is_empty() { format!("{v}") } else { format!("{v} {unit}") };
        match *self {
            Measure::Iae => "IAE".into(),
            Measure::Rms => "RMS".into(),
            Measure::Offset => "offset (mean)".into(),
            Measure::Variance => "variance".into(),
            Measure::Peak => "peak |x|".into(),
            Measure::Max => "max".into(),
            Measure::Min => "min".into(),
            Measure::Constant => "value (constant)".into(),
            Measure::Overshoot { step, noise } => format!("overshoot of a {} step (noise {})", u(step), u(noise)),
            Measure::DecayRatio { step, noise } => format!("decay ratio of a {} step (noise {})", u(step), u(noise)),
            Measure::Settling { band } => format!("settling time to ±{}", u(band)),
            Measure::Growth { chunk } => format!("growth per {chunk} samples (RMS ratio, least)"),
            Measure::Settled { chunk, tail } => {
                format!("largest |x| in the last {tail} of each {chunk} samples")
            }
            Measure::Saturated { low, high } => format!("share of samples at {} or {}", u(low), u(high)),
            Measure::Range => "range (max − min)".into(),
            Measure::Travel => "travel Σ|Δx|".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measures_take_exactly_their_parameters() {
        let p = |step, noise| Params { step, noise, ..Params::default() };
        assert_eq!(Measure::new("iae", Params::default()), Ok(Measure::Iae));
        assert_eq!(
            Measure::new("overshoot", p(Some(2.0), Some(0.1))),
            Ok(Measure::Overshoot { step: 2.0, noise: 0.1 })
        );
        assert_eq!(Measure::new("overshoot", p(Some(2.0), None)).unwrap_err(), "overshoot needs `noise`");
        assert!(Measure::new("overshoot", p(Some(0.0), Some(0.1))).unwrap_err().contains("non-zero"));
        assert_eq!(Measure::new("rms", p(Some(2.0), None)).unwrap_err(), "rms takes no `step`");
        assert!(Measure::new("settling", Params { band: Some(-1.0), ..Params::default() }).is_err());
        assert!(Measure::new("growth", Params { chunk: Some(0), ..Params::default() }).is_err());
        let settled = |chunk, tail| Measure::new("settled", Params { chunk, tail, ..Params::default() });
        assert_eq!(settled(Some(100), Some(10)), Ok(Measure::Settled { chunk: 100, tail: 10 }));
        assert!(settled(Some(10), Some(11)).unwrap_err().contains("longer than chunk"));
        assert_eq!(settled(Some(10), None).unwrap_err(), "settled needs `tail`, a number of samples above 0");
        let limits = |limits| Measure::new("saturated", Params { limits, ..Params::default() });
        assert_eq!(limits(Some([0.0, 100.0])), Ok(Measure::Saturated { low: 0.0, high: 100.0 }));
        assert!(limits(Some([1.0, 1.0])).is_err() && limits(None).is_err());
        assert_eq!(
            Measure::new("range", Params { tail: Some(1), ..Params::default() }).unwrap_err(),
            "range takes no `tail`"
        );
        let e = Measure::new("decay", Params::default()).unwrap_err();
        assert!(e.starts_with("unknown measure 'decay' (known: iae, rms,"), "{e}");
        // Every listed name is a measure (it may want parameters, but it is known).
        for (name, _) in MEASURES {
            if let Err(e) = Measure::new(name, Params::default()) {
                assert!(e.contains("needs"), "{name}: {e}");
            }
        }
    }

    #[test]
    fn units_follow_the_signal() {
        assert_eq!(Measure::Iae.unit("degC"), "degC·samples");
        assert_eq!(Measure::Iae.unit(""), "samples");
        assert_eq!(Measure::Variance.unit("degC"), "(degC)²");
        assert_eq!(Measure::Overshoot { step: 2.0, noise: 0.1 }.unit("degC"), "%");
        assert_eq!(Measure::Rms.unit("%"), "%");
        assert_eq!(
            Measure::Overshoot { step: 2.0, noise: 0.1 }.describe("degC"),
            "overshoot of a 2 degC step (noise 0.1 degC)"
        );
    }
}
