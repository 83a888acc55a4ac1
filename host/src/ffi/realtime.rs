//! Real-time scheduling for the control thread, as `[run]` asks: `SCHED_FIFO` at a priority
//! (`priority`), one CPU to run on (`cpu`), memory locked into RAM (`lock_memory`), and a limit
//! on how long a CPU may take to wake from idle (`cpu_dma_latency_us`, held through
//! `/dev/cpu_dma_latency`).
//!
//! A loop that works a few microseconds per millisecond leaves its CPU idle, and a deep idle
//! state (or, in a virtual machine, a halted vCPU) wakes late: measured here, a 1 kHz loop's p99
//! lateness fell from 0.3-0.5 ms to 120-150 µs with the limit at 0 (as cyclictest holds it), and
//! to 90-100 µs with a FIFO priority and locked memory too.
//! A FIFO priority lets the thread preempt ordinary work. These need privilege (root,
//! `CAP_SYS_NICE`, `CAP_IPC_LOCK`, an rtprio limit); without it the run goes on and says so.

use std::fs::File;
use std::io::{self, Write};

/// Holds the CPU wake-up latency limit while it lives; the kernel drops the limit when the file
/// is closed.
pub struct CpuLatencyLimit {
    _file: File,
}

/// Ask the kernel to keep every CPU able to wake within `micros` µs (PM QoS), for as long as
/// the returned guard lives.
pub fn limit_cpu_latency(micros: u32) -> io::Result<CpuLatencyLimit> {
    let mut file = std::fs::OpenOptions::new().write(true).open("/dev/cpu_dma_latency")?;
    // The device takes the limit as a binary 32-bit integer.
    file.write_all(&(micros as i32).to_ne_bytes())?;
    Ok(CpuLatencyLimit { _file: file })
}

/// The calling thread's scheduling policy and priority, to restore after a run.
#[derive(Debug, Clone, Copy)]
pub struct SchedulingBefore {
    policy: libc::c_int,
    priority: libc::c_int,
}

/// Put the calling thread under `SCHED_FIFO` at `priority` (1-99); returns what it had before.
pub fn set_fifo_priority(priority: u8) -> io::Result<SchedulingBefore> {
    // SAFETY: pthread_self is always valid for the calling thread.
    let thread = unsafe { libc::pthread_self() };
    let mut policy: libc::c_int = 0;
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `thread` is this thread; `policy` and `param` are writable.
    let rc = unsafe { libc::pthread_getschedparam(thread, &mut policy, &mut param) };
    if rc != 0 {
        return Err(io::Error::from_raw_os_error(rc));
    }
    let before = SchedulingBefore { policy, priority: param.sched_priority };
    let wanted = libc::sched_param { sched_priority: libc::c_int::from(priority) };
    // SAFETY: `thread` is this thread; `wanted` is a valid sched_param.
    let rc = unsafe { libc::pthread_setschedparam(thread, libc::SCHED_FIFO, &wanted) };
    if rc != 0 {
        return Err(io::Error::from_raw_os_error(rc));
    }
    Ok(before)
}

/// Give the calling thread back the policy it had.
pub fn restore(before: SchedulingBefore) {
    let param = libc::sched_param { sched_priority: before.priority };
    // SAFETY: as in set_fifo_priority; going back to a policy the thread had is always allowed.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), before.policy, &param) };
    if rc != 0 {
        tracing::warn!("cannot restore the thread's scheduling policy: {}", io::Error::from_raw_os_error(rc));
    }
}

/// The CPUs a thread may run on, to give back after a run.
pub struct AffinityBefore(libc::cpu_set_t);

impl std::fmt::Debug for AffinityBefore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("AffinityBefore").field(&cpus_in(&self.0)).finish()
    }
}

/// The largest CPU number a CPU set holds, plus one.
pub const CPU_SET_SIZE: usize = libc::CPU_SETSIZE as usize;

/// The CPUs the calling thread may run on (what `taskset -p` shows), in order.
pub fn allowed_cpus() -> io::Result<Vec<usize>> {
    Ok(cpus_in(&affinity()?))
}

