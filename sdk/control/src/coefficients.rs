//! A rational filter's coefficients as the user gave them, for plugins whose `num` and `den`
//! parameters change one at a time on line.
//!
//! [`Filter`](crate::Filter) keeps its coefficients divided by `den[0]`, so the half that did not
//! change cannot be read back from it: with `den = [2, -1]`, a new `num = [3]` means 3/(2 - z^-1),
//! not 3/(1 - 0.5 z^-1).

/// Which polynomial of N(z^-1)/D(z^-1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Polynomial {
    /// The numerator N.
    Num,
    /// The denominator D.
    Den,
}

/// Numerator and denominator in ascending powers of z^-1, as given.
#[derive(Debug, Clone, PartialEq)]
pub struct Coefficients {
    /// N(z^-1), ascending powers of z^-1.
    pub num: Vec<f64>,
    /// D(z^-1), ascending powers of z^-1.
    pub den: Vec<f64>,
}

impl Coefficients {
    /// The coefficients as given.
    pub fn new(num: &[f64], den: &[f64]) -> Coefficients {
        Coefficients { num: num.to_vec(), den: den.to_vec() }
    }

    /// These coefficients with one polynomial replaced by `value`.
    pub fn replacing(&self, which: Polynomial, value: &[f64]) -> Coefficients {
        match which {
            Polynomial::Num => Coefficients::new(value, &self.den),
            Polynomial::Den => Coefficients::new(&self.num, value),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_polynomial_is_replaced_and_the_other_kept_as_given() {
        let c = Coefficients::new(&[1.0], &[2.0, -1.0]);
        assert_eq!(c.replacing(Polynomial::Num, &[3.0]), Coefficients::new(&[3.0], &[2.0, -1.0]));
        assert_eq!(c.replacing(Polynomial::Den, &[4.0, 1.0]), Coefficients::new(&[1.0], &[4.0, 1.0]));
    }
}
