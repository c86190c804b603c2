//! `ridega bench`: the figures are reported with their conditions (no figure is asserted).

use crate::harness::{assert_exit, ridega, run, run_json, stderr, stdout, SMOKE};

/// `bench ga`: the kernel and the three searches (single, islands in-process, islands on
/// workers) on 1 and 2 threads, each with its ratio to the kernel and its kernel share; the
/// searches of one config give the same result on any thread count and placement.
#[test]
fn bench_ga_reports_every_search_against_the_kernel_on_both_thread_counts() {
    let d = crate::harness::temp_dir("bench-ga");
    let islands = d.join("islands.toml");
    std::fs::write(
        &islands,
        std::fs::read_to_string(crate::harness::root().join(SMOKE)).expect("smoke")
            + "\n[islands]\ncount = 3\nworkers = 2\ninterval = 2\n",
    )
    .expect("writes");
    let o = ridega()
        .args(["bench", "ga", "--config", SMOKE, "--islands-config"])
        .arg(&islands)
        .args([
            "--generations",
            "4",
            "--rounds",
            "2",
            "--evals",
            "32",
            "--format",
            "json",
        ])
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("json");
    assert!(doc["conditions"]
        .as_str()
        .expect("conditions")
        .contains("smoke.toml"));
    let kernel = doc["kernel"].as_array().expect("kernel");
    assert_eq!(kernel.len(), 2);
    let searches = doc["searches"].as_array().expect("searches");
    assert_eq!(searches.len(), 6);
    for s in searches {
        let f = |k: &str| s[k].as_f64().unwrap_or_else(|| panic!("{k} in {s}"));
        assert!(f("evaluations_per_second") > 0.0 && f("kernel_evaluations_per_second") > 0.0);
        let ratio = f("ratio");
        assert!(
            (ratio - f("evaluations_per_second") / f("kernel_evaluations_per_second")).abs()
                < 1e-9 * ratio
        );
        let share = f("kernel_share");
        assert!(share > 0.0 && share <= 1.0 + 1e-9, "{s}");
        // One paired ratio per round, their median reported.
        let paired: Vec<f64> = s["paired_ratios"]
            .as_array()
            .expect("paired_ratios")
            .iter()
            .map(|v| v.as_f64().expect("a ratio"))
            .collect();
        assert_eq!(paired.len(), 2, "{s}");
        assert!(paired.iter().all(|&r| r > 0.0), "{s}");
        let mid = 0.5 * (paired[0] + paired[1]);
        assert!((f("paired_ratio_median") - mid).abs() < 1e-12 * mid, "{s}");
        assert_eq!(s["generations"], 4, "{s}");
        let same = searches
            .iter()
            .filter(|t| t["search"] == s["search"])
            .collect::<Vec<_>>();
        assert_eq!(same.len(), 2, "1 and 2 threads");
        assert_eq!(same[0]["evaluations"], same[1]["evaluations"], "{s}");
    }
    // In-process and on workers: the same islands, the same evaluations.
    let by = |name: &str| {
        searches
            .iter()
            .find(|s| s["search"] == name)
            .unwrap_or_else(|| panic!("no {name}"))
    };
    assert_eq!(
        by("islands-in-process")["evaluations"],
        by("islands-workers")["evaluations"]
    );
    assert_eq!(doc["ratios"].as_object().map(|r| r.len()), Some(6));
    // The single-population rows of earlier versions, with their keys.
    let runs = doc["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), 2);
    for (r, threads) in runs.iter().zip([1, 2]) {
        assert_eq!(r["threads"], threads);
        assert_eq!(r["generations"], 4);
        let share = r["evaluation_share"].as_f64().expect("share");
        assert!(share > 0.0 && share <= 1.0 + 1e-9, "{share}");
        assert_eq!(r["best"], runs[0]["best"]);
        assert_eq!(r["evaluations"], runs[0]["evaluations"]);
    }
}

/// An island config without `[islands]` is bad input for `bench ga`, named.
#[test]
fn bench_ga_needs_an_island_config() {
    let o = ridega()
        .args([
            "bench",
            "ga",
            "--config",
            SMOKE,
            "--islands-config",
            SMOKE,
            "--generations",
            "2",
        ])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("[islands]"), "{}", stderr(&o));
}

