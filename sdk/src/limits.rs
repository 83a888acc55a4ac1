//! What an instance may ask for: the ABI's bounds ([`MC_MAX_PORT_VALUES`],
//! [`MC_MAX_INSTANCE_BYTES`]) with checks that say which value needs how much, so that a config
//! value such as a delay of 10^12 samples or a period of 1 ns is refused with a reason instead
//! of aborting the process on an allocation that cannot succeed.
//!
//! A plugin checks every buffer it sizes from its parameters or its period before allocating
//! it, with [`check_values`] (or [`check_bytes`]); `multicon_control`'s constructors check
//! theirs.
//!
//! [`MC_MAX_PORT_VALUES`]: crate::abi::MC_MAX_PORT_VALUES
//! [`MC_MAX_INSTANCE_BYTES`]: crate::abi::MC_MAX_INSTANCE_BYTES

use crate::abi;

/// The most numbers one value of a port may hold.
pub const MAX_PORT_VALUES: usize = abi::MC_MAX_PORT_VALUES as usize;
/// The most memory, in bytes, an instance may size from its parameters and its period.
pub const MAX_INSTANCE_BYTES: usize = abi::MC_MAX_INSTANCE_BYTES as usize;
/// [`MAX_INSTANCE_BYTES`] in `f64`s.
pub const MAX_INSTANCE_VALUES: usize = MAX_INSTANCE_BYTES / size_of::<f64>();

/// `Ok` when `count` numbers (`f64`) for `what` fit in what an instance may allocate; the error
/// says how much it would take.
pub fn check_values(what: &str, count: usize) -> Result<(), String> {
    check_bytes(what, count.saturating_mul(size_of::<f64>()))
}

/// `Ok` when `bytes` for `what` fit in what an instance may allocate.
pub fn check_bytes(what: &str, bytes: usize) -> Result<(), String> {
    if bytes <= MAX_INSTANCE_BYTES {
        return Ok(());
    }
    Err(format!(
        "{what} needs {}, more than an instance may allocate ({} MiB)",
        describe_bytes(bytes),
        MAX_INSTANCE_BYTES >> 20
    ))
}

/// A size for messages: "8.0 TB", "240 MiB".
fn describe_bytes(bytes: usize) -> String {
    let b = bytes as f64;
    if b >= 1e12 {
        format!("{:.1} TB", b / 1e12)
    } else if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else {
        format!("{:.0} MiB", b / (1u64 << 20) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_within_the_limit_pass_and_larger_ones_say_how_much() {
        assert!(check_values("a delay line", MAX_INSTANCE_VALUES).is_ok());
        let e = check_values("a delay line of 10^12 samples", 1_000_000_000_000).unwrap_err();
        assert_eq!(e, "a delay line of 10^12 samples needs 8.0 TB, more than an instance may allocate (64 MiB)");
        assert!(check_values("x", usize::MAX).unwrap_err().contains("needs"), "no overflow");
        assert!(check_bytes("a table", MAX_INSTANCE_BYTES + 1).unwrap_err().contains("64 MiB"));
    }
}
