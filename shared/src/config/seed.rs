//! Serde of a u64 seed in a format whose integers are signed 64-bit (TOML): a seed from 2^63 up
//! is written as a string of digits, and read from an integer >= 0 or from such a string. A
//! binary format (not human-readable) carries the u64 as is.

use serde::de::{Error, Visitor};
use serde::{Deserialize, Deserializer, Serializer};
use std::fmt;

/// Writes the seed: an integer below 2^63, else a string of digits (human-readable formats).
pub fn serialize<S: Serializer>(v: &u64, s: S) -> Result<S::Ok, S::Error> {
    if s.is_human_readable() && i64::try_from(*v).is_err() {
        s.serialize_str(&v.to_string())
    } else {
        s.serialize_u64(*v)
    }
}

/// Reads a seed: an integer in 0..=2^64-1 or a string of its digits.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
    if d.is_human_readable() {
        d.deserialize_any(SeedVisitor)
    } else {
        u64::deserialize(d)
    }
}

struct SeedVisitor;

impl Visitor<'_> for SeedVisitor {
    type Value = u64;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(
            f,
            "a seed: an integer in 0..={} (from 2^63 up as a string of digits)",
            u64::MAX
        )
    }

    fn visit_u64<E: Error>(self, v: u64) -> Result<u64, E> {
        Ok(v)
    }

    fn visit_i64<E: Error>(self, v: i64) -> Result<u64, E> {
        u64::try_from(v).map_err(|_| {
            E::custom(format!(
                "seed {v} is negative: a seed is an integer in 0..={}",
                u64::MAX
            ))
        })
    }

    fn visit_str<E: Error>(self, v: &str) -> Result<u64, E> {
        let t = v.trim();
        if !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit()) {
            t.parse::<u64>().map_err(|_| {
                E::custom(format!("seed {t} is out of the u64 range 0..={}", u64::MAX))
            })
        } else {
            Err(E::invalid_value(serde::de::Unexpected::Str(v), &self))
        }
    }
}

/// The same for an optional seed.
pub mod option {
    use serde::de::Visitor;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use std::fmt;

    /// Writes `Some` as [`super::serialize`].
    pub fn serialize<S: Serializer>(v: &Option<u64>, s: S) -> Result<S::Ok, S::Error> {
        if !s.is_human_readable() {
            return v.serialize(s);
        }
        match v {
            Some(v) => super::serialize(v, s),
            None => s.serialize_none(),
        }
    }

    /// Reads a present value as [`super::deserialize`].
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u64>, D::Error> {
        if !d.is_human_readable() {
            return Option::<u64>::deserialize(d);
        }
        d.deserialize_option(OptVisitor)
    }

    struct OptVisitor;

    impl<'de> Visitor<'de> for OptVisitor {
        type Value = Option<u64>;

        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("an optional seed")
        }

        fn visit_none<E: serde::de::Error>(self) -> Result<Option<u64>, E> {
            Ok(None)
        }

        fn visit_unit<E: serde::de::Error>(self) -> Result<Option<u64>, E> {
            Ok(None)
        }

        fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Option<u64>, D::Error> {
            super::deserialize(d).map(Some)
        }
    }
}