/// Every path on both thread counts, each figure with its conditions; the batched paths score
/// the same designs to the same bits as the one-at-a-time paths.
#[test]
fn bench_eval_reports_every_path_and_batched_agrees_with_single() {
    let doc = run_json(&[
        "bench", "eval", "--evals", "16", "--rounds", "1", "--format", "json",
    ]);
    assert_eq!(doc["rounds"], 1);
    assert!(doc["lanes"].as_u64().is_some_and(|l| l >= 1));
    assert!(doc["isa"].is_string());
    let figs = doc["figures"].as_array().expect("figures");
    let get = |path: &str, threads: u64| {
        figs.iter()
            .find(|f| f["path"] == path && f["threads"] == threads)
            .unwrap_or_else(|| panic!("no {path} figure on {threads} threads"))
    };
    for threads in [1, 2] {
        for path in [
            "exact",
            "batched",
            "auto",
            "auto-batched",
            "rk4",
            "spectral",
            "rough-time",
        ] {
            let f = get(path, threads);
            assert!(f["evals_per_s"].as_f64().is_some_and(|v| v > 0.0), "{f}");
            assert!(!f["conditions"].as_str().unwrap_or("").is_empty());
        }
        assert_eq!(get("batched", threads)["j_last"], get("exact", 1)["j_last"]);
        assert_eq!(
            get("auto-batched", threads)["j_last"],
            get("auto", 1)["j_last"]
        );
    }
    let ratios = doc["ratios"].as_array().expect("ratios");
    assert!(ratios
        .iter()
        .any(|r| r["ratio"] == "batched / exact (1 thread)"));
}

#[test]
fn bench_rejects_zero_rounds() {
    assert_exit(
        &run(&["bench", "eval", "--rounds", "0"]),
        2,
        &["--rounds 0"],
    );
}

#[test]
fn bench_rejects_a_zero_budget() {
    assert_exit(
        &run(&["bench", "ga", "--generations", "0"]),
        2,
        &["--generations 0"],
    );
}

#[test]
fn bench_stress_answers_every_request_and_leaves_no_shared_memory() {
    let doc = run_json(&[
        "bench",
        "stress",
        "--islands",
        "12",
        "--generations",
        "6",
        "--format",
        "json",
    ]);
    assert_eq!(doc["ok"], true);
    assert_eq!(doc["epochs"], 6);
    assert_eq!(doc["requests_sent"], 72);
    assert_eq!(doc["results_received"], 72);
    assert_eq!(doc["shm_files_left"], 0);
    assert_eq!(doc["worker_peak_kib"].as_array().map(Vec::len), Some(2));
}

/// Every bench size is bounded, with the limit in the message: a typo is
/// bad input, not an out-of-memory abort or an endless run.
#[test]
fn bench_sizes_are_bounded_with_the_limit_in_the_message() {
    for (target, flag, v, limit) in [
        ("eval", "--evals", "100000000000", "10000000"),
        ("eval", "--rounds", "5000", "1000"),
        ("migration", "--round-trips", "100000000000", "10000000"),
        ("ga", "--generations", "1000000000", "100000"),
        ("stress", "--islands", "100000", "4096"),
        ("scale", "--budget", "100000000000000", "1000000000"),
    ] {
        let o = run(&["bench", target, flag, v]);
        assert_exit(&o, 2, &[&format!("{flag} {v}"), limit]);
    }
}

/// Whether a C compiler `cc` is on PATH.
fn cc_on_path() -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join("cc").is_file()))
}

/// The embedded C reference kernel (coordinator/bench/reference.c) is compiled by `bench eval`
/// from any working directory and its J agrees with ridega's exact path; `--c-kernel` adds a
/// cross-check kernel's rows (here the same source as a file, so its J is the reference's).
#[test]
fn bench_eval_runs_the_embedded_c_reference_and_its_j_agrees_with_exact() {
    let kernel = crate::harness::root().join("coordinator/bench/reference.c");
    let o = ridega()
        .args([
            "bench",
            "eval",
            "--evals",
            "16",
            "--rounds",
            "1",
            "--format",
            "json",
            "--c-kernel",
        ])
        .arg(&kernel)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("json");
    let figs = doc["figures"].as_array().expect("figures");
    let find = |path: &str| figs.iter().find(|f| f["path"] == path && f["threads"] == 1);
    if !cc_on_path() {
        // CI has a C compiler: there the C rows must be measured, never skipped.
        assert!(
            std::env::var("RIDEGA_REQUIRE_CC").as_deref() != Ok("1"),
            "RIDEGA_REQUIRE_CC=1 but no `cc` on PATH"
        );
        println!("note: no `cc` on PATH; checking that the C rows are skipped with a note");
        assert!(figs
            .iter()
            .all(|f| !f["path"].as_str().unwrap_or("").starts_with("c-")));
        assert!(stderr(&o).contains("no C compiler"), "{}", stderr(&o));
        return;
    }
    let j = |f: &serde_json::Value| f["j_last"].as_f64().expect("j_last");
    let exact = j(find("exact").expect("exact"));
    let c_exact = j(find("c-exact").expect("c-exact row"));
    // The C kernels sum |z3''| and |q''| with the rectangle rule, ridega's objective with the
    // trapezoid (about 0.5% apart on the bumps): by the kernels' own rule ridega's exact path
    // gives their J to the 9 digits they print.
    let check = &doc["c_check"];
    let ridega = check["ridega_j_last"].as_f64().expect("c_check");
    assert_eq!(check["c_exact_j_last"].as_f64(), Some(c_exact));
    assert!(
        (c_exact - ridega).abs() <= 1e-8 * ridega,
        "c-exact J {c_exact} against ridega's exact path by the same rule {ridega}"
    );
    assert!(
        (exact - ridega).abs() <= 1e-2 * ridega,
        "{exact} vs {ridega}"
    );
    for path in ["c-exact", "c-rk4", "c-limit-exact", "c-limit-rk4"] {
        let f = find(path).unwrap_or_else(|| panic!("no {path} row: {figs:?}"));
        assert!(f["evals_per_s"].as_f64().is_some_and(|v| v > 0.0), "{f}");
        assert_eq!(f["evals"], 16);
        // Both schemes converge on one J (RK4 at dt 1e-4 to within 1e-3).
        assert!((j(f) - c_exact).abs() <= 1e-3 * c_exact, "{path}: {f}");
    }
    // The cross-check here is the same source: the same J to the digit.
    assert_eq!(j(find("c-limit-exact").expect("row")), c_exact);
    assert!(find("c-exact").expect("c-exact")["conditions"]
        .as_str()
        .is_some_and(|c| c.contains("reference.c")));
    // Ratios against C use the embedded kernel.
    let ratios = doc["ratios"].as_array().expect("ratios");
    assert!(ratios
        .iter()
        .any(|r| r["ratio"] == "batched / c-exact (1 thread)"));
    assert!(stderr(&o).is_empty(), "{}", stderr(&o));
}

