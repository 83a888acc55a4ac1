//! A claim's expected relation, as its table writes it: `< 0.25`, `>= 50`, `= 2`, against other
//! rows' measured values, `< iae_tc2`, `> 5 * rms_first`, `< y_settled - 3`,
//! `> 0.5 * y_worst + 0.5 * y_settled`, and an equality within a tolerance, `= -0.745 ± 0.1`.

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

/// One term of the right-hand side: a number, or a number times a row's measured value.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    pub factor: f64,
    /// The row whose value the factor multiplies; `None`: the term is the factor itself.
    pub row: Option<String>,
}

/// What the measured value is compared with: a sum of terms.
#[derive(Debug, Clone, PartialEq)]
pub struct Rhs {
    pub terms: Vec<Term>,
}

impl Rhs {
    /// The rows it refers to.
    pub fn references(&self) -> impl Iterator<Item = &str> {
        self.terms.iter().filter_map(|t| t.row.as_deref())
    }

    /// Its value with the rows' values from `row`; `None` when a row has none.
    pub fn value(&self, row: impl Fn(&str) -> Option<f64>) -> Option<f64> {
        self.terms.iter().map(|t| Some(t.factor * t.row.as_deref().map_or(Some(1.0), &row)?)).sum()
    }

    /// The one row it is `factor ×` (the common case the report spells out).
    pub fn single_row(&self) -> Option<(f64, &str)> {
        match self.terms.as_slice() {
            [Term { factor, row: Some(name) }] => Some((*factor, name)),
            _ => None,
        }
    }
}

/// `measured OP rhs`, for `=` optionally within `± tolerance`.
#[derive(Debug, Clone, PartialEq)]
pub struct Expectation {
    pub op: Op,
    pub rhs: Rhs,
    pub tolerance: Option<f64>,
}

impl Expectation {
    /// Parse `OP EXPR [± TOLERANCE]`, with OP one of `<`, `<=`, `>`, `>=`, `=` and EXPR terms
    /// (`NUMBER`, `NAME`, `NUMBER * NAME`) joined by ` + ` or ` - `; the tolerance only with `=`.
    pub fn parse(text: &str) -> Result<Expectation, String> {
        let text = text.trim();
        let bad = |why: String| format!("expect = {text:?}: {why}");
        let (op, rest) = [("<=", Op::Le), (">=", Op::Ge), ("<", Op::Lt), (">", Op::Gt), ("=", Op::Eq)]
            .iter()
            .find_map(|(s, op)| text.strip_prefix(s).map(|rest| (*op, rest.trim())))
            .ok_or_else(|| bad("start with <, <=, >, >= or =".into()))?;
        let (expr, tolerance) = match rest.split_once('±') {
            Some((expr, tol)) => {
                let tol = number(tol.trim()).filter(|t| *t >= 0.0);
                (expr, Some(tol.ok_or_else(|| bad("the tolerance after ± is not a number >= 0".into()))?))
            }
            None => (rest, None),
        };
        if tolerance.is_some() && op != Op::Eq {
            return Err(bad("a tolerance (±) goes with = only".into()));
        }
        let spaced = expr.replace('*', " * ");
        let tokens: Vec<&str> = spaced.split_whitespace().collect();
        let mut terms = Vec::new();
        let mut i = 0;
        let mut sign = 1.0;
        loop {
            let term = match tokens.get(i..) {
                Some([f, "*", name, ..]) => {
                    i += 3;
                    let factor = number(f).ok_or_else(|| bad(format!("{f:?} is not a number")))?;
                    Term { factor, row: Some(row_name(name).map_err(bad)?) }
                }
                Some([word, ..]) => {
                    i += 1;
                    match number(word) {
                        Some(v) => Term { factor: v, row: None },
                        None => Term { factor: 1.0, row: Some(row_name(word).map_err(bad)?) },
                    }
                }
                _ => return Err(bad("a number or a row's name is missing".into())),
            };
            terms.push(Term { factor: sign * term.factor, ..term });
            match tokens.get(i) {
                None => break,
                Some(&"+") => sign = 1.0,
                Some(&"-") => sign = -1.0,
                Some(other) => return Err(bad(format!("{other:?}: join terms with ` + ` or ` - `"))),
            }
            i += 1;
        }
        Ok(Expectation { op, rhs: Rhs { terms }, tolerance })
    }

