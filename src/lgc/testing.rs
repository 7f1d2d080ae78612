//! Shared helpers of the lgc unit tests.

/// A deterministic pseudo-random stream in [-1, 1) for test data (an LCG,
/// so tests need no RNG crate and never change with one).
pub(crate) fn stream(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}
