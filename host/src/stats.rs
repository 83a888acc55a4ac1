//! Durations of ticks (execution time, lateness) summed up without allocating on the control
//! path: count, min, max, mean, and percentiles from a fixed log-scale histogram.
//!
//! Buckets: every value below 16 ns on its own, then 8 per power of two, so a percentile is
//! known to within 1/8 (12.5 %) of its value, up to 2^44 ns (about 4.9 hours). The jitter of a
//! control loop is judged by its tail (p99, max), which a mean hides.

/// Values below this have a bucket each.
const EXACT: u64 = 16;
/// Buckets per power of two above `EXACT`.
const PER_OCTAVE: usize = 8;
/// log2(EXACT): the first octave with sub-buckets.
const FIRST_OCTAVE: u32 = 4;
const LAST_OCTAVE: u32 = 43;
const BUCKETS: usize = EXACT as usize + (LAST_OCTAVE - FIRST_OCTAVE + 1) as usize * PER_OCTAVE;

#[derive(Debug, Clone, Copy)]
pub struct Stats {
    pub count: u64,
    pub min: u64,
    pub max: u64,
    pub total: u128,
    histogram: [u32; BUCKETS],
}

impl Default for Stats {
    fn default() -> Stats {
        Stats { count: 0, min: 0, max: 0, total: 0, histogram: [0; BUCKETS] }
    }
}

impl Stats {
    pub fn add(&mut self, ns: u64) {
        if self.count == 0 || ns < self.min {
            self.min = ns;
        }
        self.max = self.max.max(ns);
        self.total += ns as u128;
        self.count += 1;
        let slot = &mut self.histogram[bucket(ns)];
        *slot = slot.saturating_add(1);
    }

    pub fn mean(&self) -> f64 {
        if self.count == 0 { 0.0 } else { self.total as f64 / self.count as f64 }
    }

    /// The `q`-quantile (0 < q <= 1), e.g. 0.99 for p99: the top of the bucket holding it, so
    /// at most 12.5 % above the true value, and never outside [min, max]. 0 with no values.
    pub fn quantile(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (i, &n) in self.histogram.iter().enumerate() {
            seen += u64::from(n);
            if seen >= rank {
                return bucket_top(i).clamp(self.min, self.max);
            }
        }
        self.max
    }
}

fn bucket(ns: u64) -> usize {
    if ns < EXACT {
        return ns as usize;
    }
    let octave = (63 - ns.leading_zeros()).min(LAST_OCTAVE);
    if octave == LAST_OCTAVE && ns >> LAST_OCTAVE > 1 {
        return BUCKETS - 1;
    }
    let sub = ((ns >> (octave - 3)) & 7) as usize;
    EXACT as usize + (octave - FIRST_OCTAVE) as usize * PER_OCTAVE + sub
}

/// The largest value that falls in bucket `i`.
fn bucket_top(i: usize) -> u64 {
    if i < EXACT as usize {
        return i as u64;
    }
    let octave = FIRST_OCTAVE + ((i - EXACT as usize) / PER_OCTAVE) as u32;
    let sub = ((i - EXACT as usize) % PER_OCTAVE) as u64;
    let step = 1u64 << (octave - 3);
    (8 + sub + 1) * step - 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_value_falls_in_the_bucket_whose_range_holds_it() {
        for ns in (0..5000).chain([1 << 20, (1 << 20) + 12345, 999_999_999, 1 << 43]) {
            let i = bucket(ns);
            let below = if i == 0 { 0 } else { bucket_top(i - 1) + 1 };
            assert!(below <= ns && ns <= bucket_top(i), "{ns} in bucket {i}: {below}..={}", bucket_top(i));
            assert!(bucket_top(i) - below <= below / 8, "bucket {i} is wider than 1/8 of its values");
        }
        assert_eq!(bucket(u64::MAX), BUCKETS - 1, "beyond the range: the last bucket");
    }

    #[test]
    fn percentiles_of_a_known_spread_are_within_an_eighth() {
        // 1, 2, ..., 1000 µs: p50 = 500 µs, p99 = 990 µs, max 1000 µs.
        let mut s = Stats::default();
        for us in (1..=1000u64).rev() {
            s.add(us * 1000);
        }
        for (q, exact) in [(0.5, 500_000.0), (0.99, 990_000.0), (1.0, 1_000_000.0)] {
            let got = s.quantile(q) as f64;
            assert!(got >= exact && got <= exact * 1.125, "q = {q}: {got} vs {exact}");
        }
        assert_eq!(s.quantile(1.0), s.max);
        assert_eq!((s.min, s.max, s.mean()), (1000, 1_000_000, 500_500.0));
        assert_eq!(Stats::default().quantile(0.99), 0);
    }

    #[test]
    fn a_rare_spike_shows_in_the_tail_not_the_median() {
        let mut s = Stats::default();
        for _ in 0..999 {
            s.add(30_000);
        }
        s.add(12_000_000);
        assert!(s.quantile(0.5) <= 30_000 * 9 / 8 && s.quantile(0.5) >= 30_000);
        assert!(s.quantile(0.999) <= 30_000 * 9 / 8, "999 of 1000 at 30 µs");
        assert_eq!(s.quantile(1.0), 12_000_000);
    }
}
