//! The run configuration: what the user writes in TOML, how `--set KEY=VALUE` overrides it, and
//! the checks that turn it into settings every other module can trust.
//!
//! Two stages, as in ripgrep's flags: serde reads the raw file (`deny_unknown_fields`, so a typo
//! is an error, not a silent default), then [`Config::validate`] checks every value once, at the
//! edge, so that the simulation itself cannot fail. Every error names the key and the bad value.
//! Every field documents its unit and default; the defaults are the seed's (Calì & Oliveri 2021,
//! Table I) where it has one. Those doc comments are the configuration reference:
//! [`reference()`] renders them as Markdown (`ridega config reference`, `docs/config.md`).
//!
//! The files: `schema` (the file form, section by section), `scenario` (a `[[scenario]]` and its
//! road as a tagged enum), `set` (`--set`), `load` (reading, path resolution, the canonical
//! TOML and the config hash), `validate` (the checks and what they build), `range` (the
//! physical ranges), `quantity` (the names a constraint or an objective reads), `constraint`
//! (a `[[constraint]]` and its checks), `goal` (an `[[objective]]` term), `valid`
//! ([`ValidConfig`]), `reference` (the Markdown reference) and
//! `error` ([`ConfigError`] and the errors it carries as sources).

pub mod constraint;
mod error;
pub mod goal;
mod load;
pub mod quantity;
mod range;
mod reference;
mod scenario;
mod schema;
pub mod seed;
mod set;
mod valid;
mod validate;

