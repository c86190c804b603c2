//! The chromosome encoding: every design variable on a uniform grid over its bounds, the
//! fields' grid indices packed into one bit string of at most 64 bits, held in a `u64` (bit 0 is
//! the *last* bit of the string, so "the last k bits" are the low k bits). Every algorithm of the
//! search works on this grid, so a member of one population is a member of any other.

use crate::search::params::{invalid, GaError};
use serde::{Deserialize, Serialize};

/// A chromosome: the bit string in the low bits of a `u64`.
pub type Chromosome = u64;

/// One field of the chromosome: a design variable on a uniform grid over [lo, hi].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Field {
    /// Variable name.
    pub name: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Requested resolution.
    pub precision: f64,
    /// Bits: ceil(log2((hi - lo) / precision + 1)).
    pub bits: u32,
}

impl Field {
    /// A field from its bounds and resolution (validated by the caller: lo < hi, precision > 0).
    pub fn new(name: &str, lo: f64, hi: f64, precision: f64) -> Field {
        let levels = (hi - lo) / precision + 1.0;
        // Guard the ceil against rounding: 30001 levels need 15 bits, 2^15 = 32768 levels.
        let mut bits = levels.log2().ceil().max(1.0) as u32;
        while bits > 1 && 2f64.powi(bits as i32 - 1) >= levels {
            bits -= 1;
        }
        while 2f64.powi(bits as i32) < levels {
            bits += 1;
        }
        Field {
            name: name.to_string(),
            lo,
            hi,
            precision,
            bits,
        }
    }

    /// x = lo + (hi - lo) k / (2^bits - 1).
    pub fn decode(&self, k: u64) -> f64 {
        let max = ((1u128 << self.bits) - 1) as f64;
        self.lo + (self.hi - self.lo) * (k as f64) / max
    }

    /// The nearest grid index of x (clamped into the bounds).
    pub fn encode(&self, x: f64) -> u64 {
        let max = ((1u128 << self.bits) - 1) as f64;
        let k = ((x - self.lo) / (self.hi - self.lo) * max).round();
        k.clamp(0.0, max) as u64
    }
}

/// The chromosome layout: fields in order, the first field in the most significant bits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Encoding {
    fields: Vec<Field>,
    bits: u32,
}

impl Encoding {
    /// A layout from fields; at most 64 bits in all.
    pub fn new(fields: Vec<Field>) -> Result<Encoding, GaError> {
        if fields.is_empty() {
            return Err(invalid(
                "ga.variables",
                "[]",
                "at least one design variable",
            ));
        }
        let bits: u32 = fields.iter().map(|f| f.bits).sum();
        if bits > 64 {
            let names: Vec<String> = fields.iter().map(|f| format!("\"{}\"", f.name)).collect();
            let each: Vec<String> = fields
                .iter()
                .map(|f| format!("{} {}", f.name, f.bits))
                .collect();
            return Err(invalid(
                "ga.variables",
                format!("[{}]", names.join(", ")),
                &format!(
                    "the chromosome needs {bits} bits ({}), at most 64: coarsen a \
                     bounds.<var>.precision or drop a variable",
                    each.join(" + ")
                ),
            ));
        }
        Ok(Encoding { fields, bits })
    }

    /// Total bits.
    pub fn bits(&self) -> u32 {
        self.bits
    }

    /// The fields.
    pub fn fields(&self) -> &[Field] {
        &self.fields
    }

    /// Mask of the valid bits.
    pub fn mask(&self) -> u64 {
        if self.bits == 64 {
            u64::MAX
        } else {
            (1u64 << self.bits) - 1
        }
    }

    /// Decoded variable values, in field order.
    pub fn decode(&self, c: Chromosome) -> Vec<f64> {
        let mut shift = self.bits;
        self.fields
            .iter()
            .map(|f| {
                shift -= f.bits;
                let k = (c >> shift) & ((1u64 << f.bits) - 1);
                f.decode(k)
            })
            .collect()
    }

    /// The chromosome of the nearest grid point of `x` (one value per field).
    pub fn encode(&self, x: &[f64]) -> Chromosome {
        let mut c = 0u64;
        for (f, &v) in self.fields.iter().zip(x) {
            c = (c << f.bits) | f.encode(v);
        }
        c
    }

