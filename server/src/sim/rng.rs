//! A small seeded generator (SplitMix64) for the simulator: a cohort built
//! from seed 7 today is the same cohort in every later version, which no
//! general-purpose RNG crate promises across releases.

#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed ^ 0x9E37_79B9_7F4A_7C15)
    }

    /// An independent stream for a named part (subject, board, noise…).
    pub fn fork(&self, salt: u64) -> Rng {
        let mut r = Rng(self.0 ^ salt.wrapping_mul(0xD1B5_4A32_D192_ED03));
        r.next_u64();
        r
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A uniformly random rotation (unit quaternion, w x y z).
    pub fn rotation(&mut self) -> [f64; 4] {
        let q = [self.normal(), self.normal(), self.normal(), self.normal()];
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        q.map(|v| v / n)
    }
}

/// Smooth random signal: a sum of a few sinusoids with random phases,
/// unit RMS, frequencies in [f_lo, f_hi] Hz. Evaluated at any t.
#[derive(Clone, Debug)]
pub struct Smooth {
    parts: Vec<(f64, f64, f64)>,
}

impl Smooth {
    pub fn new(rng: &mut Rng, f_lo: f64, f_hi: f64) -> Self {
        let n = 5;
        let amp = (2.0 / n as f64).sqrt();
        Smooth {
            parts: (0..n)
                .map(|_| (amp, std::f64::consts::TAU * rng.range(f_lo, f_hi), rng.range(0.0, std::f64::consts::TAU)))
                .collect(),
        }
    }

    pub fn at(&self, t: f64) -> f64 {
        self.parts.iter().map(|(a, w, p)| a * (w * t + p).sin()).sum()
    }
}
