//! NumPy's random generator and reductions, bit for bit, so the authors' seeded intervals reproduce.
//!
//! `np.random.default_rng(seed)` is PCG64 (XSL-RR 128/64) seeded through `SeedSequence(seed)`;
//! `Generator.integers(0, n)` and `Generator.choice(a)` draw 32-bit words with Lemire's bounded method when
//! `n ≤ 2³²`. `np.mean` sums with pairwise summation and `np.quantile` interpolates linearly. Each piece
//! follows NumPy's C source (`bit_generator.pyx`, `pcg64.h`, `distributions.c`, `loops_utils.h`).

const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
const XSHIFT: u32 = 16;
const POOL_SIZE: usize = 4;
/// PCG_DEFAULT_MULTIPLIER_128 = (2549297995355413924 << 64) + 4865540595714422341.
const PCG_MULTIPLIER: u128 = 0x2360_ed05_1fc6_5da4_4385_df64_9fcc_f645;

fn hashmix(value: u32, hash_const: &mut u32) -> u32 {
    let mut v = value ^ *hash_const;
    *hash_const = hash_const.wrapping_mul(MULT_A);
    v = v.wrapping_mul(*hash_const);
    v ^ (v >> XSHIFT)
}

fn mix(x: u32, y: u32) -> u32 {
    let r = MIX_MULT_L.wrapping_mul(x).wrapping_sub(MIX_MULT_R.wrapping_mul(y));
    r ^ (r >> XSHIFT)
}

/// NumPy's `SeedSequence` for an integer entropy with no spawn key.
#[derive(Debug, Clone)]
pub struct SeedSequence {
    pool: [u32; POOL_SIZE],
}

impl SeedSequence {
    /// `SeedSequence(entropy)`.
    pub fn new(entropy: u128) -> Self {
        // The integer as little-endian 32-bit words; zero is one word.
        let mut words = Vec::new();
        let mut n = entropy;
        loop {
            words.push(n as u32);
            n >>= 32;
            if n == 0 {
                break;
            }
        }
        let mut pool = [0u32; POOL_SIZE];
        let mut hash_const = INIT_A;
        for (i, slot) in pool.iter_mut().enumerate() {
            *slot = hashmix(words.get(i).copied().unwrap_or(0), &mut hash_const);
        }
        for i_src in 0..POOL_SIZE {
            for i_dst in 0..POOL_SIZE {
                if i_src != i_dst {
                    let h = hashmix(pool[i_src], &mut hash_const);
                    pool[i_dst] = mix(pool[i_dst], h);
                }
            }
        }
        for &word in words.iter().skip(POOL_SIZE) {
            for slot in &mut pool {
                let h = hashmix(word, &mut hash_const);
                *slot = mix(*slot, h);
            }
        }
        Self { pool }
    }

    /// `generate_state(n_words, np.uint32)`.
    pub fn generate_state_u32(&self, n_words: usize) -> Vec<u32> {
        let mut hash_const = INIT_B;
        (0..n_words)
            .map(|i| {
                let mut v = self.pool[i % POOL_SIZE] ^ hash_const;
                hash_const = hash_const.wrapping_mul(MULT_B);
                v = v.wrapping_mul(hash_const);
                v ^ (v >> XSHIFT)
            })
            .collect()
    }

    /// `generate_state(n_words, np.uint64)`: pairs of 32-bit words, little-endian.
    pub fn generate_state_u64(&self, n_words: usize) -> Vec<u64> {
        self.generate_state_u32(2 * n_words)
            .chunks_exact(2)
            .map(|p| u64::from(p[0]) | (u64::from(p[1]) << 32))
            .collect()
    }
}

/// NumPy's `PCG64` bit generator, with its buffered 32-bit output.
#[derive(Debug, Clone)]
pub struct Pcg64 {
    state: u128,
    inc: u128,
    buffered_u32: Option<u32>,
}

impl Pcg64 {
    /// `np.random.default_rng(seed).bit_generator`.
    pub fn from_seed(seed: u128) -> Self {
        let words = SeedSequence::new(seed).generate_state_u64(4);
        let initstate = (u128::from(words[0]) << 64) | u128::from(words[1]);
        let initseq = (u128::from(words[2]) << 64) | u128::from(words[3]);
        let mut rng = Self { state: 0, inc: (initseq << 1) | 1, buffered_u32: None };
        rng.step();
        rng.state = rng.state.wrapping_add(initstate);
        rng.step();
        rng
    }

