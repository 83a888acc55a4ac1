//! Modbus RTU on a serial line, the parts that run nothing: what process I/O
//! ([`crate::io`]) and its settings ([`crate::settings::serial`]) are made of.
//!
//! - [`scaling`]: raw counts ↔ engineering units, output limits.
//! - [`protocol`]: one request's frame and its reply's meaning (via `rmodbus`),
//!   [`protocol::Fault`].
//! - [`line`](mod@line): a serial line's settings; opening a port, reading one frame by a deadline.
//! - [`plan`]: which requests a cycle makes; [`timing`]: how long a faulty one takes.

pub mod line;
pub mod plan;
pub mod protocol;
pub mod scaling;
pub mod timing;
