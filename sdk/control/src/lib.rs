//! Control mathematics shared by the Multicon host and ACT plugins.
//!
//! * [`Filter`] — real-time difference-equation filter (used by the `tf` ACT);
//!   allocation-free and deterministic step; [`Coefficients`] as a user gave them.
//! * [`poly`] — polynomial helpers (ascending / descending conventions).
//! * [`diophantine`] — `C = E D + z^-k F`, the identity behind every k-step predictor.
//! * [`augmented`] — RAC's augmented process Z = P Y + Q U(t−k), its controller orders and the
//!   locus of its zeros as Q = λΔ grows (thesis sections 3.4, 3.5).
//! * [`ProjectionEstimator`] — the normalised projection estimator with dead-zone (section 3.3).
//! * [`DiscreteTf`] — `z^-d N(z^-1)/D(z^-1)`: frequency response, poles, zeros.
//! * [`ContinuousTf`], [`fopdt`], [`sopdt`] — exact ZOH discretization with
//!   fractional dead time (modified z-transform).
//! * [`stability_margins`] — gain, phase and delay margins of a discrete loop.
//! * [`step_response`] — the step-response coefficients of the adaptive ACTs' model (MAPC, GPC).
//! * [`MultistepLaw`] — the receding-horizon law of MAPC and GPC (eq. 4.4.12), on a [`Horizon`].
//! * [`CarimaPredictor`] — GPC's free response from the CARIMA model with the T-filter.
//! * [`SetpointTrajectory`] — the filtered setpoint w = z^-lag R_n/R_d sp and its projection.
//! * [`estimation`] — recursive least squares (UDU or plain) with forgetting policies, trace
//!   bound, normalisation, dead-zone, outlier guard and faults; the CARIMA estimator of `rls`.
//! * [`identify`] — a limit cycle's fundamental, a FOPDT fitted to a step response.
//! * [`tuning`] — PID tuning rules (Ziegler–Nichols, Cohen–Coon, SIMC, AMIGO) and the relay's
//!   ultimate gain, gains in the `pid` ACT's parallel form.
//! * [`MeasurementNoise`] — seeded, reproducible white noise for simulated plants.
//! * [`performance`] — figures of merit of a recorded loop (IAE, overshoot, decay ratio, ...).
//! * [`riccati`] — the discrete algebraic Riccati equation (doubling algorithm, checked answer).
//! * [`mkfp`] — the Modified Kalman Filter Predictor: model, filter, innovations model, G_f.

#![forbid(unsafe_code)]
// Every public item is documented, as in multicon-sdk.
#![deny(missing_docs)]
// `!(x > 0.0)` is how a NaN is refused along with the values out of range; and the matrix code
// indexes rows and columns by number, as the equations it follows do.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod augmented;
mod c2d;
mod carima;
mod coefficients;
mod diophantine;
mod error;
pub mod estimation;
mod filter;
pub mod identify;
mod linalg;
mod margins;
pub mod mkfp;
mod multistep;
mod noise;
pub mod performance;
pub mod poly;
mod projection;
mod response;
pub mod riccati;
mod tf;
mod trajectory;
pub mod tuning;

pub use c2d::{ContinuousTf, MAX_CONTINUOUS_ORDER, fopdt, sopdt, split_dead_time};
pub use carima::{CarimaPredictor, t_filter_residual};
pub use coefficients::{Coefficients, Polynomial};
pub use diophantine::{Diophantine, LongDivision, diophantine};
pub use error::ControlError;
pub use filter::Filter;
pub use margins::{GainCrossover, MarginOptions, Margins, PhaseCrossover, stability_margins, stability_margins_with};
pub use multistep::{Horizon, MultistepLaw};
pub use nalgebra::Complex;
pub use noise::MeasurementNoise;
pub use projection::{DeadZone, Guard, ProjectionEstimator, Update, dead_zone_for_fractional_error};
pub use response::step_response;
pub use riccati::{Dare, solve_dare};
pub use tf::{DiscreteTf, FreqPoint, log_frequency_grid};
pub use trajectory::SetpointTrajectory;
