//! Seeded smooth noise for the non-uniform parts of a scene: carpet brightness, paint wear,
//! bent lines, walls. Hash-based value noise, so a texel depends only on the seed and its
//! position (no tables, the same on every machine).

/// A hash of a seed and an integer lattice point, uniform in [0, 1).
fn lattice(seed: u64, ix: i64, iy: i64) -> f64 {
    let mut z = seed
        ^ (ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// Quintic fade, so the noise has a continuous second derivative (no creases on bent lines).
fn fade(t: f64) -> f64 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// Smooth value noise in [-1, 1] with unit lattice spacing.
pub fn value_noise(seed: u64, x: f64, y: f64) -> f64 {
    let (fx, fy) = (x.floor(), y.floor());
    let (ix, iy) = (fx as i64, fy as i64);
    let (u, v) = (fade(x - fx), fade(y - fy));
    let a = lattice(seed, ix, iy);
    let b = lattice(seed, ix + 1, iy);
    let c = lattice(seed, ix, iy + 1);
    let d = lattice(seed, ix + 1, iy + 1);
    let top = a + (b - a) * u;
    let bottom = c + (d - c) * u;
    2.0 * (top + (bottom - top) * v) - 1.0
}

/// Two octaves of value noise at `scale` (lattice spacing in the caller's unit), in about
/// [-1, 1].
pub fn smooth_noise(seed: u64, x: f64, y: f64, scale: f64) -> f64 {
    let (x, y) = (x / scale, y / scale);
    0.7 * value_noise(seed, x, y) + 0.3 * value_noise(seed ^ 0x51ED_270B, 2.1 * x, 2.1 * y)
}

/// Uniform per-cell noise in [-1, 1] (fine texture: carpet fibres, letters on adverts).
pub fn cell_noise(seed: u64, x: f64, y: f64, cell: f64) -> f64 {
    2.0 * lattice(seed, (x / cell).floor() as i64, (y / cell).floor() as i64) - 1.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_bounded_continuous_and_seeded() {
        let mut max_step: f64 = 0.0;
        for i in 0..2000 {
            let x = i as f64 * 0.013;
            let a = value_noise(7, x, 0.3 * x);
            let b = value_noise(7, x + 1e-4, 0.3 * x);
            assert!((-1.0..=1.0).contains(&a));
            max_step = max_step.max((a - b).abs());
        }
        assert!(max_step < 1e-3, "value noise jumps by {max_step}");
        assert_ne!(value_noise(1, 0.5, 0.5), value_noise(2, 0.5, 0.5));
    }
}
