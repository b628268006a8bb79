//! Gaussian measurement noise, seeded so that a run is reproducible.
//!
//! The thesis (§4.2.1, §6.1.1) adds Gaussian noise of mean `μ` and standard
//! deviation `σ` (Table 6.1: μ = 0, σ = 0.001; scenario 6.1.1.2: σ = 0.04) to
//! the state each agent measures. Here that is [`NoiseSource::measure`]: every
//! component of the measured position and velocity gets an independent draw,
//! in the fixed order q.x, q.y, q.z, p.x, p.y, p.z.
//!
//! Determinism: a [`NoiseSource`] owns a `ChaCha8Rng` seeded from a `u64`.
//! One scenario seed gives every agent its own independent stream via
//! [`NoiseSource::for_agent`], which selects ChaCha's 64-bit *stream* number
//! by the agent's index: the streams are independent by construction of the
//! cipher (same key, different nonce), and an agent's noise does not depend
//! on how many other agents there are or in what order they draw.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::{require_finite, ModelError, Vec3};

/// Gaussian noise parameters for one measured quantity.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasurementNoise {
    /// Mean `μ` (a bias; the thesis uses 0).
    pub mean: f64,
    /// Standard deviation `σ`; 0 gives an exact (only biased) measurement.
    pub std_dev: f64,
}

impl MeasurementNoise {
    /// No noise at all: measurements are exact.
    pub const NONE: Self = Self {
        mean: 0.0,
        std_dev: 0.0,
    };

    /// The thesis's Table 6.1 noise: μ = 0, σ = 0.001.
    pub const THESIS: Self = Self {
        mean: 0.0,
        std_dev: 0.001,
    };

    /// Validates: mean finite, std_dev finite and ≥ 0. Errors name the field.
    pub fn validate(&self) -> Result<(), ModelError> {
        self.validate_named("noise.mean", "noise.std_dev")
    }

    fn validate_named(
        &self,
        mean_field: &'static str,
        std_field: &'static str,
    ) -> Result<(), ModelError> {
        require_finite(mean_field, self.mean)?;
        if !(self.std_dev.is_finite() && self.std_dev >= 0.0) {
            return Err(ModelError::InvalidParameter {
                field: std_field,
                value: self.std_dev,
                expected: "a finite number >= 0",
            });
        }
        Ok(())
    }

    /// The distribution, or `None` when σ = 0 (no draw needed).
    fn distribution(&self) -> Option<Normal<f64>> {
        if self.std_dev == 0.0 {
            None
        } else {
            // Validated: finite mean, finite σ > 0, so this cannot fail.
            Normal::new(self.mean, self.std_dev).ok()
        }
    }
}

impl Default for MeasurementNoise {
    /// [`MeasurementNoise::NONE`].
    fn default() -> Self {
        Self::NONE
    }
}

/// A seeded source of measurement noise for one agent.
#[derive(Clone, Debug)]
pub struct NoiseSource {
    rng: ChaCha8Rng,
    position: MeasurementNoise,
    velocity: MeasurementNoise,
    position_dist: Option<Normal<f64>>,
    velocity_dist: Option<Normal<f64>>,
}

impl NoiseSource {
    /// One noise for both position and velocity, seeded with `seed`
    /// (stream 0).
    pub fn new(seed: u64, noise: MeasurementNoise) -> Result<Self, ModelError> {
        Self::with_noises(seed, noise, noise)
    }

