//! When to try a lost port again: soon at first, then less and less often, so a device that is
//! gone for good costs little, and one that comes back is found quickly.

use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct Backoff {
    initial: Duration,
    max: Duration,
    delay: Duration,
    next: Option<Instant>,
}

impl Backoff {
    pub fn new(initial: Duration, max: Duration) -> Backoff {
        Backoff { initial, max: max.max(initial), delay: initial, next: None }
    }

    /// Whether an attempt may be made now (always, until one has failed).
    pub fn due(&self, now: Instant) -> bool {
        self.next.is_none_or(|next| now >= next)
    }

    /// An attempt failed at `now`: wait the current delay, and double it for next time.
    pub fn failed(&mut self, now: Instant) -> Duration {
        let wait = self.delay;
        self.next = Some(now + wait);
        self.delay = (self.delay * 2).min(self.max);
        wait
    }

    /// An attempt succeeded: the next loss starts from the initial delay.
    pub fn reset(&mut self) {
        self.delay = self.initial;
        self.next = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delays_double_up_to_the_maximum_and_reset_on_success() {
        let ms = Duration::from_millis;
        let mut b = Backoff::new(ms(100), ms(500));
        let t0 = Instant::now();
        assert!(b.due(t0));
        let waits: Vec<Duration> = (0..5).map(|_| b.failed(t0)).collect();
        assert_eq!(waits, [ms(100), ms(200), ms(400), ms(500), ms(500)]);
        assert!(!b.due(t0 + ms(499)));
        assert!(b.due(t0 + ms(500)));
        b.reset();
        assert!(b.due(t0));
        assert_eq!(b.failed(t0), ms(100));
    }
}
