//! The physical ranges of the model's parameters and a scenario's road, and the checks of one
//! number against its range that every message of validation shares.

use crate::config::error::{invalid, ConfigError};
use crate::physics::model::Params;

/// The parameter a design-variable name stands for (`msp` is the seed's name for `ms`).
pub fn canonical_variable(name: &str) -> Option<&'static str> {
    if name == "msp" {
        return Some("ms");
    }
    Params::NAMES.iter().find(|n| **n == name).copied()
}

/// The valid range of a physical value: what a real road vehicle (a light quadricycle to a
/// heavy truck) or road can have, with a wide margin on each side. A value outside it is
/// refused (exit 2) before it reaches the model, whose numbers it would otherwise overflow or
/// underflow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicalRange {
    /// Lowest value.
    pub lo: f64,
    /// Whether `lo` itself is refused (a positive quantity: `(0, hi]`).
    pub lo_open: bool,
    /// Highest value.
    pub hi: f64,
    /// Unit, as the reference writes it.
    pub unit: &'static str,
    /// What the value is.
    pub what: &'static str,
}

impl PhysicalRange {
    /// Masses `mu`, `ms`, `mp`: 1 kg to 100 t.
    pub const MASS: PhysicalRange = PhysicalRange::closed(1.0, 1e5, "kg", "a mass");
    /// Stiffnesses `kt`, `ksp`, `kse`: 10 N/m to 1e8 N/m.
    pub const STIFFNESS: PhysicalRange = PhysicalRange::closed(10.0, 1e8, "N/m", "a stiffness");
    /// Dampings `ct`, `csp`, `cse`, `c_sky`: 0 to 1e6 Ns/m.
    pub const DAMPING: PhysicalRange = PhysicalRange::closed(0.0, 1e6, "Ns/m", "a damping");
    /// `scenario.speed_kmh`: above 0, at most 500 km/h.
    pub const SPEED: PhysicalRange = PhysicalRange::positive(500.0, "km/h", "a speed");
    /// A bump's or sine's `height`: above 0, at most 10 m.
    pub const HEIGHT: PhysicalRange = PhysicalRange::positive(10.0, "m", "a height");
    /// A bump's `length`: above 0, at most 1000 m.
    pub const BUMP_LENGTH: PhysicalRange = PhysicalRange::positive(1000.0, "m", "a length");
    /// A bump's length `correction`: above 0, at most 100.
    pub const CORRECTION: PhysicalRange = PhysicalRange::positive(100.0, "", "a length correction");
    /// A sine's `wavelength`: above 0, at most 10 km.
    pub const WAVELENGTH: PhysicalRange = PhysicalRange::positive(1e4, "m", "a wavelength");
    /// A sine's `lambda` (frequency over the first natural frequency): above 0, at most 1000.
    pub const LAMBDA: PhysicalRange = PhysicalRange::positive(1000.0, "", "a frequency ratio");
    /// An ISO 8608 road's `n_min`, `n_max`: 1e-4 to 1000 cycles/m (the standard's band is
    /// 0.011 to 2.83).
    pub const WAVENUMBER: PhysicalRange =
        PhysicalRange::closed(1e-4, 1e3, "cycles/m", "a spatial frequency");
    /// A travel or deflection (`constraints.max_*`, `nonlinear.bump_stop_travel`): above 0, at
    /// most 10 m.
    pub const TRAVEL: PhysicalRange = PhysicalRange::positive(10.0, "m", "a travel");
    /// `nonlinear.bump_stop_k`: 0 to 1e9 N/m.
    pub const BUMP_STOP_STIFFNESS: PhysicalRange =
        PhysicalRange::closed(0.0, 1e9, "N/m", "a stiffness");
    /// `nonlinear.actuator_max_force`: above 0, at most 1e7 N.
    pub const FORCE: PhysicalRange = PhysicalRange::positive(1e7, "N", "a force");
    const fn closed(lo: f64, hi: f64, unit: &'static str, what: &'static str) -> PhysicalRange {
        PhysicalRange {
            lo,
            lo_open: false,
            hi,
            unit,
            what,
        }
    }

    const fn positive(hi: f64, unit: &'static str, what: &'static str) -> PhysicalRange {
        PhysicalRange {
            lo: 0.0,
            lo_open: true,
            hi,
            unit,
            what,
        }
    }

    /// Whether `v` lies in the range (NaN and infinities never do).
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite() && (v > self.lo || (!self.lo_open && v == self.lo)) && v <= self.hi
    }

    /// `Ok` for a value in the range, else the error naming `key`, the value and the range.
    pub fn check(&self, key: &str, v: f64) -> Result<(), ConfigError> {
        if self.contains(v) {
            Ok(())
        } else {
            Err(invalid(key, short(v), format!("must be {self}")))
        }
    }
}

/// A number as a message shows it: as Rust writes it from 1e-3 to 1e6, else in exponent
/// form (1e-320 as written, not as 320 digits).
pub fn short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-3..1e6).contains(&v.abs()) {
        v.to_string()
    } else {
        format!("{v:e}")
    }
}

impl std::fmt::Display for PhysicalRange {
    /// "a mass from 1 to 100000 kg", "a positive speed of at most 500 km/h".
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        if self.lo_open {
            let noun = self
                .what
                .strip_prefix("a ")
                .or_else(|| self.what.strip_prefix("an "))
                .unwrap_or(self.what);
            write!(f, "a positive {noun} of at most {}{unit}", short(self.hi))
        } else {
            write!(
                f,
                "{} from {} to {}{unit}",
                self.what,
                short(self.lo),
                short(self.hi)
            )
        }
    }
}

/// The physical range of model parameter `name` ([`Params::NAMES`]); `None` for another name.
pub fn param_range(name: &str) -> Option<PhysicalRange> {
    match name {
        "mu" | "ms" | "mp" => Some(PhysicalRange::MASS),
        "kt" | "ksp" | "kse" => Some(PhysicalRange::STIFFNESS),
        "ct" | "csp" | "cse" | "c_sky" => Some(PhysicalRange::DAMPING),
        _ => None,
    }
}

/// Checks a model parameter given as `key` (`vehicle.mu`, `design.ksp`, `bounds.kse.lo`, ...:
/// the parameter is the key's last name, or the one before `.lo`/`.hi`) against its
/// [`param_range`].
pub fn check_param(key: &str, v: f64) -> Result<(), ConfigError> {
    let mut names = key.rsplit('.');
    let last = names.next().unwrap_or(key);
    let name = if matches!(last, "lo" | "hi") {
        names.next().unwrap_or(last)
    } else {
        last
    };
    let name = canonical_variable(name).unwrap_or(name);
    match param_range(name) {
        Some(r) => r.check(key, v),
        None => finite(key, v),
    }
}

pub(crate) fn finite(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(key, v, "must be a finite number"))
    }
}

pub(crate) fn positive(key: &str, v: f64, what: &str) -> Result<(), ConfigError> {
    finite(key, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(invalid(key, v, format!("must be {what}")))
    }
}

pub(crate) fn non_negative(key: &str, v: f64, what: &str) -> Result<(), ConfigError> {
    finite(key, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(key, v, format!("must be {what}")))
    }
}
