//! Every bundled config parses, validates and evaluates.

use crate::harness::{root, run, stderr};

#[test]
fn every_config_in_configs_parses_and_validates() {
    let mut n = 0;
    for entry in std::fs::read_dir(root().join("configs")).expect("configs/") {
        let path = entry.expect("entry").path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let cfg = ridega::config::ValidConfig::load(&path, &[]);
        assert!(cfg.is_ok(), "{}: {:?}", path.display(), cfg.err());
        n += 1;
    }
    assert!(
        n >= 3,
        "expected paper, smoke and rough-road configs, found {n}"
    );
}

#[test]
fn every_config_simulates_through_the_cli() {
    for name in ["paper", "smoke", "rough-road", "engineering"] {
        let file = format!("configs/{name}.toml");
        let o = run(&["simulate", "--config", &file, "--format", "json"]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
    }
}
