//! The Modified Kalman Filter Predictor (MKFP) of the thesis's chapter 4: the state-space model
//! of eqs. 4.2.14–4.2.15 with the integrating disturbance state x0 ([`MkfpModel`]), the
//! time-varying and the steady-state Kalman filter on it ([`Mkfp`]), the innovations polynomial
//! C' and the residual filters G_f of Appendix 1 ([`ResidualFilter`]), and a dense reference of
//! the same filter step ([`DenseMkfp`]).
//!
//! Conventions (docs/adaptive.md): u(t) = U(t−1), the model is A y = z^-d̂ B u, so the filter's
//! time update at tick t uses the input read at t. Every step is O(N²) in the number of states
//! N = n + d̂ + 1, because Φ has O(1) non-zero entries per row (section 4.5.2).

mod dense;
mod filter;
mod innovations;
mod model;
mod ud;

pub use dense::DenseMkfp;
pub use filter::{Mkfp, MkfpFault};
pub use innovations::{ResidualFilter, a_delta, innovations_len, innovations_polynomial};
pub use model::MkfpModel;

#[cfg(test)]
mod tests;
