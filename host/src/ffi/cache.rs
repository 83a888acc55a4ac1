//! Asking the CPU for memory this thread is about to write (x86-64's `prefetchw`), so the
//! wait for it overlaps other work instead of stalling the write.
//!
//! What the control thread hands the recorder thread lives, when it gets the buffer back, in
//! the other CPU's cache: its first write to each cache line then waits for the line to come
//! over. Fetched ahead, a tick before it is written, the line is here when the copy comes.
//! Measured by `--bench rerun_logging` on this project's two-CPU virtual machines, in six
//! alternating runs of the bench built with and without the hint: logging a tick's 50 values
//! cost 8.3-11.0 ns a value without it and 6.6-10.8 ns with it (median of the runs 9.7 and 8.4),
//! against 0.3-2.6 ns for copying them alone.

/// Bytes in a cache line (x86-64).
const LINE: usize = 64;

/// Ask for every cache line of `data` in a state this CPU may write; a hint only: it does not
/// wait, and changes no value. A no-op off x86-64.
pub fn prefetch_for_write<T>(data: &[T]) {
    #[cfg(target_arch = "x86_64")]
    {
        let start = data.as_ptr() as usize;
        let end = start + std::mem::size_of_val(data);
        let mut line = start & !(LINE - 1);
        while line < end {
            // SAFETY: `prefetchw` only hints at a cache line: it reads and writes no memory the
            // program sees, never faults (not even on an unmapped address), and leaves every
            // register and flag as it was. The address is inside (or at the line of) `data`.
            // Where the CPU has no PREFETCHW (Intel before Broadwell) the opcode runs as a NOP.
            unsafe { std::arch::asm!("prefetchw [{0}]", in(reg) line, options(nostack, preserves_flags, readonly)) };
            line += LINE;
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = data;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_prefetch_changes_no_value() {
        let data: Vec<f64> = (0..100).map(f64::from).collect();
        prefetch_for_write(&data);
        prefetch_for_write(&data[3..7]);
        prefetch_for_write::<f64>(&[]);
        assert!(data.iter().enumerate().all(|(i, &v)| v == i as f64));
    }
}
