//! The angle sensor of every plant (MODEL.md section 10): an encoder of
//! resolution `q` (the reading rounded to the nearest multiple), additive
//! white Gaussian noise of standard deviation `sigma` before the rounding,
//! and a latency of `L` whole samples (the reading used at sample `k` was
//! taken at `k - L`). The same model reads the link, `motor-link`,
//! `flexible-joint` and the excitation runs of `bsmc excite`.
//!
//! The noise is a pure function of the seed and the sample index at which
//! the reading is taken (SplitMix64 of the pair, two uniforms, Box-Muller),
//! not a stream: a reading is the same however often it is asked for, so a
//! hand loop in Python that reads the sensor at each instant equals
//! `simulate` to the bit, and a run is reproducible from its seed alone.

use std::collections::VecDeque;

use crate::scenario::SensorSpec;

/// The sensor of one run: [`Sensor::read`] at each sample, in order.
#[derive(Clone, Debug)]
pub struct Sensor {
    spec: SensorSpec,
    /// The readings taken at the last `L + 1` samples, oldest first.
    taken: VecDeque<f64>,
    /// The sample index the next [`Sensor::read`] takes its reading at.
    next: u64,
}

impl Sensor {
    /// A sensor with no reading taken yet.
    pub fn new(spec: SensorSpec) -> Self {
        let cap = spec.latency_samples as usize + 1;
        Self {
            spec,
            taken: VecDeque::with_capacity(cap),
            next: 0,
        }
    }

    /// The specification.
    pub fn spec(&self) -> &SensorSpec {
        &self.spec
    }

    /// Whether the sensor reads the true angle exactly (no resolution, no
    /// noise, no latency).
    pub fn is_ideal(&self) -> bool {
        self.spec.resolution_rad == 0.0
            && self.spec.noise_rad == 0.0
            && self.spec.latency_samples == 0
    }

    /// Takes the reading of the true angle `q` (rad) at this sample and
    /// returns the one the controller gets now: the reading taken `L`
    /// samples ago (before the first `L` samples, the first reading: the
    /// plant at rest where it started).
    pub fn read(&mut self, q: f64) -> f64 {
        let k = self.next;
        self.next += 1;
        let reading = self.take(k, q);
        if self.taken.len() > self.spec.latency_samples as usize {
            self.taken.pop_front();
        }
        self.taken.push_back(reading);
        // the oldest kept: L samples ago once L + 1 are kept
        self.taken.front().copied().unwrap_or(reading)
    }

    /// The reading of `q` taken at sample `k`: noise, then the rounding.
    pub fn take(&self, k: u64, q: f64) -> f64 {
        let noisy = if self.spec.noise_rad > 0.0 {
            q + self.spec.noise_rad * standard_normal(self.spec.seed, k)
        } else {
            q
        };
        let r = self.spec.resolution_rad;
        if r > 0.0 {
            (noisy / r).round() * r
        } else {
            noisy
        }
    }

    /// Forgets every reading (a restarted run).
    pub fn reset(&mut self) {
        self.taken.clear();
        self.next = 0;
    }
}

/// SplitMix64's finaliser (Steele, Lea & Flood 2014): a bijective mix of 64 bits.
fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// A uniform in `(0, 1]` from 53 random bits.
fn unit(bits: u64) -> f64 {
    ((bits >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal deviate for sample `k` of the stream `seed` (Box-Muller
/// of two uniforms drawn from the pair by SplitMix64).
pub(crate) fn standard_normal(seed: u64, k: u64) -> f64 {
    let a = splitmix64(seed ^ splitmix64(k.wrapping_mul(2)));
    let b = splitmix64(seed ^ splitmix64(k.wrapping_mul(2).wrapping_add(1)));
    let (u1, u2) = (unit(a), unit(b));
    (-2.0 * u1.ln()).sqrt() * (core::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(resolution_rad: f64, noise_rad: f64, latency_samples: u32, seed: u64) -> SensorSpec {
        SensorSpec {
            resolution_rad,
            noise_rad,
            latency_samples,
            seed,
        }
    }

    #[test]
    fn rounds_to_the_nearest_multiple() {
        let mut s = Sensor::new(spec(1e-3, 0.0, 0, 1));
        for (q, want) in [
            (0.0014, 0.001),
            (0.0016, 0.002),
            (-0.0014, -0.001),
            (0.0, 0.0),
        ] {
            assert!((s.read(q) - want).abs() < 1e-15, "{q}");
        }
        assert!(Sensor::new(SensorSpec::default()).is_ideal());
    }

    #[test]
    fn noise_has_its_standard_deviation_and_follows_its_seed() {
        let sigma = 2e-5;
        let n = 100_000;
        let draw = |seed| {
            let mut s = Sensor::new(spec(0.0, sigma, 0, seed));
            (0..n).map(|_| s.read(0.3) - 0.3).collect::<Vec<_>>()
        };
        let a = draw(7);
        let mean = a.iter().sum::<f64>() / n as f64;
        let sd = (a.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64).sqrt();
        assert!((sd / sigma - 1.0).abs() < 0.02, "sd {sd}");
        assert!(mean.abs() < 4.0 * sigma / (n as f64).sqrt(), "mean {mean}");
        assert_eq!(a, draw(7), "the same seed, the same readings");
        assert_ne!(a, draw(8));
    }

    #[test]
    fn latency_delays_by_whole_samples() {
        let mut s = Sensor::new(spec(0.0, 0.0, 3, 1));
        let out: Vec<f64> = (0..8).map(|k| s.read(k as f64)).collect();
        assert_eq!(out, [0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0]);
        s.reset();
        assert_eq!(s.read(5.0), 5.0);
    }
}