    /// Separate position and velocity noise. Errors name
    /// `noise.position.*` / `noise.velocity.*`.
    pub fn with_noises(
        seed: u64,
        position: MeasurementNoise,
        velocity: MeasurementNoise,
    ) -> Result<Self, ModelError> {
        position.validate_named("noise.position.mean", "noise.position.std_dev")?;
        velocity.validate_named("noise.velocity.mean", "noise.velocity.std_dev")?;
        Ok(Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            position,
            velocity,
            position_dist: position.distribution(),
            velocity_dist: velocity.distribution(),
        })
    }

    /// The noise source of agent `index` under the scenario seed `seed`:
    /// the same key as [`NoiseSource::new`] with ChaCha stream `index + 1`
    /// (stream 0 stays with `new`), so every agent's stream is independent
    /// and reproducible.
    pub fn for_agent(seed: u64, index: usize, noise: MeasurementNoise) -> Result<Self, ModelError> {
        let mut source = Self::new(seed, noise)?;
        source.rng.set_stream(index as u64 + 1);
        Ok(source)
    }

    /// Like [`NoiseSource::for_agent`] with separate position and velocity
    /// noise.
    pub fn for_agent_with_noises(
        seed: u64,
        index: usize,
        position: MeasurementNoise,
        velocity: MeasurementNoise,
    ) -> Result<Self, ModelError> {
        let mut source = Self::with_noises(seed, position, velocity)?;
        source.rng.set_stream(index as u64 + 1);
        Ok(source)
    }

    /// The position noise parameters.
    pub fn position_noise(&self) -> MeasurementNoise {
        self.position
    }

    /// The velocity noise parameters.
    pub fn velocity_noise(&self) -> MeasurementNoise {
        self.velocity
    }

    /// Measured (position, velocity): each component plus an independent
    /// Gaussian draw, in the order q.x, q.y, q.z, p.x, p.y, p.z. With σ = 0
    /// the quantity is returned plus its mean, and no random number is drawn.
    pub fn measure(&mut self, q: Vec3, p: Vec3) -> (Vec3, Vec3) {
        let q_meas = Self::perturb(&mut self.rng, self.position_dist, self.position.mean, q);
        let p_meas = Self::perturb(&mut self.rng, self.velocity_dist, self.velocity.mean, p);
        (q_meas, p_meas)
    }

    fn perturb(rng: &mut ChaCha8Rng, dist: Option<Normal<f64>>, mean: f64, v: Vec3) -> Vec3 {
        match dist {
            Some(d) => v.map(|c| c + d.sample(rng)),
            None if mean == 0.0 => v,
            None => v.add_scalar(mean),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NOISY: MeasurementNoise = MeasurementNoise {
        mean: 0.0,
        std_dev: 0.04,
    };

    fn draws(source: &mut NoiseSource, n: usize) -> Vec<f64> {
        let mut out = Vec::with_capacity(6 * n);
        for _ in 0..n {
            let (q, p) = source.measure(Vec3::zeros(), Vec3::zeros());
            out.extend(q.iter().chain(p.iter()));
        }
        out
    }

    #[test]
    fn same_seed_gives_identical_sequence() {
        let mut a = NoiseSource::new(42, NOISY).unwrap();
        let mut b = NoiseSource::new(42, NOISY).unwrap();
        assert_eq!(draws(&mut a, 100), draws(&mut b, 100));
        let mut a = NoiseSource::for_agent(42, 3, NOISY).unwrap();
        let mut b = NoiseSource::for_agent(42, 3, NOISY).unwrap();
        assert_eq!(draws(&mut a, 100), draws(&mut b, 100));
    }

    #[test]
    fn different_seed_gives_different_sequence() {
        let a = draws(&mut NoiseSource::new(1, NOISY).unwrap(), 10);
        let b = draws(&mut NoiseSource::new(2, NOISY).unwrap(), 10);
        assert!(a.iter().zip(&b).all(|(x, y)| x != y));
    }

    #[test]
    fn per_agent_streams_differ() {
        let streams: Vec<Vec<f64>> = (0..4)
            .map(|i| draws(&mut NoiseSource::for_agent(7, i, NOISY).unwrap(), 10))
            .chain(std::iter::once(draws(
                &mut NoiseSource::new(7, NOISY).unwrap(),
                10,
            )))
            .collect();
        for i in 0..streams.len() {
            for j in i + 1..streams.len() {
                assert!(
                    streams[i].iter().zip(&streams[j]).all(|(x, y)| x != y),
                    "streams {i} and {j} share a value"
                );
            }
        }
    }

    /// 60 000 draws (fixed seed, so deterministic): the sample mean lies
    /// within 5 standard errors (5·σ/√n) of μ and the sample s.d. within 2 %
    /// of σ (its standard error is σ/√(2n) ≈ 0.29 %).
    #[test]
    fn sample_mean_and_std_dev_match_parameters() {
        let noise = MeasurementNoise {
            mean: 0.3,
            std_dev: 0.04,
        };
        let mut source = NoiseSource::new(2022, noise).unwrap();
        let x = draws(&mut source, 10_000);
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let sd = var.sqrt();
        assert!((mean - 0.3).abs() < 5.0 * 0.04 / n.sqrt(), "mean {mean}");
        assert!((sd - 0.04).abs() < 0.02 * 0.04, "sd {sd}");
    }

    #[test]
    fn zero_std_dev_is_exact() {
        let mut source = NoiseSource::new(5, MeasurementNoise::NONE).unwrap();
        let q = Vec3::new(1.0, -2.0, 3.5);
        let p = Vec3::new(0.1, 0.2, -0.3);
        assert_eq!(source.measure(q, p), (q, p));
        let biased = MeasurementNoise {
            mean: 0.5,
            std_dev: 0.0,
        };
        let mut source = NoiseSource::with_noises(5, biased, MeasurementNoise::NONE).unwrap();
        assert_eq!(source.measure(q, p), (q.add_scalar(0.5), p));
    }

    #[test]
    fn position_and_velocity_noise_are_separate() {
        let mut source = NoiseSource::with_noises(9, MeasurementNoise::NONE, NOISY).unwrap();
        let (q, p) = source.measure(Vec3::zeros(), Vec3::zeros());
        assert_eq!(q, Vec3::zeros());
        assert!(p.iter().all(|c| *c != 0.0 && c.abs() < 0.04 * 6.0));
    }

    #[test]
    fn invalid_noise_names_the_field() {
        let err = NoiseSource::new(
            0,
            MeasurementNoise {
                mean: 0.0,
                std_dev: -0.1,
            },
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "invalid noise.position.std_dev = -0.1: expected a finite number >= 0"
        );
        let bad = MeasurementNoise {
            mean: f64::NAN,
            std_dev: 0.1,
        };
        let err = NoiseSource::with_noises(0, MeasurementNoise::NONE, bad).unwrap_err();
        assert!(
            err.to_string().contains("noise.velocity.mean = NaN"),
            "{err}"
        );
        let err = MeasurementNoise {
            mean: 0.0,
            std_dev: f64::NAN,
        }
        .validate()
        .unwrap_err();
        assert!(err.to_string().contains("noise.std_dev = NaN"), "{err}");
    }
}