    /// The rows this one is compared with.
    pub fn references(&self) -> impl Iterator<Item = &str> {
        self.rhs.references()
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
                Op::Eq => (measured - rhs).abs() <= self.tolerance.unwrap_or(0.0),
            }
    }
}

fn number(s: &str) -> Option<f64> {
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

fn row_name(s: &str) -> Result<String, String> {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        Ok(s.to_string())
    } else {
        Err(format!("{s:?} is neither a number nor a row's name"))
    }
}

/// A number as a table would write it: 0.25, 120, 1e-9.
fn show(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e6) { format!("{v:e}") } else { format!("{v}") }
}

impl fmt::Display for Rhs {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, t) in self.terms.iter().enumerate() {
            let magnitude = if k == 0 { t.factor } else { t.factor.abs() };
            if k > 0 {
                f.write_str(if t.factor < 0.0 { " − " } else { " + " })?;
            }
            match &t.row {
                None => f.write_str(&show(magnitude))?,
                Some(name) if magnitude == 1.0 => write!(f, "{name}")?,
                Some(name) if magnitude == -1.0 => write!(f, "−{name}")?,
                Some(name) => write!(f, "{} × {name}", show(magnitude))?,
            }
        }
        Ok(())
    }
}

impl fmt::Display for Expectation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {}", self.op.symbol(), self.rhs)?;
        match self.tolerance {
            Some(t) => write!(f, " ± {}", show(t)),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn value(e: &Expectation, rows: &[(&str, f64)]) -> Option<f64> {
        e.rhs.value(|name| rows.iter().find(|(n, _)| *n == name).map(|(_, v)| *v))
    }

    #[test]
    fn relations_parse_against_numbers_and_rows() {
        let e = Expectation::parse("< 0.25").unwrap();
        assert_eq!(e.rhs.terms, [Term { factor: 0.25, row: None }]);
        assert_eq!(value(&e, &[]), Some(0.25));
        assert!(e.holds(0.2, 0.25) && !e.holds(0.25, 0.25) && !e.holds(f64::NAN, 0.25));
        assert_eq!(Expectation::parse(">=50").unwrap().op, Op::Ge);
        assert!(Expectation::parse("= 0.95").unwrap().holds(0.95, 0.95));
        let e = Expectation::parse("> 5 * rms_first").unwrap();
        assert_eq!(e.rhs.single_row(), Some((5.0, "rms_first")));
        assert_eq!(e.references().collect::<Vec<_>>(), ["rms_first"]);
        assert_eq!(value(&e, &[("rms_first", 0.2)]), Some(1.0));
        assert_eq!(value(&e, &[]), None, "a row without a value");
        assert_eq!(e.to_string(), "> 5 × rms_first");
        assert_eq!(Expectation::parse("< iae_tc2").unwrap().to_string(), "< iae_tc2");
        for bad in ["0.25", "< ", "< 2 * ", "<< 1", "< a-b", "~ 1", "< 1 +", "< 1 2", "< 1 ± 0.1", "= 1 ± x"] {
            assert!(Expectation::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn sums_of_rows_and_tolerances() {
        // The worst dip, at least 3 below where it settled; half of it taken back.
        let e = Expectation::parse("< y_settled - 3").unwrap();
        assert_eq!(value(&e, &[("y_settled", 37.3)]), Some(37.3 - 3.0));
        assert_eq!(e.to_string(), "< y_settled − 3");
        let e = Expectation::parse("> 0.5 * y_worst + 0.5*y_settled").unwrap();
        assert_eq!(value(&e, &[("y_worst", 31.0), ("y_settled", 37.0)]), Some(34.0));
        assert_eq!(e.to_string(), "> 0.5 × y_worst + 0.5 × y_settled");
        assert_eq!(Expectation::parse("> -2 * a - b").unwrap().to_string(), "> -2 × a − b");
        let e = Expectation::parse("= -0.745 ± 0.1").unwrap();
        assert_eq!(e.to_string(), "= -0.745 ± 0.1");
        assert_eq!(Expectation::parse("< 1e-9").unwrap().to_string(), "< 1e-9");
        assert!(e.holds(-0.7, -0.745) && e.holds(-0.845, -0.745) && !e.holds(-0.6, -0.745));
    }
}
