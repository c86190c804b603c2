//! A run folder's `best.toml`: the folder's config (the form its `config.toml` holds, profile
//! paths relative to the folder) with `[design]` set to the run's best design, so that
//! `ridega simulate --config DIR/best.toml` evaluates that design on the run's own scenarios
//! and prints the objective `result.json` holds for it.

use ridega::config::{Config, Design, ValidConfig};
use std::collections::BTreeMap;

/// The file name of a run folder's best design as a config.
pub const BEST_TOML: &str = "best.toml";

/// The folder form of `cfg` with every design variable of `design` (name -> decoded value, as
/// `result.json`'s `best.design`) set in `[design]`: the stiffnesses and dampings, and the
/// masses or tyre values when they are design variables.
pub fn best_config(cfg: &ValidConfig, design: &BTreeMap<String, f64>) -> Config {
    let (mut c, _) = cfg.for_folder();
    for (name, &v) in design {
        set_design(&mut c.design, name, v);
    }
    c
}

/// Sets the `[design]` value of a design variable; false for a name that is not one.
fn set_design(d: &mut Design, name: &str, v: f64) -> bool {
    match name {
        "ksp" => d.ksp = v,
        "csp" => d.csp = v,
        "kse" => d.kse = v,
        "cse" => d.cse = v,
        "c_sky" => d.c_sky = v,
        "mu" => d.mu = Some(v),
        "ms" => d.ms = Some(v),
        "mp" => d.mp = Some(v),
        "kt" => d.kt = Some(v),
        "ct" => d.ct = Some(v),
        _ => return false,
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_model_parameter_is_a_design_key() {
        let mut d = Design::default();
        for name in ridega::physics::model::Params::NAMES {
            if name == "damper" {
                continue;
            }
            assert!(set_design(&mut d, name, 1.5), "{name}");
        }
        assert!(!set_design(&mut d, "rho", 1.0));
        assert_eq!((d.ksp, d.mp, d.ct), (1.5, Some(1.5), Some(1.5)));
    }

    #[test]
    fn the_best_config_gives_the_best_design_s_parameters() {
        let cfg = ValidConfig::from_toml_str(
            "[ga]\nvariables = [\"ksp\", \"ms\"]\n[bounds]\n\
             ksp = { lo = 10000.0, hi = 40000.0, precision = 1.0 }\n\
             ms = { lo = 200.0, hi = 400.0, precision = 0.25 }\n\
             [[scenario]]\nname = \"bump\"\nroad = \"bump\"\nspeed_kmh = 27.0\n",
        )
        .expect("config");
        let design = BTreeMap::from([("ksp".to_string(), 31234.5), ("ms".to_string(), 321.25)]);
        let text = best_config(&cfg, &design).to_toml().expect("toml");
        let back = ValidConfig::from_toml_str(&text).expect("valid");
        let mut want = cfg.params();
        want.ksp = 31234.5;
        want.ms = 321.25;
        assert_eq!(back.params(), want);
    }
}
