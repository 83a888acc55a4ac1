//! Raw register counts ↔ engineering units, and the limits an output is held to before it is
//! written: a straight line through (raw.0, eng.0) and (raw.1, eng.1), e.g. 0–4095 counts ↔
//! 0–100 %, as the A/D and D/A channels of an I/O unit convert.

/// A linear map between a register's raw range and an engineering range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scale {
    pub raw: (f64, f64),
    pub eng: (f64, f64),
}

impl Scale {
    /// Both ranges must be finite and not empty; the raw range must fit a 16-bit register.
    pub fn new(raw: (f64, f64), eng: (f64, f64)) -> Result<Scale, String> {
        let finite = [raw.0, raw.1, eng.0, eng.1].iter().all(|v| v.is_finite());
        if !finite || raw.0 == raw.1 || eng.0 == eng.1 {
            return Err(format!("ranges must be finite and not empty: raw {raw:?}, eng {eng:?}"));
        }
        let register = 0.0..=f64::from(u16::MAX);
        if !(register.contains(&raw.0) && register.contains(&raw.1)) {
            return Err(format!("raw range {raw:?} does not fit a 16-bit register (0-65535)"));
        }
        Ok(Scale { raw, eng })
    }

    /// The engineering value of a raw reading.
    pub fn to_eng(&self, raw: u16) -> f64 {
        let fraction = (f64::from(raw) - self.raw.0) / (self.raw.1 - self.raw.0);
        self.eng.0 + fraction * (self.eng.1 - self.eng.0)
    }

    /// The nearest raw count of an engineering value, within the raw range (a D/A channel
    /// saturates at its ends).
    pub fn to_raw(&self, eng: f64) -> u16 {
        let fraction = (eng - self.eng.0) / (self.eng.1 - self.eng.0);
        let raw = self.raw.0 + fraction * (self.raw.1 - self.raw.0);
        let (lo, hi) = (self.raw.0.min(self.raw.1), self.raw.0.max(self.raw.1));
        // NaN cannot reach here (pool values are finite), but clamp maps it to lo all the same.
        raw.round().clamp(lo, hi) as u16
    }
}

/// The range an output is held to, in engineering units, before it is scaled and written.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub lo: f64,
    pub hi: f64,
}

impl Limits {
    pub fn new(lo: f64, hi: f64) -> Result<Limits, String> {
        if lo.is_finite() && hi.is_finite() && lo <= hi {
            Ok(Limits { lo, hi })
        } else {
            Err(format!("limits must be finite with lo <= hi, got [{lo}, {hi}]"))
        }
    }

    pub fn apply(&self, value: f64) -> f64 {
        value.clamp(self.lo, self.hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_map_linearly_to_engineering_units_and_back() {
        let s = Scale::new((0.0, 4095.0), (0.0, 100.0)).unwrap();
        assert_eq!(s.to_eng(0), 0.0);
        assert_eq!(s.to_eng(4095), 100.0);
        assert!((s.to_eng(2048) - 50.012_210).abs() < 1e-6);
        assert_eq!(s.to_raw(50.0), 2048, "2047.5 rounds up");
        for raw in [0u16, 1, 1234, 4094, 4095] {
            assert_eq!(s.to_raw(s.to_eng(raw)), raw, "round trip of {raw}");
        }
    }

    #[test]
    fn offset_and_inverted_ranges_work_and_raw_values_saturate() {
        // A 4-20 mA input read as 800-4000 counts for -50..150 degC.
        let s = Scale::new((800.0, 4000.0), (-50.0, 150.0)).unwrap();
        assert_eq!(s.to_eng(800), -50.0);
        assert_eq!(s.to_eng(2400), 50.0);
        assert_eq!(s.to_raw(1000.0), 4000, "saturates at the top of the raw range");
        assert_eq!(s.to_raw(-1000.0), 800);
        // A reverse-acting valve: 0 counts fully open.
        let r = Scale::new((4095.0, 0.0), (0.0, 100.0)).unwrap();
        assert_eq!(r.to_raw(100.0), 0);
        assert_eq!(r.to_raw(0.0), 4095);
    }

    #[test]
    fn empty_or_oversized_ranges_and_crossed_limits_are_refused() {
        assert!(Scale::new((0.0, 0.0), (0.0, 1.0)).is_err());
        assert!(Scale::new((0.0, 70000.0), (0.0, 1.0)).is_err());
        assert!(Scale::new((0.0, 10.0), (1.0, 1.0)).is_err());
        assert!(Limits::new(10.0, 0.0).is_err());
        let l = Limits::new(5.0, 95.0).unwrap();
        assert_eq!((l.apply(0.0), l.apply(50.0), l.apply(100.0)), (5.0, 50.0, 95.0));
    }
}
