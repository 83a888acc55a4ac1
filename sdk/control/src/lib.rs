//! Control mathematics shared by the Multicon host and ACT plugins.
//!
//! * [`Filter`] — real-time difference-equation filter (used by the `tf` ACT);
//!   allocation-free and deterministic step; [`Coefficients`] as a user gave them.
//! * [`poly`] — polynomial helpers (ascending / descending conventions).
//! * [`diophantine`] — `C = E D + z^-k F`, the identity behind every k-step predictor.
//! * [`DiscreteTf`] — `z^-d N(z^-1)/D(z^-1)`: frequency response, poles, zeros.
//! * [`ContinuousTf`], [`fopdt`], [`sopdt`] — exact ZOH discretization with
//!   fractional dead time (modified z-transform).
//! * [`stability_margins`] — gain, phase and delay margins of a discrete loop.
//! * [`step_response`] — the step-response coefficients of the adaptive ACTs' model (MAPC, GPC).
//! * [`MeasurementNoise`] — seeded, reproducible white noise for simulated plants.

#![forbid(unsafe_code)]

mod c2d;
mod coefficients;
mod diophantine;
mod error;
mod filter;
mod margins;
mod noise;
pub mod poly;
mod response;
mod tf;

pub use c2d::{ContinuousTf, MAX_CONTINUOUS_ORDER, fopdt, sopdt, split_dead_time};
pub use coefficients::{Coefficients, Polynomial};
pub use diophantine::{Diophantine, LongDivision, diophantine};
pub use error::ControlError;
pub use filter::Filter;
pub use margins::{GainCrossover, MarginOptions, Margins, PhaseCrossover, stability_margins, stability_margins_with};
pub use nalgebra::Complex;
pub use noise::MeasurementNoise;
pub use response::step_response;
pub use tf::{DiscreteTf, FreqPoint, log_frequency_grid};