/// `ridega bench` with no target is `bench eval`, with eval's flags.
#[test]
fn bench_without_a_target_is_eval() {
    let doc = run_json(&[
        "bench",
        "--evals",
        "2",
        "--rounds",
        "1",
        "--format",
        "json",
        "--c-kernel",
        "none.c",
    ]);
    assert_eq!(doc["rounds"], 1);
    assert!(doc["figures"]
        .as_array()
        .expect("figures")
        .iter()
        .any(|f| f["path"] == "exact"));
}

/// Each target takes its own flags only: another target's flag is a usage error (exit 2).
#[test]
fn bench_targets_take_their_own_flags_only() {
    for args in [
        &["bench", "eval", "--islands", "4"][..],
        &["bench", "ga", "--evals", "5"],
        &["bench", "stress", "--budget", "5"],
        &["bench", "scale", "--round-trips", "20"],
        &["bench", "migration", "--rough-config", "x.toml"],
    ] {
        let o = run(args);
        assert_exit(&o, 2, &[args[2]]);
        assert!(o.stdout.is_empty());
    }
}

/// `--transport` is one of iceoryx2, zenoh, both: anything else is a usage error (exit 2).
#[test]
fn bench_transport_is_one_of_three() {
    let o = run(&["bench", "migration", "--transport", "tcp"]);
    assert_exit(&o, 2, &["tcp", "iceoryx2", "zenoh", "both"]);
    assert!(o.stdout.is_empty());
}

/// Without the `zenoh` feature, `--transport zenoh` or `both` is bad input (exit 2) that says
/// how to build it, before any work.
#[cfg(not(feature = "zenoh"))]
#[test]
fn bench_transport_zenoh_needs_the_feature() {
    for args in [
        &["bench", "migration", "--transport", "zenoh"][..],
        &["bench", "migration", "--transport", "both"],
        &["bench", "scale", "--transport", "zenoh"],
        &["bench", "scale", "--transport", "both"],
        &["bench", "all", "--transport", "both"],
    ] {
        let o = run(args);
        assert_exit(
            &o,
            2,
            &[&format!("--transport {}", args[3]), "--features zenoh"],
        );
        assert!(o.stdout.is_empty(), "{args:?}");
    }
}

/// `bench migration --transport both` measures both transports in one run, side by side, on
/// the same search; the iceoryx2 figures keep their keys. No figure is asserted.
#[cfg(feature = "zenoh")]
#[test]
fn bench_migration_measures_both_transports_side_by_side() {
    let doc = run_json(&[
        "bench",
        "migration",
        "--transport",
        "both",
        "--round-trips",
        "10",
        "--generations",
        "2",
        "--format",
        "json",
    ]);
    assert_eq!(doc["transport"], "iceoryx2");
    for key in ["round_trip_us", "run"] {
        assert_eq!(doc[key], doc["transports"]["iceoryx2"][key], "{key}");
    }
    for t in ["iceoryx2", "zenoh"] {
        let f = &doc["transports"][t];
        assert_eq!(f["round_trip_us"]["n"], 10, "{t}");
        assert!(
            f["round_trip_us"]["p50"].as_f64().is_some_and(|v| v > 0.0),
            "{t}"
        );
        assert!(
            f["round_trip_us"]["p99"].as_f64().is_some_and(|v| v > 0.0),
            "{t}"
        );
        assert!(f["run"]["outside_evaluation_share"].is_number(), "{t}");
        assert_eq!(f["run"]["runs"], 2, "{t}");
    }
    assert!(doc["transports"]["zenoh"]["run"]["conditions"]
        .as_str()
        .is_some_and(|c| c.contains("zenoh")));
    let ratio = &doc["zenoh_over_iceoryx2"];
    assert_eq!(ratio["same_search"], true);
    assert!(ratio["round_trip_p50"].is_number());
}
