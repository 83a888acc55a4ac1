//! When to restart a worker that died: soon after a first death, later and later while it
//! keeps dying, soon again once it has run well for a while. A plugin that crashes at every
//! step then costs a process start every few seconds, not every period.

use std::time::Duration;

/// The restart policy of an isolated instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Backoff {
    /// The wait before restarting after a death that follows a healthy stretch.
    pub first: Duration,
    /// The longest wait: each death before a healthy stretch doubles the wait up to this.
    pub max: Duration,
    /// Steps that must succeed after a (re)start before the wait goes back to `first`.
    pub healthy_steps: u64,
}

impl Default for Backoff {
    /// 10 ms doubling to 5 s, reset after 1000 good steps (10 s at a 10 ms period).
    fn default() -> Backoff {
        Backoff { first: Duration::from_millis(10), max: Duration::from_secs(5), healthy_steps: 1000 }
    }
}

/// The policy applied: the wait the next death gets, and the good steps since the last start.
#[derive(Debug, Clone)]
pub struct Restarts {
    policy: Backoff,
    next: Duration,
    healthy: u64,
}

impl Restarts {
    pub fn new(policy: Backoff) -> Restarts {
        Restarts { policy, next: policy.first, healthy: 0 }
    }

    /// The process died (or a restart failed): how long to wait before the next start.
    pub fn died(&mut self) -> Duration {
        if self.healthy >= self.policy.healthy_steps {
            self.next = self.policy.first;
        }
        let wait = self.next.min(self.policy.max);
        self.next = (wait * 2).min(self.policy.max);
        self.healthy = 0;
        wait
    }

    /// A step succeeded.
    pub fn healthy_step(&mut self) {
        self.healthy = self.healthy.saturating_add(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn the_wait_doubles_to_its_maximum_while_deaths_follow_each_other() {
        let mut r = Restarts::new(Backoff { first: 10 * MS, max: 75 * MS, healthy_steps: 5 });
        let waits: Vec<Duration> = (0..6).map(|_| r.died()).collect();
        assert_eq!(waits, [10 * MS, 20 * MS, 40 * MS, 75 * MS, 75 * MS, 75 * MS]);
    }

    #[test]
    fn a_healthy_stretch_resets_the_wait_and_a_shorter_one_does_not() {
        let mut r = Restarts::new(Backoff { first: 10 * MS, max: 5000 * MS, healthy_steps: 5 });
        assert_eq!((r.died(), r.died()), (10 * MS, 20 * MS));
        (0..4).for_each(|_| r.healthy_step());
        assert_eq!(r.died(), 40 * MS, "4 good steps of 5 are not a healthy stretch");
        (0..5).for_each(|_| r.healthy_step());
        assert_eq!((r.died(), r.died()), (10 * MS, 20 * MS));
    }
}
