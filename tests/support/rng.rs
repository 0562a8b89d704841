//! The tests' one deterministic generator: a 64-bit LCG (Knuth's MMIX
//! constants) with its high bits out, the same stream from a seed on every
//! platform. For test inputs and damage (choices, bytes, counts), not for
//! sensor noise: the vectors' noise has `poda_vectors::noise::Rng`.
//!
//! The root package's tests reach it as `poda_hil::rng`; a crate's own
//! tests include this file (`#[path = ".../tests/support/rng.rs"] mod rng;`).

/// The generator; its state is the seed (any value, 0 included).
#[derive(Debug, Clone)]
pub struct TestRng(pub u64);

impl TestRng {
    /// The next 31 random bits.
    pub fn next_u32(&mut self) -> u32 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 33) as u32
    }

    /// Below `n` (0 when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            self.next_u32() as usize % n
        }
    }

    /// Uniform in `lo..=hi`.
    pub fn int(&mut self, lo: i32, hi: i32) -> i32 {
        lo + (self.next_u32() % (hi - lo + 1) as u32) as i32
    }
}