pub use error::{CheckpointEveryError, ConfigError, EndpointError, SetPathError};
pub use load::{profile_copy_path, HASH_VERSION};
pub use range::{canonical_variable, check_param, param_range, short, PhysicalRange};
pub use reference::reference;
pub use scenario::{
    BumpTable, Iso8608Table, LoadCase, Method, MetricKind, ProfileTable, RoadKind, RoadTable,
    ScenarioCommon, ScenarioTable, SineTable,
};
pub use schema::{
    Bound, CheckpointConfig, CheckpointEvery, CheckpointEveryToml, Config, Constraints, Design,
    Emigrants, ExposureConfig, GaConfig, IslandOverride, IslandsConfig, NonlinearConfig, Preset,
    Replacement, Simulation, SpawnKind, SpectralConfig, Suspension, Topology, TopologyName,
    TransportKind, Vehicle, MAX_CHECKPOINT_SECONDS,
};
pub use set::apply_set;
pub use valid::{Scenario, ScenarioRoad, SineWave, ValidConfig};
pub use validate::{
    MAX_GENERATIONS, MAX_PROFILE_LEAD_IN, MAX_SPECTRAL_POINTS, MAX_STEPS, MAX_TOTAL_COMPONENTS,
    PROFILE_LEAD_IN_DECAY,
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::model::{Damper, Params};
    use std::path::Path;

    const PAPER: &str = include_str!("../../../configs/paper.toml");

    /// A profile road's default lead-in: the slowest mode of the config's design decays to 1%
    /// in it (checked against the model's own decay rate), on a tenth-of-a-second grid;
    /// another road's is 0, and an explicit `lead_in` wins.
    #[test]
    fn a_profile_road_defaults_to_the_slowest_mode_s_decay_time() {
        let cfg = Config::parse_with_sets(PAPER, "paper.toml", &[]).expect("parses");
        let t = cfg.profile_lead_in();
        let model = crate::physics::model::Model::new(cfg.params(), cfg.nonlinear.to_model());
        let exact = model.decay_time(PROFILE_LEAD_IN_DECAY);
        eprintln!("paper design: decay to 1% in {exact} s, lead-in {t} s");
        assert!(
            exact > 0.1 && exact <= t && t < exact + 0.1 + 1e-12,
            "{exact} {t}"
        );
        assert_eq!((t * 10.0).round(), t * 10.0, "{t}");
        let (a, _) = model.state_space();
        let sigma = a
            .complex_eigenvalues()
            .iter()
            .map(|l| -l.re)
            .fold(f64::INFINITY, f64::min);
        assert!(((100f64).ln() / sigma - exact).abs() < 1e-12);
        let s = &cfg.scenarios[0];
        assert_eq!(s.lead_in(t), 0.0, "a bump road has no default lead-in");
        let mut p = s.clone();
        p.road = RoadTable::Profile(ProfileTable::default());
        assert_eq!(p.lead_in(t), t);
        p.common.lead_in = Some(0.0);
        assert_eq!(p.lead_in(t), 0.0, "lead_in = 0 stays available");
        // Undamped: no mode decays, the cap.
        let undamped = Config::parse_with_sets(
            PAPER,
            "paper.toml",
            &[
                "vehicle.ct=0".into(),
                "design.csp=0".into(),
                "design.cse=0".into(),
            ],
        )
        .expect("parses");
        assert_eq!(undamped.profile_lead_in(), MAX_PROFILE_LEAD_IN);
    }

    #[test]
    fn a_preset_fills_in_what_the_file_leaves_and_set_keys_always_win() {
        use crate::search::operators::Algorithm;
        let parse = |text: &str, sets: &[&str]| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            Config::parse_with_sets(text, "t.toml", &sets).expect("parses")
        };
        let base = PAPER.replace("[ga]", "[ga]\npreset = \"reliable\"");
        // In the file: the file's own [ga] keys (population 100, ...) stay, the rest is filled.
        let c = parse(&base, &[]);
        assert_eq!(c.ga.algorithm, Algorithm::Cmaes);
        assert_eq!(c.ga.population, 100);
        assert_eq!(c.ga.max_evaluations, 0, "paper.toml sets it");
        // By --set: the preset replaces the file's values of its keys ...
        let c = parse(PAPER, &["ga.preset=\"reliable\""]);
        assert_eq!(
            (
                c.ga.algorithm,
                c.ga.population,
                c.ga.max_evaluations,
                c.ga.window
            ),
            (Algorithm::Cmaes, 20, 5000, 0)
        );
        // ... and any other --set wins, before or after it.
        for sets in [
            ["ga.population=40", "ga.preset=\"reliable\""],
            ["ga.preset=\"reliable\"", "ga.population=40"],
        ] {
            assert_eq!(parse(PAPER, &sets).ga.population, 40);
        }
        // The seed's preset is the defaults: the same hash as no preset.
        let h = |c: Config| c.content_hash().expect("hash");
        assert_eq!(
            h(parse(PAPER, &["ga.preset=\"seed\""])),
            h(parse(PAPER, &[]))
        );
        // A default-valued new key leaves every existing config hash where it was.
        assert_eq!(
            h(parse(PAPER, &["ga.algorithm=\"ga\"", "ga.polish=\"none\""])),
            h(parse(PAPER, &[]))
        );
    }

    /// A run folder's `config.toml` is the resolved config: under a preset, the keys the config
    /// sets back to their defaults (`algorithm = "ga"`, `polish = "none"`) read back as they
    /// were, not as the preset's, in the file and by `--set`.
    #[test]
    fn a_preset_config_written_out_reads_back_to_the_same_config_and_hash() {
        use crate::search::operators::Algorithm;
        use crate::search::polish::Polish;
        let strings = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<String>>();
        let file = PAPER.replace(
            "[ga]",
            "[ga]\npreset = \"reliable\"\nalgorithm = \"ga\"\npolish = \"none\"",
        );
        let sets = strings(&[
            "ga.preset=\"reliable\"",
            "ga.algorithm=\"ga\"",
            "ga.polish=\"none\"",
        ]);
        // What the preset resolves to, spelled out: in the file it leaves paper.toml's own
        // keys (population 100, ...); by --set it replaces them.
        let stops = [
            "ga.constraints=\"feasibility\"",
            "ga.tol_x=1.0",
            "ga.stagnation=100",
        ];
        let in_file = strings(&stops);
        let mut by_set = strings(&stops);
        by_set.extend(strings(&[
            "ga.population=20",
            "ga.max_evaluations=5000",
            "ga.max_generations=1000",
            "ga.window=0",
        ]));
        for (text, sets, spelled) in [
            (file.as_str(), &[][..], in_file),
            (PAPER, &sets[..], by_set),
        ] {
            let c = Config::parse_with_sets(text, "paper.toml", sets).expect("parses");
            assert_eq!((c.ga.algorithm, c.ga.polish), (Algorithm::Ga, Polish::None));
            assert_eq!((c.ga.stagnation, c.ga.tol_x), (Some(100), Some(1.0)));
            assert_eq!(c.ga.preset, Preset::Seed, "expanded at load, not kept");
            let written = c.to_toml().expect("toml");
            assert!(!written.contains("preset"), "{written}");
            let back = Config::parse_with_sets(&written, "config.toml", &[]).expect("reads back");
            assert_eq!(back, c);
            // The hash of a preset config is that of the same keys written out.
            let plain = Config::parse_with_sets(PAPER, "paper.toml", &spelled).expect("parses");
            assert_eq!(plain, c);
            let (c, back) = (
                c.validate().expect("valid"),
                back.validate().expect("valid"),
            );
            assert_eq!(back.hash(), c.hash());
            assert_eq!(plain.validate().expect("valid").hash(), c.hash());
            assert_eq!(back, c);
        }
    }

    #[test]
    fn where_a_run_happens_is_not_hashed_and_is_checked() {
        let islands = include_str!("../../../configs/paper-islands.toml");
        let hash = |sets: &[&str]| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            Config::parse_with_sets(islands, "paper-islands.toml", &sets)
                .expect("parses")
                .content_hash()
                .expect("hashes")
        };
        let moved = [
            "islands.transport=zenoh",
            "islands.listen=tcp/0.0.0.0:7447",
            "islands.spawn=external",
            "islands.join_timeout=5",
            "islands.workers=3",
        ];
        assert_eq!(hash(&[]), hash(&moved));
        assert_ne!(hash(&[]), hash(&["islands.interval=5"]));
        let err = |sets: &[&str]| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            Config::parse_with_sets(islands, "paper-islands.toml", &sets)
                .expect("parses")
                .validate()
                .map(|_| ())
                .map_err(|e| chain(&e))
                .expect_err("refused")
        };
        let e = err(&["islands.spawn=external"]);
        assert!(e.contains("islands.spawn") && e.contains("zenoh"), "{e}");
        let e = err(&["islands.listen=tcp/0.0.0.0:7447"]);
        assert!(e.contains("islands.listen"), "{e}");
        let e = err(&["islands.join_timeout=-1"]);
        assert!(e.contains("islands.join_timeout"), "{e}");
        if cfg!(feature = "zenoh") {
            let e = err(&["islands.transport=zenoh", "islands.spawn=external"]);
            assert!(
                e.contains("islands.listen") && e.contains("required"),
                "{e}"
            );
            let e = err(&["islands.transport=zenoh", "islands.listen=tcp/nohost"]);
            assert!(e.contains("islands.listen") && e.contains("port"), "{e}");
            let e = err(&["islands.transport=zenoh", "islands.workers=0"]);
            assert!(e.contains("islands.workers >= 1"), "{e}");
        } else {
            let e = err(&["islands.transport=zenoh"]);
            assert!(e.contains("--features zenoh"), "{e}");
        }
    }

    fn with(sets: &[&str]) -> Result<ValidConfig, ConfigError> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Config::parse_with_sets(PAPER, "paper.toml", &sets)?.validate()
    }

    #[test]
    fn paper_config_is_the_seed_case() {
        let c = with(&[]).expect("paper");
        assert_eq!(
            c.params(),
            Params {
                damper: Damper::Passive,
                ..Params::seed()
            }
        );
        assert_eq!(c.config().scenarios.len(), 2);
        assert_eq!(c.config().scenarios[0].common.speed_kmh, 27.0);
        assert_eq!(c.config().scenarios[1].common.speed_kmh, 40.0);
        assert!(c.config().nonlinear.tyre_liftoff);
        assert_eq!(
            c.config().bounds["csp"],
            Bound {
                lo: 1800.0,
                hi: 2500.0,
                precision: 0.1
            }
        );
    }

    #[test]
    fn set_overrides_nested_keys_array_entries_and_parses_values() {
        let c = with(&[
            "design.ksp=34000",
            "suspension.damper=skyhook",
            "scenario.1.speed_kmh=60",
            "nonlinear.tyre_liftoff=false",
        ])
        .expect("sets apply");
        assert_eq!(c.config().design.ksp, 34000.0);
        assert_eq!(c.config().suspension.damper, Damper::Skyhook);
        assert_eq!(c.config().scenarios[1].common.speed_kmh, 60.0);
        assert_eq!(c.config().scenarios[0].common.speed_kmh, 27.0);
        assert!(!c.config().nonlinear.tyre_liftoff);
    }

    fn message<T: std::fmt::Debug>(r: Result<T, ConfigError>) -> String {
        match r {
            Ok(_) => panic!("expected an error"),
            Err(e) => chain(&e),
        }
    }

    /// An error and its sources, as the command line prints them (`a: b: c`).
    fn chain(e: &dyn std::error::Error) -> String {
        let mut out = e.to_string();
        let mut source = e.source();
        while let Some(s) = source {
            out.push_str(": ");
            out.push_str(&s.to_string());
            source = s.source();
        }
        out
    }

    #[test]
    fn errors_name_the_key_and_the_value() {
        let m = message(with(&["vehicle.mu=-1"]));
        assert!(m.contains("vehicle.mu") && m.contains("-1"), "{m}");
        let m = message(with(&["design.csp=nan"]));
        assert!(m.contains("design.csp") && m.contains("NaN"), "{m}");
        let m = message(with(&["bounds.ksp.lo=50000"]));
        assert!(m.contains("bounds.ksp.lo") && m.contains("50000"), "{m}");
        let m = message(with(&["simulation.dt=2"]));
        assert!(m.contains("simulation.dt") && m.contains('2'), "{m}");
        let m = message(with(&["simulation.dt=0"]));
        assert!(m.contains("simulation.dt = 0"), "{m}");
        let m = message(with(&["design.foo=1"]));
        assert!(m.contains("foo"), "{m}");
        let m = message(with(&["design.ksp=\"abc\""]));
        assert!(m.contains("ksp") && m.contains("abc"), "{m}");
        let m = message(with(&["scenario.7.speed_kmh=1"]));
        assert!(m.contains("index 7 out of range"), "{m}");
        let m = message(with(&["noequals"]));
        assert!(m.contains("KEY=VALUE"), "{m}");
        let m = message(with(&["simulation.integrator=\"exact\""]));
        assert!(
            m.contains("simulation.integrator") && m.contains("tyre_liftoff"),
            "{m}"
        );
    }

    #[test]
    fn parse_errors_point_at_the_line() {
        let text = PAPER.replace("mu = 25.0", "mu = \"heavy\"");
        let m = message(Config::parse_with_sets(&text, "x.toml", &[]));
        assert!(
            m.starts_with("x.toml: line ") && m.contains("mu = \"heavy\""),
            "{m}"
        );
        let text = PAPER.replace("mu = 25.0", "muu = 25.0");
        let m = message(Config::parse_with_sets(&text, "x.toml", &[]));
        assert!(m.contains("unknown field `muu`"), "{m}");
    }

    #[test]
    fn hash_is_stable_and_changes_with_the_config() {
        let a = with(&[]).expect("paper");
        let b = with(&[]).expect("paper");
        let h = |c: &ValidConfig| c.hash().to_string();
        assert_eq!(h(&a), h(&b));
        assert_eq!(h(&a).len(), 16);
        let c = with(&["design.ksp=30000"]).expect("paper");
        assert_ne!(h(&a), h(&c));
        // Where the run happens is not part of its identity.
        let i = with(&["islands.count=4"]).expect("islands");
        let w = with(&[
            "islands.count=4",
            "islands.workers=2",
            "islands.max_restarts=9",
        ])
        .expect("islands");
        assert_eq!(h(&i), h(&w));
        // The resolved TOML reads back to the same config.
        let back: Config = toml::from_str(&a.to_toml().expect("toml")).expect("round trip");
        assert_eq!(&back, a.config());
    }

    #[test]
    fn a_profile_is_hashed_by_its_bytes_not_by_how_its_path_is_spelled() {
        let tmp = tempfile::Builder::new()
            .prefix("ridega-config-hash-")
            .tempdir()
            .expect("temp dir");
        let dir = tmp.path();
        std::fs::create_dir_all(dir.join("cfg")).expect("temp dir");
        let csv = "distance_m,elevation_m\n0,0\n10,0.01\n20,0\n";
        std::fs::write(dir.join("cfg/site.csv"), csv).expect("profile");
        std::fs::write(dir.join("copy.csv"), csv).expect("copy");
        let text = |path: &str| {
            format!("[[scenario]]\nroad = \"profile\"\nspeed_kmh = 36.0\npath = \"{path}\"\n")
        };
        std::fs::write(dir.join("cfg/a.toml"), text("site.csv")).expect("a");
        std::fs::write(dir.join("b.toml"), text("cfg/site.csv")).expect("b");
        std::fs::write(dir.join("c.toml"), text("copy.csv")).expect("c");
        let hash = |p: &Path| ValidConfig::load(p, &[]).expect("load").hash().to_string();
        let a = hash(&dir.join("cfg/a.toml"));
        assert_eq!(a, hash(&dir.join("cfg/../cfg/a.toml")));
        assert_eq!(a, hash(&dir.join("b.toml")));
        assert_eq!(a, hash(&dir.join("c.toml")), "a copy has the same identity");
        let loaded = ValidConfig::load(&dir.join("b.toml"), &[]).expect("load");
        assert!(loaded.config().scenarios[0]
            .path()
            .is_some_and(|p| p.is_absolute()));
        let (folder, copies) = loaded.for_folder();
        assert_eq!(copies.len(), 1);
        assert_eq!(
            folder.scenarios[0].path().map(|p| p.as_path()),
            Some(Path::new("profiles/0/site.csv"))
        );
        std::fs::write(dir.join("copy.csv"), csv.replace("0.01", "0.02")).expect("edit");
        assert_ne!(
            a,
            hash(&dir.join("c.toml")),
            "other bytes, another identity"
        );
    }

    #[test]
    fn scenario_keys_must_fit_the_road() {
        let m = message(with(&["scenario.0.class=\"C\""]));
        assert!(
            m.contains("scenario[0] (road = \"bump\"): unknown key \"class\"")
                && m.contains("--set scenario.0.class"),
            "{m}"
        );
        let m = message(with(&["scenario.0.method=\"spectral\""]));
        assert!(m.contains("scenario[0].method"), "{m}");
    }

    /// The config hash reads the scenarios as one flat table in the order it always had, so
    /// the road as an enum moved no hash: these are the hashes of the same configs before.
    #[test]
    fn the_config_hash_of_every_road_is_the_one_it_had_before_the_road_became_an_enum() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
        for (file, hash) in [
            ("paper.toml", "bcfcd1bc1d2fd73c"),
            ("paper-islands.toml", "0e81761278e2c7d4"),
            ("rough-road.toml", "4117c3034d54d3f2"),
            ("smoke.toml", "620dd4fe16e1cbe1"),
        ] {
            let c = ValidConfig::load(&root.join(file), &[]).expect("a bundled config");
            assert_eq!(c.hash(), hash, "{file}");
        }
        let tmp = tempfile::Builder::new()
            .prefix("ridega-config-roads-")
            .tempdir()
            .expect("temp dir");
        let csv = "distance_m,elevation_m\n0,0\n10,0.01\n20,0\n";
        std::fs::write(tmp.path().join("p.csv"), csv).expect("profile");
        let text = "seed = 7\n\n\
            [[scenario]]\nname = \"b\"\nroad = \"bump\"\nspeed_kmh = 27.0\nheight = 0.04\n\
            length = 0.06\ncorrection = 2.0\nlead_in = 0.1\n\n\
            [[scenario]]\nroad = \"sine\"\nspeed_kmh = 40.0\nweight = 0.5\nlambda = 1.2\n\
            height = 0.02\nstart = \"rest\"\n\n\
            [[scenario]]\nroad = \"iso8608\"\nspeed_kmh = 50.0\nclass = \"C\"\nroad_seed = 3\n\
            components = 200\nn_min = 0.05\nn_max = 5.0\nmethod = \"spectral\"\n\
            metric = \"wk_rms\"\n\n\
            [[scenario]]\nroad = \"profile\"\nspeed_kmh = 36.0\npath = \"p.csv\"\nwindow = 0.5\n\
            dt = 0.001\nlead_in = 0.0\n";
        std::fs::write(tmp.path().join("all.toml"), text).expect("config");
        let c = ValidConfig::load(&tmp.path().join("all.toml"), &[]).expect("every road");
        assert_eq!(c.hash(), "cac756ca5eb9efc5");
    }

    #[test]
    fn a_design_needs_no_bounds_but_the_ga_does() {
        let text = "[[scenario]]\nroad = \"bump\"\nspeed_kmh = 27.0\n";
        let c = ValidConfig::from_toml_str(text).expect("bounds are optional for one design");
        let m = c.encoding().expect_err("the GA needs bounds").to_string();
        assert!(
            m.contains("ga.variables[0]") && m.contains("bounds.ksp"),
            "{m}"
        );
        let paper = with(&[]).expect("paper");
        let enc = paper.encoding().expect("paper GA");
        assert_eq!(enc.bits(), 51);
    }

    #[test]
    fn seeds_cover_the_whole_u64_range_and_round_trip_through_toml() {
        let c = with(&["seed=18446744073709551615"]).expect("2^64 - 1 is a seed");
        assert_eq!(c.seed(), u64::MAX);
        let text = c.to_toml().expect("writable");
        assert!(text.contains("seed = \"18446744073709551615\""), "{text}");
        let back = ValidConfig::from_toml_str(&text).expect("reads back");
        assert_eq!(back, c);
        assert_eq!(back.hash(), c.hash());
        let c = with(&["seed=9223372036854775808"]).expect("2^63 is a seed");
        assert_eq!(c.seed(), 1 << 63);
        let c = with(&["seed=9223372036854775807"]).expect("2^63 - 1");
        let text = c.to_toml().expect("writable");
        assert!(
            text.contains("seed = 9223372036854775807\n"),
            "an integer: {text}"
        );
        let m = message(with(&["seed=18446744073709551616"]));
        assert!(
            m.contains("18446744073709551616") && m.contains("out of the u64 range"),
            "{m}"
        );
        assert!(!m.contains("invalid type"), "{m}");
        let m = message(with(&["seed=-1"]));
        assert!(m.contains("-1") && m.contains("negative"), "{m}");
        let m = message(with(&["seed=\"12x\""]));
        assert!(m.contains("12x") && m.contains("a seed"), "{m}");
        let iso = "[[scenario]]\nroad = \"iso8608\"\nclass = \"C\"\nspeed_kmh = 50.0\n\
                   road_seed = \"18446744073709551615\"\n";
        let c = ValidConfig::from_toml_str(iso).expect("a road seed of 2^64 - 1");
        assert!(matches!(
            &c.config().scenarios[0].road,
            RoadTable::Iso8608(r) if r.road_seed == Some(u64::MAX)
        ));
        let back = ValidConfig::from_toml_str(&c.to_toml().expect("writable")).expect("reads back");
        assert_eq!(back, c);
    }

    #[test]
    fn sizes_that_allocate_are_bounded() {
        let iso = |extra: &str| {
            format!("[[scenario]]\nroad = \"iso8608\"\nclass = \"C\"\nspeed_kmh = 50.0\n{extra}")
        };
        let m = message(ValidConfig::from_toml_str(&iso(
            "components = 1000000000\n",
        )));
        assert!(
            m.contains("scenario[0].components = 1000000000") && m.contains("1000000"),
            "{m}"
        );
        ValidConfig::from_toml_str(&iso("components = 1000000\n")).expect("the bound itself");
        let many: String = (0..11)
            .map(|i| iso(&format!("name = \"r{i}\"\ncomponents = 1000000\n")))
            .collect();
        let m = message(ValidConfig::from_toml_str(&many));
        assert!(
            m.contains("scenario[10].components") && m.contains("10000000"),
            "{m}"
        );
        let m = message(with(&["simulation.dt=1e-9"]));
        assert!(
            m.contains("simulation.dt = 0.000000001") && m.contains("5e7"),
            "{m}"
        );
        let m = message(with(&["scenario.0.lead_in=1e4"]));
        assert!(
            m.contains("scenario[0].lead_in = 10000") && m.contains("5e7"),
            "{m}"
        );
        // Each scenario within the bound, together above it.
        let m = message(with(&["simulation.window=3000", "simulation.dt=1e-4"]));
        assert!(m.contains("scenario[1]") && m.contains("5e7"), "{m}");
        let m = message(with(&["spectral.points=1000003"]));
        assert!(
            m.contains("spectral.points = 1000003") && m.contains("1000001"),
            "{m}"
        );
        let m = with(&["ga.max_generations=1000001"])
            .expect("validates")
            .encoding()
            .expect_err("too many generations")
            .to_string();
        assert!(
            m.contains("ga.max_generations = 1000001") && m.contains("1000000"),
            "{m}"
        );
    }

    #[test]
    fn a_duplicate_island_override_is_refused() {
        let text = format!(
            "{PAPER}\n[islands]\ncount = 4\n[[islands.island]]\nindex = 1\npopulation = 50\n\
             [[islands.island]]\nindex = 2\n[[islands.island]]\nindex = 1\nelitism = 1\n"
        );
        let m = ValidConfig::from_toml_str(&text)
            .expect("validates")
            .encoding()
            .expect_err("island 1 twice")
            .to_string();
        assert!(
            m.contains("islands.island[2].index = 1") && m.contains("islands.island[0]"),
            "{m}"
        );
    }

    #[test]
    fn messages_name_the_right_thing() {
        for key in ["height", "length", "correction"] {
            let m = message(with(&[&format!("scenario.0.{key}=-1")]));
            assert!(m.contains(&format!("scenario[0].{key} = -1")), "{m}");
            assert!(!m.contains("must be must be"), "{m}");
        }
        let m2 = with(&["bounds.ksp.precision=1e-25"])
            .map(|c| c.encoding().map(|_| ()).map_err(|e| e.to_string()))
            .expect("validates")
            .expect_err("too many bits")
            .to_string();
        assert!(
            m2.contains("ga.variables = [\"ksp\", \"csp\", \"kse\", \"cse\"]")
                && m2.contains("bits")
                && m2.contains("at most 64"),
            "{m2}"
        );
        let text = "# a comment first\nseed = 1\n";
        let m = message(Config::parse_with_sets(text, "x.toml", &[]));
        assert!(
            m.contains("[[scenario]]") && !m.contains("a comment"),
            "{m}"
        );
    }
}
