//! A portable pseudo-random number generator.
//!
//! The generator is xoshiro256++ (Blackman & Vigna, 2019), seeded through SplitMix64. It is fast,
//! has a period of 2^256 - 1, and, unlike generators behind a `rand` version, its output is fixed
//! by this file: a seed gives the same stream on every platform and release.
//!
//! Independent streams are derived from a base seed and a path of integers with [`derive_seed`]
//! (e.g. `derive_seed(seed, &[iteration, task])`), so parallel work can draw its randomness from a
//! stream named by *what* it computes rather than by the thread that happens to compute it.
//!
//! Uniform doubles use the top 53 bits (`[0, 1)` with spacing 2^-53); integers below a bound use
//! Lemire's nearly-divisionless rejection method (unbiased); normals use the Marsaglia polar method.

/// SplitMix64 step: a bijective mixer used for seeding and stream derivation.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Derives the seed of an independent stream from a base seed and a path of stream indices.
///
/// Different paths give statistically independent streams; the same path always gives the same
/// seed. Used to give each (iteration, task) or (trial, purpose) pair its own stream.
pub fn derive_seed(seed: u64, path: &[u64]) -> u64 {
    let mut state = seed;
    let mut out = splitmix64(&mut state);
    for &index in path {
        state ^= index.wrapping_mul(0xD1B5_4A32_D192_ED03) ^ out;
        out = splitmix64(&mut state);
    }
    out
}

/// xoshiro256++ generator with helpers for the distributions metampc needs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng {
    s: [u64; 4],
    /// Second normal deviate of the last polar-method pair, if not yet used.
    spare_normal: Option<u64>,
}

impl Rng {
    /// A generator seeded with `seed` (any value, zero included).
    pub fn new(seed: u64) -> Self {
        let mut state = seed;
        let s = [splitmix64(&mut state), splitmix64(&mut state), splitmix64(&mut state), splitmix64(&mut state)];
        Self { s, spare_normal: None }
    }

    /// A generator for the stream `path` under `seed` (see [`derive_seed`]).
    pub fn from_stream(seed: u64, path: &[u64]) -> Self {
        Self::new(derive_seed(seed, path))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// A double uniformly distributed in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A double uniformly distributed in `[low, high)`.
    pub fn uniform_in(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.uniform()
    }

    /// An integer uniformly distributed in `[0, bound)`; `bound` must be positive (0 gives 0).
    pub fn below(&mut self, bound: u64) -> u64 {
        if bound == 0 {
            return 0;
        }
        let mut product = u128::from(self.next_u64()) * u128::from(bound);
        let mut low = product as u64;
        if low < bound {
            let threshold = bound.wrapping_neg() % bound;
            while low < threshold {
                product = u128::from(self.next_u64()) * u128::from(bound);
                low = product as u64;
            }
        }
        (product >> 64) as u64
    }

    /// A standard normal deviate (mean 0, standard deviation 1).
    pub fn normal(&mut self) -> f64 {
        if let Some(bits) = self.spare_normal.take() {
            return f64::from_bits(bits);
        }
        loop {
            let u = 2.0 * self.uniform() - 1.0;
            let v = 2.0 * self.uniform() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let factor = (-2.0 * s.ln() / s).sqrt();
                self.spare_normal = Some((v * factor).to_bits());
                return u * factor;
            }
        }
    }

    /// Fills `out[..k]` with `k` distinct indices drawn uniformly from `0..n` (in random order),
    /// using `scratch` (length `n`) for a partial Fisher-Yates shuffle. Returns `false` (and leaves
    /// `out` untouched) when `k > n` or a buffer is too short.
    pub fn sample_distinct(&mut self, n: usize, k: usize, scratch: &mut [usize], out: &mut [usize]) -> bool {
        if k > n || scratch.len() < n || out.len() < k {
            return false;
        }
        for (i, slot) in scratch[..n].iter_mut().enumerate() {
            *slot = i;
        }
        for i in 0..k {
            let j = i + self.below((n - i) as u64) as usize;
            scratch.swap(i, j);
            out[i] = scratch[i];
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_and_streams_differ() {
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        let mut c = Rng::from_stream(7, &[1]);
        let xs: Vec<u64> = (0..8).map(|_| a.next_u64()).collect();
        let ys: Vec<u64> = (0..8).map(|_| b.next_u64()).collect();
        let zs: Vec<u64> = (0..8).map(|_| c.next_u64()).collect();
        assert_eq!(xs, ys);
        assert_ne!(xs, zs);
        assert_ne!(derive_seed(7, &[1, 2]), derive_seed(7, &[2, 1]));
    }

    /// Reference outputs of xoshiro256++ seeded by SplitMix64 from 1, computed by an independent
    /// Python implementation of the two algorithms: the stream is fixed on every machine.
    #[test]
    fn stream_matches_the_reference_algorithm() {
        let mut rng = Rng::new(1);
        assert_eq!(
            [rng.next_u64(), rng.next_u64(), rng.next_u64()],
            [0xcfc5d07f6f03c29b, 0xbf424132963fe08d, 0x19a37d5757aaf520]
        );
    }

    #[test]
    fn uniform_and_normal_moments() {
        let mut rng = Rng::new(42);
        let n = 200_000;
        let (mut sum, mut sum_sq) = (0.0, 0.0);
        for _ in 0..n {
            let x = rng.normal();
            sum += x;
            sum_sq += x * x;
        }
        let mean = sum / n as f64;
        let var = sum_sq / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "normal mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "normal variance {var}");
        let mean_u: f64 = (0..n).map(|_| rng.uniform()).sum::<f64>() / n as f64;
        assert!((mean_u - 0.5).abs() < 0.005, "uniform mean {mean_u}");
    }

    #[test]
    fn below_is_in_range_and_unbiased() {
        let mut rng = Rng::new(3);
        let mut counts = [0usize; 7];
        for _ in 0..70_000 {
            counts[rng.below(7) as usize] += 1;
        }
        for count in counts {
            assert!((9_500..10_500).contains(&count), "{counts:?}");
        }
    }

    #[test]
    fn sample_distinct_gives_distinct_indices() {
        let mut rng = Rng::new(5);
        let mut scratch = vec![0; 40];
        let mut out = vec![0; 40];
        assert!(rng.sample_distinct(40, 40, &mut scratch, &mut out));
        let mut sorted = out.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..40).collect::<Vec<_>>());
        assert!(!rng.sample_distinct(40, 41, &mut scratch, &mut out));
    }
}
