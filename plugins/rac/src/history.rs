//! A fixed-length history of samples, newest first, that never allocates after creation.

#[derive(Debug, Clone)]
pub struct History {
    data: Vec<f64>,
    /// Index of the newest sample.
    head: usize,
}

impl History {
    /// `len` samples (at least one), all `value`.
    pub fn new(len: usize, value: f64) -> History {
        History { data: vec![value; len.max(1)], head: 0 }
    }

    pub fn fill(&mut self, value: f64) {
        self.data.fill(value);
    }

    /// Add the newest sample; the oldest drops out.
    pub fn push(&mut self, value: f64) {
        self.head = if self.head == 0 { self.data.len() - 1 } else { self.head - 1 };
        self.data[self.head] = value;
    }

    /// The sample `age` steps before the newest (`age = 0`: the newest).
    ///
    /// # Panics
    /// When `age` is not less than the length (a sizing bug, caught by the tests).
    pub fn get(&self, age: usize) -> f64 {
        assert!(age < self.data.len(), "history of {} asked for age {age}", self.data.len());
        self.data[(self.head + age) % self.data.len()]
    }

    /// `get(age) - get(age + 1)`.
    pub fn delta(&self, age: usize) -> f64 {
        self.get(age) - self.get(age + 1)
    }

    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// Replace every sample with `values`, oldest first (as [`oldest_first`](Self::oldest_first)
    /// gives them); `values` must be as long as the history.
    pub fn set_oldest_first(&mut self, values: &[f64]) {
        assert_eq!(values.len(), self.data.len(), "a history of {} samples", self.data.len());
        for (age, &v) in values.iter().rev().enumerate() {
            self.data[age] = v;
        }
        self.head = 0;
    }

    /// Samples oldest first (for a replay or a saved state).
    pub fn oldest_first(&self) -> impl Iterator<Item = f64> + '_ {
        (0..self.data.len()).rev().map(|age| self.get(age))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn newest_first_with_wrap_around() {
        let mut h = History::new(3, 0.0);
        for v in 1..=5 {
            h.push(v as f64);
        }
        assert_eq!([h.get(0), h.get(1), h.get(2)], [5.0, 4.0, 3.0]);
        assert_eq!(h.delta(0), 1.0);
        assert_eq!(h.oldest_first().collect::<Vec<_>>(), [3.0, 4.0, 5.0]);
    }
}