    fn step(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULTIPLIER).wrapping_add(self.inc);
    }

    /// The next 64-bit output.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.step();
        let s = self.state;
        let xored = ((s >> 64) as u64) ^ (s as u64);
        xored.rotate_right((s >> 122) as u32)
    }

    /// The next 32-bit output: the low half of a fresh 64-bit word, then its high half.
    pub fn next_u32(&mut self) -> u32 {
        if let Some(high) = self.buffered_u32.take() {
            return high;
        }
        let next = self.next_u64();
        self.buffered_u32 = Some((next >> 32) as u32);
        next as u32
    }

    /// `Generator.random()`: a double in [0, 1) from the top 53 bits of a 64-bit word.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// `Generator.integers(0, n)` for one value, `1 ≤ n ≤ 2³²` (NumPy's `buffered_bounded_lemire_uint32`).
    ///
    /// For n = 1 NumPy returns 0 without drawing, and so does this.
    pub fn integer_below(&mut self, n: u64) -> u64 {
        debug_assert!((1..=1 << 32).contains(&n));
        let rng = n - 1;
        if rng == 0 {
            return 0;
        }
        if rng == u64::from(u32::MAX) {
            return u64::from(self.next_u32());
        }
        let rng = rng as u32;
        let rng_excl = rng + 1;
        let mut m = u64::from(self.next_u32()) * u64::from(rng_excl);
        let mut leftover = m as u32;
        if leftover < rng_excl {
            let threshold = (u32::MAX - rng) % rng_excl;
            while leftover < threshold {
                m = u64::from(self.next_u32()) * u64::from(rng_excl);
                leftover = m as u32;
            }
        }
        m >> 32
    }

    /// `out[i] = values[integer_below(values.len())]` for each slot in turn: the draws of `choice(values,
    /// out.len())`.
    pub fn resample(&mut self, values: &[f64], out: &mut [f64]) {
        self.each_below(values.len() as u64, out.len(), |i, k| out[i] = values[k as usize]);
    }

    /// `put(i, integer_below(n))` for `i` in `0..count`: the same draws as that loop, with the bound's
    /// constants computed once and the 32-bit buffer kept in a register (half the time of the loop).
    #[inline]
    fn each_below(&mut self, n: u64, count: usize, mut put: impl FnMut(usize, u64)) {
        if n <= 1 || n > u64::from(u32::MAX) {
            for i in 0..count {
                put(i, self.integer_below(n));
            }
            return;
        }
        // As `integer_below`: a draw is kept when its low word is at least (2³² − n) mod n (only a low word
        // below n can fall short, and that threshold is below n).
        let bound = n as u32;
        let threshold = (u32::MAX - (bound - 1)) % bound;
        let mut buffered = self.buffered_u32.take();
        for i in 0..count {
            let m = loop {
                let r = if let Some(high) = buffered.take() {
                    high
                } else {
                    let word = self.next_u64();
                    buffered = Some((word >> 32) as u32);
                    word as u32
                };
                let m = u64::from(r) * u64::from(bound);
                if m as u32 >= threshold {
                    break m;
                }
            };
            put(i, m >> 32);
        }
        self.buffered_u32 = buffered;
    }
}

