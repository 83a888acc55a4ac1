//! The monotonic clock and absolute-deadline sleep (`clock_nanosleep` with `TIMER_ABSTIME`),
//! and a stopwatch for how long a tick takes ([`Stamp`]).
//!
//! Sleeping to an absolute deadline, rather than for a period from "now", keeps a loop's ticks
//! on a fixed grid: a late wake-up delays one tick, it does not shift every later one.
//!
//! A tick is timed from a stamp at its start to one at its end. On this project's virtual
//! machines a `CLOCK_MONOTONIC` read costs 40-60 ns, the CPU's time-stamp counter 10-25 ns;
//! a tick of ten trivial steps (20 ns each) spent a quarter of its time reading the clock. So a
//! stamp is the counter where it runs at one rate on every CPU and the kernel itself keeps time
//! with it (x86-64 with `constant_tsc` and `nonstop_tsc`, clock source `tsc`), converted to
//! nanoseconds at a rate measured against `CLOCK_MONOTONIC` once per process (2 ms, longer on
//! a busy machine, to an error below 1e-4); anywhere else it
//! is `CLOCK_MONOTONIC`. Deadlines and lateness stay on `CLOCK_MONOTONIC`.

use std::sync::OnceLock;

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

/// A point in time for measuring how long something took: [`Stamp::ns_since`] an earlier one.
#[derive(Clone, Copy, Debug)]
pub struct Stamp(u64);

impl Stamp {
    pub fn now() -> Stamp {
        match counter() {
            Some(_) => Stamp(read_counter()),
            None => Stamp(now_ns()),
        }
    }

    /// Nanoseconds from `earlier` to this stamp (0 if `earlier` is later).
    pub fn ns_since(self, earlier: Stamp) -> u64 {
        let delta = self.0.saturating_sub(earlier.0);
        match counter() {
            Some(rate) => ((u128::from(delta) * u128::from(rate.ns_per_count_q32)) >> 32) as u64,
            None => delta,
        }
    }
}

/// The time-stamp counter's rate: nanoseconds per count, as a 32.32 fixed-point number.
#[derive(Clone, Copy, Debug)]
struct CounterRate {
    ns_per_count_q32: u64,
}

/// The counter's rate if stamps use it, measured on first use.
fn counter() -> Option<CounterRate> {
    static RATE: OnceLock<Option<CounterRate>> = OnceLock::new();
    *RATE.get_or_init(|| counter_is_steady().then(measure_rate).flatten())
}

/// Whether the time-stamp counter runs at one rate on every CPU, in every power state, and is
/// what the kernel keeps time with (it switches away from a counter it found unreliable).
fn counter_is_steady() -> bool {
    if !cfg!(target_arch = "x86_64") {
        return false;
    }
    let source = std::fs::read_to_string("/sys/devices/system/clocksource/clocksource0/current_clocksource");
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let flags = cpuinfo.lines().find(|l| l.starts_with("flags")).unwrap_or("");
    let has = |flag: &str| flags.split_whitespace().any(|f| f == flag);
    source.is_ok_and(|s| s.trim() == "tsc") && has("constant_tsc") && has("nonstop_tsc")
}

/// The largest error of the measured rate a stamp accepts (relative); the stamps' test allows
/// ten times as much.
const RATE_ERROR: f64 = 1e-4;

/// Nanoseconds per count, from counter and clock read together at least 2 ms apart. Each
/// pair is the counter read between two clock reads, the closest of 16, and is off by at most
/// half their spread: the interval grows (to 100 ms at most) until the two pairs' error is
/// below [`RATE_ERROR`] of it, so a thread preempted while pairing (a busy machine) costs a
/// longer measurement, not a wrong rate. None (stamps use the clock) if it never is.
fn measure_rate() -> Option<CounterRate> {
    let pair = || {
        (0..16)
            .map(|_| {
                let before = now_ns();
                let count = read_counter();
                let after = now_ns();
                (after - before, before + (after - before) / 2, count)
            })
            .min_by_key(|&(spread, ..)| spread)
            .expect("16 readings")
    };
    let (spread0, ns0, count0) = pair();
    let mut wait_until = ns0 + 2_000_000;
    loop {
        while now_ns() < wait_until {
            std::hint::spin_loop();
        }
        let (spread1, ns1, count1) = pair();
        let error = (spread0 + spread1) as f64 / 2.0 / (ns1 - ns0) as f64;
        if error <= RATE_ERROR {
            let counts = count1.checked_sub(count0).filter(|&c| c > 0)?;
            let ns_per_count_q32 = ((u128::from(ns1 - ns0) << 32) / u128::from(counts)) as u64;
            return Some(CounterRate { ns_per_count_q32 });
        }
        if ns1 - ns0 >= 100_000_000 {
            return None;
        }
        wait_until = ns1 + 2_000_000;
    }
}

#[cfg(target_arch = "x86_64")]
fn read_counter() -> u64 {
    // SAFETY: RDTSC reads the time-stamp counter; it touches no memory. Stamps use it only
    // where /proc/cpuinfo lists the CPU's counter (x86-64 always has one).
    unsafe { std::arch::x86_64::_rdtsc() }
}

#[cfg(not(target_arch = "x86_64"))]
fn read_counter() -> u64 {
    now_ns()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stamp_measures_what_the_monotonic_clock_does() {
        // Each stamp between two clock reads: what the stamps measure lies between the inner
        // and the outer interval, however the thread was scheduled; the rate's error (at most
        // RATE_ERROR from its measurement, however busy the machine) is allowed ten times that.
        let (a, stamp0, b) = (now_ns(), Stamp::now(), now_ns());
        std::thread::sleep(std::time::Duration::from_millis(30));
        let (c, stamp1, d) = (now_ns(), Stamp::now(), now_ns());
        let measured = stamp1.ns_since(stamp0) as f64;
        let (inner, outer) = ((c - b) as f64, (d - a) as f64);
        let allowed = 10.0 * RATE_ERROR;
        assert!(
            measured >= inner * (1.0 - allowed) && measured <= outer * (1.0 + allowed),
            "{measured} ns, clock {inner}-{outer} ns"
        );
        assert_eq!(stamp0.ns_since(stamp1), 0, "an earlier stamp is no time after a later one");
    }

    #[test]
    fn sleeps_reach_their_deadline() {
        let deadline = now_ns() + 2_000_000;
        while !sleep_until_ns(deadline) {}
        assert!(now_ns() >= deadline);
        // A deadline in the past returns at once.
        assert!(sleep_until_ns(now_ns() - 1_000));
    }
}
