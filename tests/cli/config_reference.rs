//! `ridega config reference`: the configuration reference generated from the schema, the
//! committed `docs/config.md` that must equal it, and the road keys it documents refused by
//! name on another road.

use crate::harness::{assert_bad_input, root, run, stderr, stdout, temp_dir, write_file};

/// The reference of this build, as `ridega config reference` prints it.
fn reference() -> String {
    let o = run(&["config", "reference"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(o.stderr.is_empty(), "{}", stderr(&o));
    stdout(&o)
}

#[test]
fn config_reference_prints_every_section_as_markdown_and_exits_zero() {
    let text = reference();
    assert!(text.starts_with("# Configuration reference\n"), "{text}");
    for needle in [
        "## `[vehicle]`",
        "## `[[scenario]]` with `road = \"iso8608\"`",
        "## `[[islands.island]]`",
        "| `scenario.speed_kmh` | number |",
        "| `scenario.wavelength` | number |",
        "| `suspension.damper` | string | `\"passive\"` |",
        "| `islands.island.index` | integer |",
        "a mass from 1 to 100000 kg",
    ] {
        assert!(text.contains(needle), "the reference holds {needle:?}");
    }
    let o = run(&["config", "--help"]);
    assert!(o.status.success() && stdout(&o).contains("reference"));
}

/// `docs/config.md` is the output of `ridega config reference`; a schema change that does not
/// regenerate it fails here.
#[test]
fn docs_config_md_is_the_reference_of_this_build() {
    let path = root().join("docs/config.md");
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == reference(),
        "docs/config.md is stale (or missing): regenerate it with\n    \
         cargo run --release -p ridega-coordinator -- config reference > docs/config.md"
    );
}

/// For each road kind, a key that only another road takes is refused, naming the scenario,
/// its road and the key.
#[test]
fn a_key_of_another_road_is_refused_by_name_on_each_road() {
    let dir = temp_dir("road-keys");
    write_file(
        &dir,
        "p.csv",
        "distance_m,elevation_m\n0,0\n50,0.01\n100,0\n",
    );
    for (road, own, other) in [
        ("bump", "height = 0.05", "wavelength = 2.0"),
        ("sine", "wavelength = 2.0", "class = \"C\""),
        ("iso8608", "class = \"C\"", "wavelength = 2.0"),
        ("profile", "path = \"p.csv\"", "length = 0.05"),
    ] {
        let text = format!(
            "[[scenario]]\nroad = \"bump\"\nspeed_kmh = 27.0\n\n\
             [[scenario]]\nroad = \"{road}\"\nspeed_kmh = 40.0\n{own}\n{other}\n"
        );
        let cfg = write_file(&dir, &format!("{road}.toml"), &text);
        let o = run(&["simulate", "-c", cfg.to_str().expect("utf-8")]);
        let key = other.split(" =").next().expect("a key");
        assert_bad_input(
            &o,
            &[
                &format!("scenario[1] (road = \"{road}\"): unknown key \"{key}\""),
                "keys of this road:",
            ],
        );
        // The same config without the stray key loads.
        let ok = write_file(&dir, "ok.toml", &text.replace(&format!("{other}\n"), ""));
        let o = run(&["simulate", "-c", ok.to_str().expect("utf-8")]);
        assert_eq!(o.status.code(), Some(0), "{road}: {}", stderr(&o));
    }
}