/// NumPy's pairwise summation of `f64` (blocks of 128, eight accumulators), as `np.sum` and `np.mean` use.
pub fn pairwise_sum(a: &[f64]) -> f64 {
    const BLOCK: usize = 128;
    let n = a.len();
    if n < 8 {
        let mut res = 0.0;
        for &x in a {
            res += x;
        }
        res
    } else if n <= BLOCK {
        let mut r = [0.0; 8];
        r.copy_from_slice(&a[..8]);
        let mut i = 8;
        while i < n - (n % 8) {
            for (j, acc) in r.iter_mut().enumerate() {
                *acc += a[i + j];
            }
            i += 8;
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for &x in &a[i..] {
            res += x;
        }
        res
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        pairwise_sum(&a[..n2]) + pairwise_sum(&a[n2..])
    }
}

/// `np.mean` of a non-empty slice.
pub fn mean(a: &[f64]) -> f64 {
    (0.0 + pairwise_sum(a)) / a.len() as f64
}

/// `np.quantile(a, q)` with the default linear method on a **sorted**, non-empty slice.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    let n = sorted.len();
    let virtual_index = (n - 1) as f64 * q;
    let prev = (virtual_index.floor() as usize).min(n - 1);
    let next = (prev + 1).min(n - 1);
    let gamma = virtual_index - prev as f64;
    let (a, b) = (sorted[prev], sorted[next]);
    let diff = b - a;
    if gamma >= 0.5 { b - diff * (1.0 - gamma) } else { a + diff * gamma }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bulk draws are the one-at-a-time draws, rejections included (n = 3·10⁹ rejects about 30 % of low
    /// words), and leave the generator where the loop leaves it (its 32-bit buffer too).
    #[test]
    fn bulk_draws_equal_one_at_a_time() {
        for (seed, n, count) in
            [(0, 1, 5), (1, 2, 9), (2, 3, 1000), (3, 1000, 10_001), (4, 3_000_000_000, 5000), (5, 1 << 32, 77)]
        {
            let (mut one, mut bulk) = (Pcg64::from_seed(seed), Pcg64::from_seed(seed));
            // Start both with a half-used 64-bit word.
            let _ = (one.next_u32(), bulk.next_u32());
            let want: Vec<u64> = (0..count).map(|_| one.integer_below(n)).collect();
            let mut got = vec![0; count];
            bulk.each_below(n, count, |i, k| got[i] = k);
            assert_eq!(got, want, "n {n}");
            assert_eq!(bulk.next_u32(), one.next_u32(), "n {n}: the generators part");
        }
        let values = [0.5, 1.5, 2.5];
        let (mut one, mut bulk) = (Pcg64::from_seed(9), Pcg64::from_seed(9));
        let want: Vec<f64> = (0..50).map(|_| values[one.integer_below(3) as usize]).collect();
        let mut got = vec![0.0; 50];
        bulk.resample(&values, &mut got);
        assert_eq!(got, want);
    }

    /// REFERENCE.md §7 golden: `default_rng(0).choice([10, 20, 30], (2, 3))` = `[[30, 20, 20], [10, 10, 10]]`.
    #[test]
    fn choice_matches_numpy_golden() {
        let mut rng = Pcg64::from_seed(0);
        let pop = [10, 20, 30];
        let drawn: Vec<i32> = (0..6).map(|_| pop[rng.integer_below(3) as usize]).collect();
        assert_eq!(drawn, vec![30, 20, 20, 10, 10, 10]);
    }

    /// Values printed by NumPy 2.4.6: `default_rng(0).bit_generator.random_raw(2)`,
    /// `default_rng(20260719).integers(0, 1000, 8)`, `default_rng(2**70 + 5).integers(0, 7, 8)` (a three-word
    /// seed) and `default_rng(3).integers(0, 2**32, 4)` (the full 32-bit range, no rejection).
    #[test]
    fn streams_match_numpy() {
        let mut rng = Pcg64::from_seed(0);
        assert_eq!([rng.next_u64(), rng.next_u64()], [0xa30f_ebcf_d9c2_825f, 0x4510_bdf8_82d9_d721]);
        let mut rng = Pcg64::from_seed(20_260_719);
        let v: Vec<u64> = (0..8).map(|_| rng.integer_below(1000)).collect();
        assert_eq!(v, vec![978, 414, 869, 804, 753, 27, 271, 483]);
        let mut rng = Pcg64::from_seed((1 << 70) + 5);
        let v: Vec<u64> = (0..8).map(|_| rng.integer_below(7)).collect();
        assert_eq!(v, vec![3, 1, 3, 1, 2, 4, 6, 1]);
        let mut rng = Pcg64::from_seed(3);
        let v: Vec<u64> = (0..4).map(|_| rng.integer_below(1 << 32)).collect();
        assert_eq!(v, vec![3_485_385_464, 367_860_371, 770_692_085, 1_017_093_381]);
    }

    #[test]
    fn pairwise_sum_of_small_and_large_slices() {
        assert_eq!(pairwise_sum(&[]), 0.0);
        assert_eq!(pairwise_sum(&[1.0, 2.0, 3.0]), 6.0);
        let ones = vec![1.0; 1000];
        assert_eq!(pairwise_sum(&ones), 1000.0);
        let v: Vec<f64> = (0..300).map(f64::from).collect();
        assert_eq!(pairwise_sum(&v), 44850.0);
    }

    /// Linear quantiles: of [0, 1, 2, 3] the 0.5 quantile is 1.5 and the 0.975 quantile is 2.925.
    #[test]
    fn linear_quantiles() {
        let s = [0.0, 1.0, 2.0, 3.0];
        assert_eq!(quantile_sorted(&s, 0.5), 1.5);
        assert!((quantile_sorted(&s, 0.975) - 2.925).abs() < 1e-15);
        assert_eq!(quantile_sorted(&s, 0.0), 0.0);
        assert_eq!(quantile_sorted(&s, 1.0), 3.0);
        assert_eq!(quantile_sorted(&[4.0], 0.025), 4.0);
    }
}
