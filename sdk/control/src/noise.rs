//! White Gaussian measurement noise for simulated plants, from a seeded ChaCha8 generator:
//! portable and stable across platforms, so a seeded run is reproducible bit for bit, and its
//! position can be saved and restored.
//!
//! One seed can feed several measured signals, each from its own stream of the generator, so
//! switching one signal's noise on or off leaves the others' sequences unchanged.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// One noise signal: stream `stream` of a ChaCha8 generator seeded with `seed`, scaled to `std`.
pub struct MeasurementNoise {
    std: f64,
    seed: u64,
    stream: u64,
    rng: ChaCha8Rng,
}

impl MeasurementNoise {
    /// Noise of standard deviation `std` (0: off) from stream `stream` of generator `seed`.
    pub fn new(std: f64, seed: u64, stream: u64) -> Result<MeasurementNoise, String> {
        check_std(std)?;
        let mut noise = MeasurementNoise { std, seed, stream, rng: ChaCha8Rng::seed_from_u64(seed) };
        noise.seek(0);
        Ok(noise)
    }

    /// A new standard deviation (0: off) from the next sample on; the sequence goes on.
    pub fn set_std(&mut self, std: f64) -> Result<(), String> {
        check_std(std)?;
        self.std = std;
        Ok(())
    }

    /// One sample; draws nothing while the noise is off, so switching it on later starts where
    /// the sequence stood.
    pub fn sample(&mut self) -> f64 {
        if self.std == 0.0 {
            return 0.0;
        }
        let e: f64 = StandardNormal.sample(&mut self.rng);
        self.std * e
    }

    /// The generator's position in 32-bit words, for saving.
    pub fn position(&self) -> u128 {
        self.rng.get_word_pos()
    }

    /// Go to a position that [`MeasurementNoise::position`] gave.
    pub fn seek(&mut self, position: u128) {
        self.rng = ChaCha8Rng::seed_from_u64(self.seed);
        self.rng.set_stream(self.stream);
        self.rng.set_word_pos(position);
    }
}

fn check_std(std: f64) -> Result<(), String> {
    if std.is_finite() && std >= 0.0 {
        Ok(())
    } else {
        Err(format!("a noise standard deviation must be finite and >= 0, got {std}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn draw(noise: &mut MeasurementNoise, n: usize) -> Vec<u64> {
        (0..n).map(|_| noise.sample().to_bits()).collect()
    }

    #[test]
    fn a_seed_and_stream_give_one_sequence_and_a_saved_position_resumes_it() {
        let mut a = MeasurementNoise::new(0.5, 7, 0).unwrap();
        let first = draw(&mut a, 10);
        assert_eq!(first, draw(&mut MeasurementNoise::new(0.5, 7, 0).unwrap(), 10), "reproducible");
        assert_ne!(first, draw(&mut MeasurementNoise::new(0.5, 8, 0).unwrap(), 10), "another seed");
        assert_ne!(first, draw(&mut MeasurementNoise::new(0.5, 7, 1).unwrap(), 10), "another stream");

        let at = a.position();
        let next = draw(&mut a, 5);
        let mut b = MeasurementNoise::new(0.5, 7, 0).unwrap();
        b.seek(at);
        assert_eq!(draw(&mut b, 5), next);
    }

    #[test]
    fn noise_that_is_off_draws_nothing_and_bad_deviations_are_refused() {
        let mut n = MeasurementNoise::new(0.0, 3, 0).unwrap();
        assert_eq!(draw(&mut n, 3), [0.0f64.to_bits(); 3]);
        assert_eq!(n.position(), 0);
        n.set_std(1.0).unwrap();
        assert_eq!(draw(&mut n, 4), draw(&mut MeasurementNoise::new(1.0, 3, 0).unwrap(), 4));
        assert!(n.set_std(-1.0).is_err() && n.set_std(f64::NAN).is_err());
        assert!(MeasurementNoise::new(f64::INFINITY, 0, 0).is_err());
    }
}