    /// The grid index of every field of a chromosome, in field order.
    pub fn indices(&self, c: Chromosome) -> Vec<u64> {
        let mut shift = self.bits;
        self.fields
            .iter()
            .map(|f| {
                shift -= f.bits;
                (c >> shift) & ((1u64 << f.bits) - 1)
            })
            .collect()
    }

    /// The chromosome of grid indices (one per field, each clamped into its field).
    pub fn from_indices(&self, k: &[u64]) -> Chromosome {
        let mut c = 0u64;
        for (f, &v) in self.fields.iter().zip(k) {
            c = (c << f.bits) | v.min((1u64 << f.bits) - 1);
        }
        c
    }

    /// Unit coordinates of a chromosome: each field's index over its largest, in [0, 1].
    pub fn unit(&self, c: Chromosome) -> Vec<f64> {
        self.fields
            .iter()
            .zip(self.indices(c))
            .map(|(f, k)| k as f64 / ((1u64 << f.bits) - 1) as f64)
            .collect()
    }

    /// The chromosome of the grid point nearest to unit coordinates `u` (clamped into the box):
    /// how the real-coded algorithms put a design on the chromosome's grid.
    pub fn from_unit(&self, u: &[f64]) -> Chromosome {
        let k: Vec<u64> = self
            .fields
            .iter()
            .zip(u)
            .map(|(f, &v)| {
                let max = ((1u64 << f.bits) - 1) as f64;
                let v = if v.is_nan() { 0.5 } else { v };
                (v.clamp(0.0, 1.0) * max).round() as u64
            })
            .collect();
        self.from_indices(&k)
    }

    /// The bit string, first bit first.
    pub fn to_bits(&self, c: Chromosome) -> String {
        (0..self.bits)
            .rev()
            .map(|i| if (c >> i) & 1 == 1 { '1' } else { '0' })
            .collect()
    }

    /// Parses a bit string of the right length.
    pub fn from_bits(&self, s: &str) -> Option<Chromosome> {
        if s.len() != self.bits as usize {
            return None;
        }
        let mut c = 0u64;
        for ch in s.chars() {
            c = (c << 1)
                | match ch {
                    '0' => 0,
                    '1' => 1,
                    _ => return None,
                };
        }
        Some(c)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The paper's four variables at their resolutions: 51 bits.
    pub(crate) fn paper_encoding() -> Encoding {
        Encoding::new(vec![
            Field::new("ksp", 10000.0, 40000.0, 1.0),
            Field::new("csp", 1800.0, 2500.0, 0.1),
            Field::new("kse", 3000.0, 6500.0, 1.0),
            Field::new("cse", 1000.0, 3000.0, 1.0),
        ])
        .expect("51 bits fit")
    }

    #[test]
    fn paper_bounds_give_fifty_one_bits() {
        let e = paper_encoding();
        let bits: Vec<u32> = e.fields().iter().map(|f| f.bits).collect();
        assert_eq!(bits, vec![15, 13, 12, 11]);
        assert_eq!(e.bits(), 51);
        // Exact powers: 0..=7 in steps of 1 is 8 levels = 3 bits, not 4.
        assert_eq!(Field::new("x", 0.0, 7.0, 1.0).bits, 3);
        assert_eq!(Field::new("x", 0.0, 8.0, 1.0).bits, 4);
    }

    #[test]
    fn decode_spans_the_bounds_and_encode_inverts_it() {
        let e = paper_encoding();
        assert_eq!(e.decode(0), vec![10000.0, 1800.0, 3000.0, 1000.0]);
        assert_eq!(e.decode(e.mask()), vec![40000.0, 2500.0, 6500.0, 3000.0]);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..1000 {
            let c = rng.random::<u64>() & e.mask();
            let x = e.decode(c);
            for (v, f) in x.iter().zip(e.fields()) {
                assert!(*v >= f.lo && *v <= f.hi);
            }
            assert_eq!(e.encode(&x), c);
            assert_eq!(e.from_bits(&e.to_bits(c)), Some(c));
        }
        // Resolution: one step of ksp is (40000 - 10000) / 32767 <= precision 1.
        let f = &e.fields()[0];
        assert!(f.decode(1) - f.decode(0) <= f.precision);
    }
}
