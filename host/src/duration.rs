//! Durations as users write them: `600s`, `10m`, `1.5h`, `100ms`, or a plain number of seconds.

use std::time::Duration;

/// Parse a duration; the error says what was expected.
pub fn parse_duration(text: &str) -> Result<Duration, String> {
    seconds_to_duration(parse_seconds(text)?).map_err(|e| format!("duration '{text}' {e}"))
}

/// The number of seconds a duration string says, unchecked (it may be 0, negative or huge).
pub fn parse_seconds(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let split = t.find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == 'E' || c == '+' || c == '-'));
    let (number, unit) = match split {
        Some(i) => (&t[..i], t[i..].trim()),
        None => (t, "s"),
    };
    let scale = match unit {
        "ns" => 1e-9,
        "us" | "µs" => 1e-6,
        "ms" => 1e-3,
        "s" | "sec" => 1.0,
        "m" | "min" => 60.0,
        "h" => 3600.0,
        _ => {
            return Err(format!("unknown unit '{unit}' in duration '{text}' (use ns, us, ms, s, m or h)"));
        }
    };
    let value: f64 =
        number.parse().map_err(|_| format!("'{text}' is not a duration (expected e.g. 600s, 10m, 100ms)"))?;
    Ok(value * scale)
}

/// A duration for messages, in the unit that shows it best: "1 µs", "8 s", "1e-9 s" never
/// occurs (durations are whole nanoseconds), "0 ns" only for zero.
pub fn describe(d: Duration) -> String {
    let ns = d.as_nanos();
    let (value, unit) = match ns {
        0..1_000 => (ns as f64, "ns"),
        1_000..1_000_000 => (ns as f64 / 1e3, "µs"),
        1_000_000..1_000_000_000 => (ns as f64 / 1e6, "ms"),
        _ => (d.as_secs_f64(), "s"),
    };
    format!("{value} {unit}")
}

/// A positive, finite number of seconds as a `Duration`.
pub fn seconds_to_duration(seconds: f64) -> Result<Duration, String> {
    if !seconds.is_finite() || seconds <= 0.0 {
        return Err(format!("must be positive, got {seconds} s"));
    }
    match Duration::try_from_secs_f64(seconds) {
        Ok(d) if d.is_zero() => Err(format!("must be at least 1 ns, got {seconds} s")),
        Ok(d) => Ok(d),
        Err(e) => Err(format!("is out of range: {e}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_scale_to_seconds() {
        assert_eq!(parse_duration("600s").unwrap(), Duration::from_secs(600));
        assert_eq!(parse_duration("10m").unwrap(), Duration::from_secs(600));
        assert_eq!(parse_duration("100ms").unwrap(), Duration::from_millis(100));
        assert_eq!(parse_duration("2.5").unwrap(), Duration::from_millis(2500));
        assert_eq!(parse_duration("1h").unwrap(), Duration::from_secs(3600));
    }

    #[test]
    fn durations_are_described_in_their_best_unit() {
        assert_eq!(describe(Duration::from_nanos(1)), "1 ns");
        assert_eq!(describe(Duration::from_micros(1)), "1 µs");
        assert_eq!(describe(Duration::from_micros(1500)), "1.5 ms");
        assert_eq!(describe(Duration::from_secs(8)), "8 s");
        assert_eq!(describe(Duration::from_secs(1600)), "1600 s");
    }

    #[test]
    fn bad_durations_say_why() {
        assert!(parse_duration("0s").unwrap_err().contains("positive"));
        assert!(parse_duration("-1s").unwrap_err().contains("positive"));
        assert!(parse_duration("10 parsecs").unwrap_err().contains("unknown unit"));
        assert!(parse_duration("0.1ns").unwrap_err().contains("must be at least 1 ns"));
        assert!(parse_duration("1e30s").unwrap_err().contains("out of range"));
        assert!(parse_duration("abc").unwrap_err().contains("unknown unit"));
    }
}
