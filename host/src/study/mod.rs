//! Studies: a config run several times on simulated time with some parameters varied, each run
//! reduced to numbers, the whole to a table (`multicon study ...`). The computations are library
//! functions so reports (and tests) can call them.
//!
//! - [`prediction`]: the MKFP's prediction error against the model delay and R2/R1 (thesis
//!   section 4.2.4, Fig. 4.6).

pub mod prediction;
