//! The one random-number generator of each algorithm (ChaCha8, seeded from the experiment
//! seed), normal variates from it, and its state in checkpoints.
//!
//! All randomness of the algorithms (initial weights, minibatch order, replay sampling) comes
//! from this generator rather than libtorch's global one, so runs are reproducible per seed
//! whatever else shares the process, and a checkpoint resumes the exact stream.

use std::f64::consts::TAU;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A standard normal variate by the Box–Muller transform.
pub fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    // 1 − U ∈ (0, 1] keeps the logarithm finite.
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
}

/// A uniform index in `0..n` (n ≥ 1).
pub fn index(rng: &mut ChaCha8Rng, n: usize) -> usize {
    rng.random_range(0..n)
}

/// Fisher–Yates shuffle of `0..n`.
pub fn permutation(rng: &mut ChaCha8Rng, n: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        order.swap(i, rng.random_range(0..=i));
    }
    order
}

/// A generator seeded for one purpose of an experiment: `stream` separates purposes that share
/// the seed (ChaCha streams are independent).
pub fn generator(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// A generator's exact position, as stored in a checkpoint's `state.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    /// The 32-byte ChaCha key, hexadecimal.
    pub seed_hex: String,
    /// The ChaCha stream.
    pub stream: u64,
    /// Position in the stream, 32-bit words (decimal: JSON numbers cannot hold a u128).
    pub word_pos: String,
}

impl RngState {
    /// The state of `rng`.
    pub fn of(rng: &ChaCha8Rng) -> Self {
        Self {
            seed_hex: rng.get_seed().iter().map(|b| format!("{b:02x}")).collect(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    /// The generator at this state; the error says which field is malformed.
    pub fn restore(&self) -> Result<ChaCha8Rng, String> {
        let hex = self.seed_hex.as_bytes();
        if hex.len() != 64 {
            return Err(format!(
                "rng.seed_hex has {} digits, expected 64",
                hex.len()
            ));
        }
        let mut seed = [0u8; 32];
        for (i, byte) in seed.iter_mut().enumerate() {
            let digits = std::str::from_utf8(&hex[2 * i..2 * i + 2]).map_err(|e| e.to_string())?;
            *byte = u8::from_str_radix(digits, 16)
                .map_err(|_| format!("rng.seed_hex: {digits:?} is not hexadecimal"))?;
        }
        let word_pos: u128 = self
            .word_pos
            .parse()
            .map_err(|_| format!("rng.word_pos: {:?} is not a number", self.word_pos))?;
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(word_pos);
        Ok(rng)
    }
}
