//! A signal a claim measures or a chart draws: a recorded column, or a sum and difference of
//! columns, each possibly shifted in time: `y`, `y - sp`, `y_pred - y@+7` (y seven samples
//! later: a prediction made at t against the output it predicts).

use super::run::Recording;
use std::fmt;

/// One term: ± a column, read `shift` samples later (earlier when negative).
#[derive(Debug, Clone, PartialEq)]
struct Term {
    sign: f64,
    column: String,
    shift: i64,
}

/// A parsed signal expression.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    text: String,
    terms: Vec<Term>,
}

impl Signal {
    /// Parse `column [± column]...`, each column optionally `@+k` or `@-k`; operators stand
    /// between spaces (column names hold dots and brackets: `smith.kf`, `u_f[0]`).
    pub fn parse(text: &str) -> Result<Signal, String> {
        let words: Vec<&str> = text.split_whitespace().collect();
        if words.is_empty() || words.len().is_multiple_of(2) {
            return Err(format!("signal {text:?}: write `column`, or columns joined by ` - ` or ` + `"));
        }
        let mut terms = Vec::new();
        for (i, word) in words.iter().enumerate().step_by(2) {
            let sign = match i.checked_sub(1).map(|j| words[j]) {
                None | Some("+") => 1.0,
                Some("-") => -1.0,
                Some(op) => return Err(format!("signal {text:?}: {op:?} is not + or -")),
            };
            let (column, shift) = match word.split_once('@') {
                Some((column, shift)) => (
                    column,
                    shift.parse::<i64>().map_err(|_| format!("signal {text:?}: shift {shift:?} is not +k or -k"))?,
                ),
                None => (*word, 0),
            };
            if column.is_empty() || column.contains(['+', '-', '*', '/', '@']) {
                return Err(format!("signal {text:?}: {column:?} is not a column name"));
            }
            terms.push(Term { sign, column: column.to_string(), shift });
        }
        Ok(Signal { text: words.join(" "), terms })
    }

    /// The recorded column, when the signal is one column unshifted (what a chart test can
    /// compare pixel for pixel with the historian's file).
    pub fn column(&self) -> Option<&str> {
        match self.terms.as_slice() {
            [Term { sign, column, shift: 0 }] if *sign == 1.0 => Some(column),
            _ => None,
        }
    }

    /// The columns the signal reads.
    pub fn columns(&self) -> impl Iterator<Item = &str> {
        self.terms.iter().map(|t| t.column.as_str())
    }

    /// The signal over rows `from..to` of a recording: the terms must exist, share one unit (or
    /// declare none), and their shifted reads stay inside the recording.
    pub fn evaluate(&self, recording: &Recording, from: usize, to: usize) -> Result<Vec<f64>, String> {
        let rows = recording.table.rows.len();
        let mut out = vec![0.0; to.saturating_sub(from)];
        for term in &self.terms {
            let values = recording.column(&term.column)?;
            let (first, last) = (from as i64 + term.shift, to as i64 - 1 + term.shift);
            if first < 0 || last >= rows as i64 || to > rows {
                return Err(format!(
                    "signal {}: rows {from}..{to}{} reach outside the run's {rows} rows",
                    self.text,
                    if term.shift == 0 { String::new() } else { format!(" of {}@{:+}", term.column, term.shift) }
                ));
            }
            for (k, o) in out.iter_mut().enumerate() {
                *o += term.sign * values[(from as i64 + k as i64 + term.shift) as usize];
            }
        }
        Ok(out)
    }

    /// The unit the recording's ports declare for the signal's columns ("" when none does).
    pub fn unit(&self, recording: &Recording) -> Result<String, String> {
        let mut unit = String::new();
        for column in self.columns() {
            let u = recording.unit(column);
            if !u.is_empty() && !unit.is_empty() && u != unit {
                return Err(format!("signal {}: mixes {unit} and {u} ({column})", self.text));
            }
            if !u.is_empty() {
                unit = u.to_string();
            }
        }
        Ok(unit)
    }
}

impl fmt::Display for Signal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::historian::Table;

    fn recording() -> Recording {
        let table = Table::parse("t,y,sp,valve\n0,1,0.5,50\n8,2,0.5,51\n16,4,1,52\n24,8,1,53\n").unwrap();
        let units = [("y", "degC"), ("valve", "%")].map(|(c, u)| (c.to_string(), u.to_string())).into();
        Recording::from_table("main", table, units, 8.0)
    }

    #[test]
    fn expressions_add_and_subtract_shifted_columns() {
        let r = recording();
        let e = Signal::parse("y - sp").unwrap();
        assert_eq!(e.evaluate(&r, 0, 4).unwrap(), [0.5, 1.5, 3.0, 7.0]);
        assert_eq!(e.column(), None);
        assert_eq!(e.unit(&r).unwrap(), "degC", "sp declares no unit");
        // y one sample later, minus y: the forward difference.
        let d = Signal::parse("y@+1 - y").unwrap();
        assert_eq!(d.evaluate(&r, 0, 3).unwrap(), [1.0, 2.0, 4.0]);
        assert!(d.evaluate(&r, 0, 4).unwrap_err().contains("reach outside the run's 4 rows"));
        assert_eq!(Signal::parse("valve").unwrap().column(), Some("valve"));
        assert!(Signal::parse("y + valve").unwrap().unit(&r).unwrap_err().contains("mixes degC and %"));
        assert!(Signal::parse("yy").unwrap().evaluate(&r, 0, 1).unwrap_err().contains("no column 'yy'"));
        for bad in ["", "y -", "y * sp", "y-sp", "y@x", "@1"] {
            assert!(Signal::parse(bad).is_err(), "{bad}");
        }
    }
}