/// The CPUs in a set, in order.
fn cpus_in(set: &libc::cpu_set_t) -> Vec<usize> {
    // SAFETY: CPU_ISSET reads the set, for CPU numbers within its size.
    (0..CPU_SET_SIZE).filter(|&cpu| unsafe { libc::CPU_ISSET(cpu, set) }).collect()
}

fn affinity() -> io::Result<libc::cpu_set_t> {
    // SAFETY: cpu_set_t is plain bits; all zeros is the empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: pid 0 is the calling thread; `set` is writable and as large as the size given.
    let rc = unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    if rc != 0 { Err(io::Error::last_os_error()) } else { Ok(set) }
}

fn set_affinity(set: &libc::cpu_set_t) -> io::Result<()> {
    // SAFETY: pid 0 is the calling thread; `set` is a whole cpu_set_t of the size given.
    let rc = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), set) };
    if rc != 0 { Err(io::Error::last_os_error()) } else { Ok(()) }
}

/// Run the calling thread on CPU `cpu` only (below [`CPU_SET_SIZE`]); returns the CPUs it could
/// run on before. Threads it starts from now on inherit the one CPU. Needs no privilege for a
/// CPU the process may use; the OS refuses others (EINVAL).
pub fn pin_to_cpu(cpu: usize) -> io::Result<AffinityBefore> {
    if cpu >= CPU_SET_SIZE {
        return Err(io::Error::from_raw_os_error(libc::EINVAL));
    }
    let before = affinity()?;
    // SAFETY: as in `affinity`.
    let mut only: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: `cpu` is below the set's size (checked above).
    unsafe { libc::CPU_SET(cpu, &mut only) };
    set_affinity(&only)?;
    Ok(AffinityBefore(before))
}

/// Give the calling thread back the CPUs it could run on.
pub fn restore_affinity(before: &AffinityBefore) {
    if let Err(e) = set_affinity(&before.0) {
        tracing::warn!("cannot give the thread back its CPUs: {e}");
    }
}

/// Make the calling thread (and the threads it starts from now on, which inherit it) background
/// work: the normal policy (not a FIFO priority it may have inherited from the control thread)
/// at `nice` (0-19), or at its own nice value if that is lower already. A recorder's threads
/// then take a CPU from the control thread only when nothing else wants it: on a machine with
/// fewer CPUs than busy threads, the scheduler would otherwise share one between them and the
/// control thread, and stall ticks for a time slice. Lowering one's own priority needs no
/// privilege.
pub fn make_background(nice: i32) -> io::Result<()> {
    let normal = libc::sched_param { sched_priority: 0 };
    // SAFETY: pthread_self is this thread; `normal` is a valid sched_param for SCHED_OTHER.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_OTHER, &normal) };
    if rc != 0 {
        return Err(io::Error::from_raw_os_error(rc));
    }
    // On Linux a nice value belongs to a thread: PRIO_PROCESS with the thread's id sets this one's.
    // SAFETY: gettid takes no arguments and cannot fail.
    let tid = unsafe { libc::gettid() };
    // Never above what it has: raising a priority needs privilege.
    let nice = nice.max(self::nice());
    // SAFETY: setpriority takes plain integers and touches no memory of ours.
    let rc = unsafe { libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, nice) };
    if rc != 0 { Err(io::Error::last_os_error()) } else { Ok(()) }
}

/// The calling thread's nice value, for tests.
pub fn nice() -> i32 {
    // SAFETY: as in make_background.
    let tid = unsafe { libc::gettid() };
    // SAFETY: as in make_background (-1 is a valid answer; errors do not happen for oneself).
    unsafe { libc::getpriority(libc::PRIO_PROCESS, tid as libc::id_t) }
}

/// Lock the process's current and future pages into RAM, so no tick waits for a page fault.
pub fn lock_memory() -> io::Result<()> {
    // SAFETY: mlockall takes flags only and touches no memory of ours.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc != 0 { Err(io::Error::last_os_error()) } else { Ok(()) }
}

