//! Process I/O over serial lines (thesis section 5.5.2: the Opto-22 on an RS-422 line, served
//! by the `opto_drv` task), here as Modbus RTU. See docs/serial.md.
//!
//! The host's side, bottom up:
//! - [`scaling`]: raw counts ↔ engineering units, output limits.
//! - [`modbus`]: one request's frame and its reply's meaning (via `rmodbus`), [`modbus::Fault`].
//! - [`serial`]: opening a port, reading one frame by a deadline.
//! - [`client`]: one transaction on a port, within a time-out.
//! - [`plan`]: which requests a cycle makes; [`backoff`]: when to reopen a lost port.
//! - [`settings`]: the `[[serial]]` sections, checked; [`driver`]: the engine [`crate::engine::Driver`].
//!
//! The emulated device's side (`multicon emulate csth`): [`slave`] (the Modbus slave's
//! framing), [`plant`] (the csth model and the register map), [`faults`] (injected on
//! command), [`pty`] (a pseudo-terminal pair at a fixed path), [`emulator`] (the serving loop),
//! [`command`] (its command line).

pub mod backoff;
pub mod client;
pub mod command;
pub mod driver;
pub mod emulator;
pub mod faults;
pub mod modbus;
pub mod plan;
pub mod plant;
pub mod pty;
pub mod scaling;
pub mod serial;
pub mod settings;
pub mod slave;
