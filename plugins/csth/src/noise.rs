//! White Gaussian measurement noise from a seeded ChaCha8 generator: portable and stable across
//! platforms, so a seeded run is reproducible bit for bit, and its position can be saved. Each
//! measured signal draws from its own stream of the one seed, so switching one noise on or off
//! leaves the other's sequence unchanged.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

pub struct MeasurementNoise {
    std: f64,
    seed: u64,
    stream: u64,
    rng: ChaCha8Rng,
}

impl MeasurementNoise {
    pub fn new(std: f64, seed: u64, stream: u64) -> Result<MeasurementNoise, String> {
        check_std(std)?;
        let mut noise = MeasurementNoise { std, seed, stream, rng: ChaCha8Rng::seed_from_u64(seed) };
        noise.seek(0);
        Ok(noise)
    }

    pub fn set_std(&mut self, std: f64) -> Result<(), String> {
        check_std(std)?;
        self.std = std;
        Ok(())
    }

    /// One sample; draws nothing while the noise is off.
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

    pub fn seek(&mut self, position: u128) {
        self.rng = ChaCha8Rng::seed_from_u64(self.seed);
        self.rng.set_stream(self.stream);
        self.rng.set_word_pos(position);
    }
}

fn check_std(std: f64) -> Result<(), String> {
    if std.is_finite() && std >= 0.0 { Ok(()) } else { Err(format!("noise must be finite and >= 0, got {std}")) }
}