/// The calling thread's policy and priority, for tests.
pub fn current() -> (libc::c_int, libc::c_int) {
    let mut policy: libc::c_int = 0;
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: as in set_fifo_priority.
    unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
    (policy, param.sched_priority)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The kernel's effective wake-up latency target, as /dev/cpu_dma_latency reports it.
    fn latency_target() -> Option<i32> {
        let bytes = std::fs::read("/dev/cpu_dma_latency").ok()?;
        Some(i32::from_ne_bytes(bytes.get(..4)?.try_into().ok()?))
    }

    #[test]
    fn the_latency_limit_holds_while_its_guard_lives() {
        let Some(before) = latency_target() else {
            return assert!(limit_cpu_latency(0).is_err(), "no readable PM QoS device, so no limit either");
        };
        match limit_cpu_latency(0) {
            Ok(guard) => {
                assert_eq!(latency_target(), Some(0));
                drop(guard);
                assert_eq!(latency_target(), Some(before), "closing the device drops the limit");
            }
            Err(e) => assert_eq!(e.kind(), io::ErrorKind::PermissionDenied, "{e}"),
        }
    }

    #[test]
    fn background_work_runs_at_the_normal_policy_at_its_nice_value_and_passes_it_on() {
        let before = nice();
        let wanted = (before + 1).clamp(10, 19);
        std::thread::spawn(move || {
            // Inherited a FIFO priority, if this machine allows one: background work drops it.
            let _ = set_fifo_priority(5);
            make_background(wanted).unwrap();
            assert_eq!((current(), nice()), ((libc::SCHED_OTHER, 0), wanted));
            let child = std::thread::spawn(|| (current(), nice())).join().unwrap();
            assert_eq!(child, ((libc::SCHED_OTHER, 0), wanted), "threads it starts inherit it");
            make_background(0).unwrap();
            assert_eq!(nice(), wanted, "never raised again");
        })
        .join()
        .unwrap();
        assert_eq!(nice(), before, "other threads keep theirs");
    }

    #[test]
    fn a_thread_is_pinned_to_one_cpu_and_given_its_cpus_back() {
        // On its own thread: the test harness's threads keep their CPUs.
        std::thread::spawn(|| {
            let all = allowed_cpus().unwrap();
            assert!(!all.is_empty());
            let last = *all.last().unwrap();
            let before = pin_to_cpu(last).unwrap();
            assert_eq!(allowed_cpus().unwrap(), [last]);
            let child = std::thread::spawn(|| allowed_cpus().unwrap()).join().unwrap();
            assert_eq!(child, [last], "threads it starts inherit the CPU");
            restore_affinity(&before);
            assert_eq!(allowed_cpus().unwrap(), all);
            // A CPU outside the set size, or one the process may not use, is refused by the OS.
            assert_eq!(pin_to_cpu(CPU_SET_SIZE).unwrap_err().raw_os_error(), Some(libc::EINVAL));
            if let Some(missing) = (0..CPU_SET_SIZE).find(|c| !all.contains(c)) {
                assert_eq!(pin_to_cpu(missing).unwrap_err().raw_os_error(), Some(libc::EINVAL));
                assert_eq!(allowed_cpus().unwrap(), all, "a refusal changes nothing");
            }
        })
        .join()
        .unwrap();
    }

    #[test]
    fn a_fifo_priority_is_set_and_restored_or_refused_with_the_os_reason() {
        // On its own thread: the test harness's threads keep their policy.
        std::thread::spawn(|| {
            let start = current();
            match set_fifo_priority(10) {
                Ok(before) => {
                    assert_eq!(current(), (libc::SCHED_FIFO, 10));
                    restore(before);
                    assert_eq!(current(), start);
                }
                // Without privilege: EPERM, and nothing changed.
                Err(e) => {
                    assert_eq!(e.raw_os_error(), Some(libc::EPERM), "{e}");
                    assert_eq!(current(), start);
                }
            }
            assert_eq!(set_fifo_priority(0).unwrap_err().raw_os_error(), Some(libc::EINVAL), "FIFO needs 1-99");
        })
        .join()
        .unwrap();
    }
}
