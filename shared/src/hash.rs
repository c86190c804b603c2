//! Layer 0: the stable hash behind config hashes and population digests.

/// 64-bit FNV-1a: the stable, dependency-free hash behind config hashes and population digests
/// (the same bytes give the same hash on every machine and in every version). Hand-written on
/// purpose: the hashes are written into results and checkpoints, so the function must never
/// change under a dependency update, and ten lines pin it better than a crate's version.
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    /// Feeds bytes.
    pub fn eat(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    /// The hash so far.
    pub fn finish(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::Fnv1a;

    #[test]
    fn known_vectors() {
        let hash = |b: &[u8]| {
            let mut h = Fnv1a::default();
            h.eat(b);
            h.finish()
        };
        assert_eq!(hash(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(hash(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(hash(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
