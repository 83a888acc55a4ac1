//! The Multicon SDK: the stable C ABI ([`abi`]) between the host and ACT plugins, and a safe Rust
//! API on top of it.
//!
//! A Rust plugin describes its ports in a `const` table of [`PortSpec`]s, names the indices its
//! step uses with [`port`] (checked when the plugin compiles), implements [`Act`], and calls
//! [`export_act!`] once. [`harness::Harness`] steps it in unit tests exactly as the host does.
//! `multicon new plugin NAME` writes such a crate, with tests and a config, to start from; the
//! tutorial is `docs/tutorial.md`, the ABI's versioning rules `docs/abi.md`. A C plugin
//! includes `include/multicon.h` and fills in the same descriptor by hand (see `plugins/c-gain`,
//! or `multicon new plugin NAME --lang c`).
//!
//! ```
//! use multicon_sdk::{Act, Log, Params, PluginInfo, PortSpec, Role, Shape, StepContext, port};
//!
//! const PORTS: &[PortSpec] = &[
//!     PortSpec::input("u", Shape::scalar()),
//!     PortSpec::output("y", Shape::scalar()),
//!     PortSpec::parameter("k", Shape::scalar()).default(&[1.0]).range(-10.0, 10.0),
//! ];
//! const IN_U: usize = port(PORTS, Role::Input, "u");
//! const OUT_Y: usize = port(PORTS, Role::Output, "y");
//!
//! pub struct Gain { k: f64 }
//!
//! impl Act for Gain {
//!     const INFO: PluginInfo = PluginInfo { name: "gain", version: "1.0.0", description: "y = k u", ports: PORTS };
//!     fn create(params: &Params<'_>, _log: &Log<'_>) -> Result<Self, String> {
//!         Ok(Gain { k: params.scalar("k")? })
//!     }
//!     fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
//!         let y = self.k * ctx.scalar(IN_U);
//!         ctx.set(OUT_Y, y);
//!         Ok(())
//!     }
//! }
//! multicon_sdk::export_act!(Gain);
//! ```

#![deny(missing_docs)]

pub mod abi;
mod act;
pub mod harness;
pub mod limits;
pub mod raw;
mod value;

pub use act::{
    Act, Log, Params, PluginInfo, PortSpec, Role, StepContext, assert_unique_names, default_shape, port, raw_slice,
    table_index,
};
pub use value::{
    Kind, Mode, ModelOutput, Shape, TfRef, ValueRef, state_from_bytes, state_to_bytes, transfer_function_data,
};

/// Export `$ty` (an [`Act`]) as this library's plugin: defines the one C symbol,
/// `multicon_plugin_descriptor`, checked at compile time against [`abi::McDescriptorFn`].
#[macro_export]
macro_rules! export_act {
    ($ty:ty) => {
        /// The plugin's descriptor, built once and kept for the life of the library.
        #[unsafe(no_mangle)]
        pub extern "C" fn multicon_plugin_descriptor() -> *const $crate::abi::McPluginDescriptor {
            static DESCRIPTOR: ::std::sync::OnceLock<$crate::raw::DescriptorHolder> = ::std::sync::OnceLock::new();
            DESCRIPTOR.get_or_init($crate::raw::DescriptorHolder::new::<$ty>).as_ptr()
        }
        const _: $crate::abi::McDescriptorFn = multicon_plugin_descriptor;
    };
}
