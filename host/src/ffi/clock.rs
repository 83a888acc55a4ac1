//! The monotonic clock and absolute-deadline sleep (`clock_nanosleep` with `TIMER_ABSTIME`).
//!
//! Sleeping to an absolute deadline, rather than for a period from "now", keeps a loop's ticks
//! on a fixed grid: a late wake-up delays one tick, it does not shift every later one.

/// Nanoseconds on `CLOCK_MONOTONIC`.
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    debug_assert_eq!(rc, 0);
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleep until `deadline_ns` on `CLOCK_MONOTONIC`. Returns early (false) if a signal
/// interrupted the sleep, so the caller can look at its stop flag.
pub fn sleep_until_ns(deadline_ns: u64) -> bool {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: `ts` is a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
    let rc = unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
    rc == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sleeps_reach_their_deadline() {
        let deadline = now_ns() + 2_000_000;
        while !sleep_until_ns(deadline) {}
        assert!(now_ns() >= deadline);
        // A deadline in the past returns at once.
        assert!(sleep_until_ns(now_ns() - 1_000));
    }
}
