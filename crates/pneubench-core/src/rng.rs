//! A portable seeded random number generator with a fixed algorithm, for everything pneubench
//! seeds (sensor noise, tuning, random campaigns): the same seed gives the same numbers on
//! every platform, every build and every dependency update, because the algorithm is written
//! here and never changes.
//!
//! - Generator: xoshiro256++ (Blackman and Vigna, "Scrambled linear pseudorandom number
//!   generators", 2021), 256 bits of state, period 2^256 - 1.
//! - Seeding: the 64-bit seed expanded into the state by SplitMix64 (Steele, Lea and Flood
//!   2014), as the xoshiro authors recommend; no seed gives the all-zero state.
//! - Uniform `f64` in [0, 1): the top 53 bits of one output times 2^-53.
//! - Standard normal: Marsaglia's polar method on two uniforms in (-1, 1), with `libm`'s
//!   correctly specified `sqrt` and `log`; the second value of each pair is kept for the next
//!   call, so a draw costs one pair every other call.
//!
//! Changing anything here changes every noisy run: the golden digests of the lab's tests say
//! so at once.

/// xoshiro256++ seeded by SplitMix64, with a polar-method normal. See the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct PortableRng {
    state: [u64; 4],
    spare_normal: Option<f64>,
}

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl PortableRng {
    /// A generator whose whole sequence is fixed by `seed`.
    pub fn seed_from_u64(seed: u64) -> Self {
        let mut sm = seed;
        let state = [
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
        ];
        Self {
            state,
            spare_normal: None,
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.state;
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

    /// The next 32 random bits (the high half of [`PortableRng::next_u64`]).
    pub fn next_u32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }

    /// A uniform value in [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A draw from the standard normal distribution (mean 0, standard deviation 1).
    pub fn standard_normal(&mut self) -> f64 {
        if let Some(spare) = self.spare_normal.take() {
            return spare;
        }
        loop {
            let u = 2.0 * self.next_f64() - 1.0;
            let v = 2.0 * self.next_f64() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let scale = libm::sqrt(-2.0 * libm::log(s) / s);
                self.spare_normal = Some(v * scale);
                return u * scale;
            }
        }
    }

    /// Fills `bytes` with random bytes, eight at a time, little-endian.
    pub fn fill_bytes(&mut self, bytes: &mut [u8]) {
        for chunk in bytes.chunks_mut(8) {
            let word = self.next_u64().to_le_bytes();
            chunk.copy_from_slice(&word[..chunk.len()]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference outputs of xoshiro256++ for the state {1, 2, 3, 4} (the authors' C code).
    #[test]
    fn matches_the_reference_sequence() {
        let mut rng = PortableRng {
            state: [1, 2, 3, 4],
            spare_normal: None,
        };
        let expected: [u64; 4] = [41943041, 58720359, 3588806011781223, 3591011842654386];
        for e in expected {
            assert_eq!(rng.next_u64(), e);
        }
    }

    /// SplitMix64 from seed 0: its first output is the published 0xE220A8397B1DCDAF.
    #[test]
    fn splitmix_matches_its_reference() {
        let mut s = 0u64;
        assert_eq!(splitmix64(&mut s), 0xE220_A839_7B1D_CDAF);
    }

    #[test]
    fn uniform_and_normal_moments() {
        let mut rng = PortableRng::seed_from_u64(42);
        let n = 200_000;
        let (mut sum, mut sum_sq, mut usum) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let x = rng.standard_normal();
            sum += x;
            sum_sq += x * x;
            let u = rng.next_f64();
            assert!((0.0..1.0).contains(&u));
            usum += u;
        }
        let mean = sum / n as f64;
        let var = sum_sq / n as f64 - mean * mean;
        // Standard errors: 1/sqrt(n) = 0.0022 for the mean, sqrt(2/n) = 0.0032 for the variance.
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.015, "variance {var}");
        assert!((usum / n as f64 - 0.5).abs() < 0.003);
    }

    #[test]
    fn same_seed_same_sequence() {
        let mut a = PortableRng::seed_from_u64(7);
        let mut b = PortableRng::seed_from_u64(7);
        let mut c = PortableRng::seed_from_u64(8);
        let xs: [u64; 8] = core::array::from_fn(|_| a.next_u64());
        let ys: [u64; 8] = core::array::from_fn(|_| b.next_u64());
        let zs: [u64; 8] = core::array::from_fn(|_| c.next_u64());
        assert_eq!(xs, ys);
        assert_ne!(xs, zs);
    }
}
