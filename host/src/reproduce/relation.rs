//! A claim's expected relation, as its table writes it: `< 0.25`, `>= 50`, `= 2`, or against
//! another row's measured value, `< iae_tc2`, `> 5 * rms_first`.

use std::fmt;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
}

impl Op {
    fn symbol(self) -> &'static str {
        match self {
            Op::Lt => "<",
            Op::Le => "≤",
            Op::Gt => ">",
            Op::Ge => "≥",
            Op::Eq => "=",
        }
    }
}

/// What the measured value is compared with.
#[derive(Debug, Clone, PartialEq)]
pub enum Rhs {
    Value(f64),
    /// `factor` times the value row `name` measured.
    Row {
        factor: f64,
        name: String,
    },
}

/// `measured OP rhs`.
#[derive(Debug, Clone, PartialEq)]
pub struct Expectation {
    pub op: Op,
    pub rhs: Rhs,
}

impl Expectation {
    /// Parse `OP NUMBER`, `OP NAME` or `OP NUMBER * NAME`, with OP one of `<`, `<=`, `>`, `>=`, `=`.
    pub fn parse(text: &str) -> Result<Expectation, String> {
        let text = text.trim();
        let (op, rest) = [("<=", Op::Le), (">=", Op::Ge), ("<", Op::Lt), (">", Op::Gt), ("=", Op::Eq)]
            .iter()
            .find_map(|(s, op)| text.strip_prefix(s).map(|rest| (*op, rest.trim())))
            .ok_or_else(|| format!("expect = {text:?}: start with <, <=, >, >= or ="))?;
        let rhs = match rest.split_once('*') {
            Some((factor, name)) => Rhs::Row {
                factor: number(factor.trim())
                    .ok_or_else(|| format!("expect = {text:?}: {factor:?} is not a number"))?,
                name: row_name(name.trim(), text)?,
            },
            None => match number(rest) {
                Some(v) => Rhs::Value(v),
                None => Rhs::Row { factor: 1.0, name: row_name(rest, text)? },
            },
        };
        Ok(Expectation { op, rhs })
    }

    /// The row this one is compared with, if any.
    pub fn reference(&self) -> Option<&str> {
        match &self.rhs {
            Rhs::Row { name, .. } => Some(name),
            Rhs::Value(_) => None,
        }
    }

    /// Whether `measured OP rhs` holds (never for a value that is not finite).
    pub fn holds(&self, measured: f64, rhs: f64) -> bool {
        measured.is_finite()
            && rhs.is_finite()
            && match self.op {
                Op::Lt => measured < rhs,
                Op::Le => measured <= rhs,
                Op::Gt => measured > rhs,
                Op::Ge => measured >= rhs,
                Op::Eq => measured == rhs,
            }
    }
}

fn number(s: &str) -> Option<f64> {
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

fn row_name(s: &str, text: &str) -> Result<String, String> {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        Ok(s.to_string())
    } else {
        Err(format!("expect = {text:?}: {s:?} is neither a number nor a row's name"))
    }
}

impl fmt::Display for Expectation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.rhs {
            Rhs::Value(v) => write!(f, "{} {v}", self.op.symbol()),
            Rhs::Row { factor, name } if *factor == 1.0 => write!(f, "{} {name}", self.op.symbol()),
            Rhs::Row { factor, name } => write!(f, "{} {factor} × {name}", self.op.symbol()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relations_parse_against_numbers_and_rows() {
        let e = Expectation::parse("< 0.25").unwrap();
        assert_eq!(e, Expectation { op: Op::Lt, rhs: Rhs::Value(0.25) });
        assert!(e.holds(0.2, 0.25) && !e.holds(0.25, 0.25) && !e.holds(f64::NAN, 0.25));
        assert_eq!(Expectation::parse(">=50").unwrap(), Expectation { op: Op::Ge, rhs: Rhs::Value(50.0) });
        assert!(Expectation::parse("= 0.95").unwrap().holds(0.95, 0.95));
        let e = Expectation::parse("> 5 * rms_first").unwrap();
        assert_eq!(e.rhs, Rhs::Row { factor: 5.0, name: "rms_first".into() });
        assert_eq!(e.reference(), Some("rms_first"));
        assert_eq!(e.to_string(), "> 5 × rms_first");
        assert_eq!(Expectation::parse("< iae_tc2").unwrap().to_string(), "< iae_tc2");
        for bad in ["0.25", "< ", "< 2 * ", "<< 1", "< a-b", "~ 1"] {
            assert!(Expectation::parse(bad).is_err(), "{bad}");
        }
    }
}
