//! What a problem declares about its genes, and how chromosomes (bit strings, as in the
//! Sheffield GA Toolbox) decode into them (SPEC §3.4).

use serde::{Deserialize, Serialize};

/// A chromosome: one bit per byte (0 or 1), as the toolbox's `Chrom` rows.
pub type Chromosome = Vec<u8>;

/// One decision variable.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Gene {
    /// A real in `[lo, hi]`.
    Real { lo: f64, hi: f64 },
    /// A whole number in `lo..=hi` (a rule's consequent, its AND/OR).
    Integer { lo: i64, hi: i64 },
}

impl Gene {
    pub fn real(lo: f64, hi: f64) -> Self {
        Gene::Real { lo, hi }
    }

    pub fn lo(&self) -> f64 {
        match *self {
            Gene::Real { lo, .. } => lo,
            Gene::Integer { lo, .. } => lo as f64,
        }
    }

    pub fn hi(&self) -> f64 {
        match *self {
            Gene::Real { hi, .. } => hi,
            Gene::Integer { hi, .. } => hi as f64,
        }
    }

    /// `v` brought inside the gene's domain (rounded for integers).
    pub fn clamp(&self, v: f64) -> f64 {
        match *self {
            Gene::Real { lo, hi } => v.clamp(lo, hi),
            Gene::Integer { lo, hi } => v.round().clamp(lo as f64, hi as f64),
        }
    }
}

/// How genes map to bits: `bits` per real (decoded linearly within bounds, `bs2rv`), the fewest
/// bits that cover an integer's values, plain binary or Gray code.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Encoding {
    pub genes: Vec<Gene>,
    pub bits_per_real: u32,
    pub gray: bool,
}

impl Encoding {
    pub fn new(genes: Vec<Gene>, bits_per_real: u32, gray: bool) -> Self {
        assert!((1..=52).contains(&bits_per_real), "1 to 52 bits per real");
        Self {
            genes,
            bits_per_real,
            gray,
        }
    }

    /// Bits of gene `g`.
    pub fn bits(&self, g: &Gene) -> u32 {
        match *g {
            Gene::Real { .. } => self.bits_per_real,
            Gene::Integer { lo, hi } => {
                let n = (hi - lo + 1).max(1) as u64;
                (64 - (n - 1).leading_zeros()).max(1)
            }
        }
    }

    /// Chromosome length.
    pub fn len(&self) -> usize {
        self.genes.iter().map(|g| self.bits(g) as usize).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.genes.is_empty()
    }

    /// The genes a chromosome encodes.
    pub fn decode(&self, chrom: &[u8]) -> Vec<f64> {
        let mut at = 0;
        self.genes
            .iter()
            .map(|g| {
                let n = self.bits(g) as usize;
                let v = bits_to_int(&chrom[at..at + n], self.gray);
                at += n;
                decode_gene(g, v, n as u32)
            })
            .collect()
    }

    /// A chromosome whose decoding is the nearest representable point to `x`.
    pub fn encode(&self, x: &[f64]) -> Chromosome {
        let mut chrom = Vec::with_capacity(self.len());
        for (g, &v) in self.genes.iter().zip(x) {
            let n = self.bits(g);
            int_to_bits(encode_gene(g, v, n), n, self.gray, &mut chrom);
        }
        chrom
    }
}

/// Integer value of a bit field, most significant bit first; Gray: `b_i = b_{i−1} XOR g_i`.
pub fn bits_to_int(bits: &[u8], gray: bool) -> u64 {
    let mut v = 0u64;
    let mut prev = 0u8;
    for &b in bits {
        let bit = if gray { prev ^ b } else { b };
        prev = bit;
        v = (v << 1) | bit as u64;
    }
    v
}

fn int_to_bits(v: u64, n: u32, gray: bool, out: &mut Chromosome) {
    let code = if gray { v ^ (v >> 1) } else { v };
    for i in (0..n).rev() {
        out.push(((code >> i) & 1) as u8);
    }
}

/// `lo + (hi − lo) · v / (2ⁿ − 1)` for reals (the toolbox's `bs2rv`); integers map the `2ⁿ`
/// codes evenly onto `lo..=hi`.
fn decode_gene(g: &Gene, v: u64, n: u32) -> f64 {
    let top = (1u64 << n) - 1;
    match *g {
        Gene::Real { lo, hi } => lo + (hi - lo) * v as f64 / top as f64,
        Gene::Integer { lo, hi } => {
            let count = (hi - lo + 1) as u64;
            (lo + ((v as u128 * count as u128) >> n) as i64).min(hi) as f64
        }
    }
}

fn encode_gene(g: &Gene, x: f64, n: u32) -> u64 {
    let top = (1u64 << n) - 1;
    match *g {
        Gene::Real { lo, hi } => {
            let u = if hi > lo {
                ((x - lo) / (hi - lo)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (u * top as f64).round() as u64
        }
        Gene::Integer { lo, hi } => {
            let count = (hi - lo + 1) as u64;
            let k = (x.round() as i64).clamp(lo, hi) - lo;
            // The first code that decodes to k.
            ((k as u128 * (1u128 << n)).div_ceil(count as u128)) as u64
        }
    }
}
