//! Durations as users write them: `600s`, `10m`, `1.5h`, `100ms`, or a plain number of seconds.

use std::time::Duration;

/// Parse a duration; the error says what was expected.
pub fn parse_duration(text: &str) -> Result<Duration, String> {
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
    seconds_to_duration(value * scale).map_err(|e| format!("duration '{text}' {e}"))
}

/// A positive, finite number of seconds as a `Duration`.
pub fn seconds_to_duration(seconds: f64) -> Result<Duration, String> {
    if !seconds.is_finite() || seconds <= 0.0 {
        return Err(format!("must be positive, got {seconds} s"));
    }
    Duration::try_from_secs_f64(seconds).map_err(|e| format!("is out of range: {e}"))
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
    fn bad_durations_say_why() {
        assert!(parse_duration("0s").unwrap_err().contains("positive"));
        assert!(parse_duration("-1s").unwrap_err().contains("positive"));
        assert!(parse_duration("10 parsecs").unwrap_err().contains("unknown unit"));
        assert!(parse_duration("abc").unwrap_err().contains("unknown unit"));
    }
}
