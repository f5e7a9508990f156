//! A seeded generator for world building: NumPy's PCG64 stream (from `sstg-core`) with convenience draws.

use sstg_core::stats::numpy::Pcg64;

/// Seeded random draws. The same seed gives the same world on every machine.
#[derive(Debug, Clone)]
pub struct Rng(Pcg64);

impl Rng {
    /// A generator for `seed`, mixed with a stream label so unrelated draws do not share a sequence.
    pub fn new(seed: u64, stream: &str) -> Self {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in stream.bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        Self(Pcg64::from_seed((u128::from(seed) << 64) | u128::from(h)))
    }

    /// Uniform in [0, 1).
    pub fn f64(&mut self) -> f64 {
        self.0.next_f64()
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f64()
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.f64() < p
    }

    /// Uniform index below `n` (n ≥ 1).
    pub fn index(&mut self, n: usize) -> usize {
        self.0.integer_below(n.max(1) as u64) as usize
    }

    /// A standard normal draw (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.f64().max(1e-300);
        let u2 = self.f64();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A 64-bit draw.
    pub fn u64(&mut self) -> u64 {
        self.0.next_u64()
    }
}

/// A fast generator for per-pixel draws (xoshiro256++, Blackman and Vigna 2019), seeded from an [`Rng`] stream.
///
/// PCG64's 128-bit multiply chains each draw to the last (about 2.4 ns a draw here); a survey's depth camera
/// draws about three times per pixel, over 10⁹ pixels at the paper's resolution, so its pixels draw from this.
#[derive(Debug, Clone)]
pub struct PixelRng([u64; 4]);

impl PixelRng {
    /// A generator seeded with four draws of `rng`.
    pub fn from_rng(rng: &mut Rng) -> Self {
        let mut s = [rng.u64(), rng.u64(), rng.u64(), rng.u64()];
        if s == [0; 4] {
            s[0] = 1; // the one state xoshiro cannot leave
        }
        Self(s)
    }

    /// The next 64-bit output.
    #[inline]
    pub fn u64(&mut self) -> u64 {
        let s = &mut self.0;
        let out = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        out
    }

    /// Uniform in [0, 1) from the top 53 bits.
    #[inline]
    pub fn f64(&mut self) -> f64 {
        (self.u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// True with probability `p`.
    #[inline]
    pub fn chance(&mut self, p: f64) -> bool {
        self.f64() < p
    }

    /// A standard normal draw by the ziggurat method (Marsaglia and Tsang 2000, 128 layers, with Doornik's
    /// independent layer bits): one 64-bit draw and a table lookup on about 98.8 % of draws, no transcendental
    /// function (Box–Muller's logarithm and cosine were a third of a survey's time).
    #[inline]
    pub fn normal(&mut self) -> f64 {
        let z = ziggurat();
        loop {
            let bits = self.u64();
            let i = (bits & 0x7f) as usize;
            // 53 bits above the layer's 7, uniform in [−1, 1).
            let u = 2.0 * ((bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)) - 1.0;
            if u.abs() < z.ratio[i] {
                return u * z.x[i];
            }
            if i == 0 {
                // The tail beyond R (Marsaglia 1964).
                loop {
                    let x = -(self.f64().max(1e-300)).ln() / ZIG_R;
                    let y = -(self.f64().max(1e-300)).ln();
                    if 2.0 * y > x * x {
                        return if u < 0.0 { -(ZIG_R + x) } else { ZIG_R + x };
                    }
                }
            }
            let x = u * z.x[i];
            if z.f[i + 1] + self.f64() * (z.f[i] - z.f[i + 1]) < (-0.5 * x * x).exp() {
                return x;
            }
        }
    }
}

/// The ziggurat's rightmost layer edge and layer area (128 layers of the unnormalised density e^{−x²/2}).
const ZIG_R: f64 = 3.442_619_855_899;
const ZIG_V: f64 = 9.912_563_035_262_17e-3;

/// The layer edges `x` (x[0] = V / f(R), the base layer's equivalent width, x[1] = R, …, x[128] = 0), the
/// density at them, and x[i+1] / x[i], the fraction of layer i under the curve everywhere.
struct Ziggurat {
    x: [f64; 129],
    f: [f64; 129],
    ratio: [f64; 128],
}

fn ziggurat() -> &'static Ziggurat {
    static TABLE: std::sync::OnceLock<Ziggurat> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let f = |x: f64| (-0.5 * x * x).exp();
        let mut x = [0.0; 129];
        x[0] = ZIG_V / f(ZIG_R);
        x[1] = ZIG_R;
        for i in 1..128 {
            x[i + 1] = (-2.0 * (ZIG_V / x[i] + f(x[i])).ln()).sqrt();
        }
        x[128] = 0.0;
        Ziggurat { x, f: x.map(f), ratio: std::array::from_fn(|i| x[i + 1] / x[i]) }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ziggurat's draws are standard normal: mean, variance, tail mass beyond 2σ and 3σ, and the largest
    /// gap between their empirical distribution and Φ (Kolmogorov–Smirnov) on 400,000 draws.
    #[test]
    fn ziggurat_draws_are_standard_normal() {
        let mut rng = PixelRng::from_rng(&mut Rng::new(7, "zig"));
        let n = 400_000;
        let mut v: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        assert!(mean.abs() < 0.006, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        for (k, want) in [(2.0, 0.045_500), (3.0, 0.002_700)] {
            let got = v.iter().filter(|x| x.abs() > k).count() as f64 / n as f64;
            assert!((got / want - 1.0).abs() < 0.1, "beyond {k}σ: {got} against {want}");
        }
        v.sort_by(f64::total_cmp);
        // Φ by the Abramowitz–Stegun 7.1.26 erf (error below 1.5e-7).
        let phi = |x: f64| {
            let t = 1.0 / (1.0 + 0.327_591_1 * x.abs() / std::f64::consts::SQRT_2);
            let poly = t
                * (0.254_829_592
                    + t * (-0.284_496_736 + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
            let erf = 1.0 - poly * (-(x * x) / 2.0).exp();
            0.5 * (1.0 + erf.copysign(x))
        };
        let ks = v.iter().enumerate().map(|(i, x)| (phi(*x) - (i as f64 + 0.5) / n as f64).abs()).fold(0.0, f64::max);
        // The 1 % critical value is 1.63 / √n ≈ 0.0026.
        assert!(ks < 0.0026, "Kolmogorov–Smirnov distance {ks}");
    }
}
