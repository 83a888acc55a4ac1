//! The one error type of this crate.
//!
//! Every fallible constructor or setter returns [`ControlError`], so callers
//! (the host's config loader, ACT plugins) can report a precise reason for
//! rejecting a model instead of silently running a filter that would produce
//! NaN or divide by zero in the real-time loop.

use thiserror::Error;

/// Why a control-math object could not be built or updated.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ControlError {
    /// A coefficient vector that must have at least one entry was empty.
    #[error("{what} coefficient vector is empty")]
    EmptyCoefficients {
        /// Which vector (e.g. "numerator", "denominator").
        what: &'static str,
    },
    /// The leading denominator coefficient (`den[0]` in z^-1, or the highest
    /// power of s for continuous models) is zero, so the model is not causal
    /// / cannot be normalised.
    #[error("leading denominator coefficient is zero; the model cannot be normalised")]
    ZeroLeadingDenominator,
    /// A coefficient or parameter is NaN or infinite.
    #[error("{what}[{index}] = {value} is not finite")]
    NonFinite {
        /// Which vector or parameter.
        what: &'static str,
        /// Position in the vector (0 for scalars).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A saved state does not fit this filter.
    #[error("state has length {got}, but this filter needs {expected}")]
    StateLength {
        /// Required length.
        expected: usize,
        /// Supplied length.
        got: usize,
    },
    /// A scalar parameter is outside its allowed range.
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What was expected.
        reason: &'static str,
    },
    /// A continuous transfer function is improper (numerator degree larger
    /// than denominator degree) and has no state-space realisation.
    #[error("improper transfer function: numerator degree {num_degree} > denominator degree {den_degree}")]
    Improper {
        /// Degree of the numerator in s.
        num_degree: usize,
        /// Degree of the denominator in s.
        den_degree: usize,
    },
    /// New coefficients for a running filter whose orders differ from its own.
    #[error(
        "the order of num and den is fixed once created: {num} and {den} coefficients, got {got_num} and {got_den}"
    )]
    OrderChanged {
        /// The filter's numerator length.
        num: usize,
        /// The filter's denominator length.
        den: usize,
        /// The new numerator's length.
        got_num: usize,
        /// The new denominator's length.
        got_den: usize,
    },
    /// A model would need more memory than an instance may allocate
    /// (`multicon_sdk::limits::MAX_INSTANCE_BYTES`): the message says what and how much.
    #[error("{0}")]
    TooLarge(String),
    /// A continuous model of higher order than [`MAX_CONTINUOUS_ORDER`](crate::MAX_CONTINUOUS_ORDER).
    #[error(
        "a continuous model of order {order} (den has {} coefficients): the exact ZOH supports order {max} at most",
        order + 1
    )]
    OrderTooHigh {
        /// The model's order (degree of the denominator in s).
        order: usize,
        /// The highest order supported.
        max: usize,
    },
    /// A multistep controller's output horizon ends before the input has any effect: the step
    /// response is zero at every point of N1..N2.
    #[error(
        "the output horizon N1..N2 = {n1}..{n2} sees no effect of the input (the step response is zero up to N2): N2 must exceed the model's delay"
    )]
    NoInputEffect {
        /// First point of the output horizon.
        n1: usize,
        /// Last point of the output horizon.
        n2: usize,
    },
    /// With no move weight, a move of the control horizon changes the predicted outputs in no way
    /// the earlier moves cannot, so the cost has no unique minimum.
    #[error(
        "move {index} of the control horizon (Nu = {nu}) has no effect of its own on the predicted outputs: shorten nu, lengthen n2, or weight the moves (gamma_u > 0)"
    )]
    IndistinctMoves {
        /// The move (1-based) at which the moves' effects become dependent.
        index: usize,
        /// The control horizon.
        nu: usize,
    },
    /// A numerical routine (eigenvalues, matrix exponential, root bracketing)
    /// did not produce a usable result.
    #[error("numerical failure: {0}")]
    Numerical(&'static str),
}

/// Check that every value of `v` is finite, naming the vector in the error.
pub(crate) fn check_finite(what: &'static str, v: &[f64]) -> Result<(), ControlError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(ControlError::NonFinite { what, index, value: v[index] }),
        None => Ok(()),
    }
}
