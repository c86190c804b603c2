//! What the command line prints for people and the JSON documents of one evaluation: numbers
//! for tables ([`num`]), the evaluation of a design as a table or JSON (`simulate`, and the end
//! of `run`), and the summary of a finished run.

use crate::error::bad;
use anyhow::Result;
use ridega::config::quantity::Quantity;
use ridega::config::ValidConfig;
use ridega::objective::constraints::ConstraintStatus;
use ridega::objective::Evaluation;
use ridega::optimize::Finished;
use serde_json::json;
use std::fmt::Write as _;
use std::path::Path;

/// A number for a table: 6 significant digits, "inf" for infinity.
pub fn num(v: f64) -> String {
    if v.is_infinite() {
        "inf".to_string()
    } else if v == 0.0 || (1e-3..1e6).contains(&v.abs()) {
        let digits = if v == 0.0 {
            0
        } else {
            (5 - v.abs().log10().floor() as i32).max(0) as usize
        };
        format!("{v:.digits$}")
    } else {
        format!("{v:.5e}")
    }
}

/// A config value as the config spells it (`passive`, `hse`, `green`): its serde name.
pub fn word<T: serde::Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        Ok(other) => other.to_string(),
        Err(_) => String::new(),
    }
}

/// `n` and the noun, plural unless `n` is 1 (`1 run`, `4 runs`).
pub fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("{n} {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// Refuses an evaluation that is not a number ([`Evaluation::failure`]) with exit 2 and the
/// reason: a command never prints or writes a NaN or an infinite metric, nor calls such a
/// design feasible.
pub fn check_finite(ev: &Evaluation) -> Result<()> {
    match &ev.failure {
        None => Ok(()),
        Some(why) => Err(bad(format!(
            "the design's evaluation is not finite, so it is infeasible and has no objective \
             value: {why}"
        ))),
    }
}

/// The JSON document of one evaluation (the `simulate` contract).
pub fn evaluation_json(cfg: &ValidConfig, ev: &Evaluation) -> Result<serde_json::Value> {
    check_finite(ev)?;
    let scenarios: Vec<_> = ev
        .scenarios
        .iter()
        .map(|s| json!({"name": s.name, "method": s.method, "metrics": s.metrics}))
        .collect();
    let mut doc = json!({
        "version": ridega::build::VERSION,
        "config_hash": cfg.hash(),
        "seed": cfg.seed(),
        "design": ev.design,
        "natural_frequencies_hz": ridega::physics::model::Model::new(ev.design, cfg.nonlinear()).natural_frequencies(),
        "scenarios": scenarios,
        "objective": ev.objective,
        "exposure": ev.exposure,
        "feasible": ev.feasible,
        "constraints": ev.constraints,
    });
    if !ev.objectives.is_empty() {
        doc["objectives"] = json!(ev.objectives);
    }
    Ok(doc)
}

/// Reads one metric off a record.
type MetricGetter = fn(&ridega::physics::metrics::Metrics) -> f64;

/// The human-readable summary of one evaluation.
pub fn evaluation_table(cfg: &ValidConfig, ev: &Evaluation) -> Result<String> {
    check_finite(ev)?;
    let mut s = String::new();
    let p = &ev.design;
    let _ = writeln!(
        s,
        "design: ksp {} N/m, csp {} Ns/m, kse {} N/m, cse {} Ns/m, damper {}{}",
        num(p.ksp),
        num(p.csp),
        num(p.kse),
        num(p.cse),
        word(&p.damper),
        if p.damper == ridega::physics::model::Damper::Hybrid {
            format!(", c_sky {} Ns/m", num(p.c_sky))
        } else {
            String::new()
        }
    );
    let _ = writeln!(s, "config hash {}", cfg.hash());
    let _ = writeln!(s);
    let names: Vec<&str> = ev.scenarios.iter().map(|r| r.name.as_str()).collect();
    let _ = write!(s, "{:<24}", "metric");
    for n in &names {
        let _ = write!(s, " {n:>14}");
    }
    let _ = writeln!(s);
    let rows: [(&str, MetricGetter); 9] = [
        ("accel_ratio", |m| m.accel_ratio),
        ("peak_seat_accel m/s2", |m| m.peak_seat_accel),
        ("rms_seat_accel m/s2", |m| m.rms_seat_accel),
        ("wk_rms m/s2", |m| m.wk_rms),
        ("vdv m/s1.75", |m| m.vdv),
        ("mtvv m/s2", |m| m.mtvv),
        ("crest_factor", |m| m.crest_factor),
        ("max_tyre_deflection m", |m| m.max_tyre_deflection),
        ("max_suspension_travel m", |m| m.max_suspension_travel),
    ];
    for (label, f) in rows {
        let _ = write!(s, "{label:<24}");
        for r in &ev.scenarios {
            let _ = write!(s, " {:>14}", num(f(&r.metrics)));
        }
        let _ = writeln!(s);
    }
    let o = &ev.objective;
    let _ = writeln!(s);
    if ev.objectives.is_empty() {
        let _ = writeln!(
            s,
            "objective {} = raw {} x exposure weight {} x (1 + penalty {})",
            num(o.value),
            num(o.raw),
            num(o.exposure_weight),
            num(o.penalty)
        );
    } else {
        objective_terms(&mut s, ev);
    }
    let e = &ev.exposure;
    let _ = writeln!(
        s,
        "exposure ({}, {} h/day): a_w {} m/s2, points {}, zone {}, A(8) {} m/s2, hours to action {}, to limit {}",
        word(&e.standard),
        num(e.hours),
        num(e.a_w),
        num(e.points),
        word(&e.zone),
        num(e.a8),
        num(e.hours_to_action),
        num(e.hours_to_limit)
    );
    let _ = writeln!(s, "comfort (ISO 2631-1): {}", e.comfort.join(", "));
    let _ = writeln!(s, "feasible: {}", ev.feasible);
    s.push_str(&constraint_table(cfg, &ev.constraints));
    Ok(s)
}

/// The constraints of an evaluation as a compact table (nothing without constraints): each
/// quantity with its unit, value, bound, margin to the nearest bound and whether it binds.
pub fn constraint_table(cfg: &ValidConfig, list: &[ConstraintStatus]) -> String {
    if list.is_empty() {
        return String::new();
    }
    let names: Vec<String> = cfg.scenarios().iter().map(|x| x.name.clone()).collect();
    let label = |c: &ConstraintStatus| match Quantity::parse(&c.quantity, &names) {
        Ok(q) if q.unit() != "-" => format!("{} {}", c.quantity, q.unit()),
        _ => c.quantity.clone(),
    };
    let width = list
        .iter()
        .map(|c| label(c).len())
        .max()
        .unwrap_or(0)
        .max(10);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<width$} {:>12} {:>24} {:>12} binds",
        "constraint", "value", "bound", "margin"
    );
    for c in list {
        let bound = match (c.min, c.max) {
            (Some(lo), Some(hi)) => format!("{} .. {}", num(lo), num(hi)),
            (Some(lo), None) => format!(">= {}", num(lo)),
            (None, Some(hi)) => format!("<= {}", num(hi)),
            (None, None) => "-".into(),
        };
        let _ = writeln!(
            s,
            "{:<width$} {:>12} {:>24} {:>12} {}",
            label(c),
            num(c.value),
            bound,
            num(c.margin),
            if !c.satisfied {
                "violated"
            } else if c.binds {
                "yes"
            } else {
                "no"
            }
        );
    }
    s
}

/// The objective of an evaluation with `[[objective]]` terms: its value, J and the penalty,
/// then one line per term.
fn objective_terms(s: &mut String, ev: &Evaluation) {
    let o = &ev.objective;
    let _ = writeln!(
        s,
        "objective {} = raw {} + |raw| x penalty {} (raw = sum of the terms)",
        num(o.value),
        num(o.raw),
        num(o.penalty)
    );
    for t in &ev.objectives {
        let _ = writeln!(
            s,
            "  {} {} x {} = {}",
            t.sense.name(),
            num(t.weight),
            t.quantity,
            num(t.value)
        );
    }
}

/// The summary printed at the end of a run.
pub fn run_summary(
    config: &Path,
    dir: &Path,
    cfg: &ValidConfig,
    finished: &Finished,
    wall: f64,
) -> Result<String> {
    let r = &finished.report;
    let b = &r.best;
    let mut s = format!(
        "ridega run: {} seed {} -> {}\nstopped: {} after {} generations, {} evaluations ({} from the cache), {:.2} s, {:.0} evaluations/s\nbest chromosome {} ({} bits)\n",
        config.display(),
        r.seed,
        dir.display(),
        word(&r.stop_reason),
        r.generations,
        r.evaluations,
        r.cache_hits,
        wall,
        r.evaluations as f64 / wall.max(1e-9),
        b.chromosome,
        r.bits
    );
    for (k, v) in &b.design {
        let _ = writeln!(s, "  {k:<6} {v:.4}");
    }
    if let (Some(sb), Some(p)) = (&r.search_best, &r.polish) {
        let _ = writeln!(
            s,
            "polish: the search's best {:.9} -> {:.9} in {} moves, {} evaluations{}",
            sb.objective.value,
            b.objective.value,
            p.moves,
            p.evaluations,
            if p.converged {
                " (no one-quantum move improves)"
            } else {
                " (budget spent)"
            }
        );
    }
    if let Some(isl) = &r.islands {
        let _ = writeln!(s, "\nisland  best objective  evaluations");
        for i in isl {
            let _ = writeln!(
                s,
                "{:>6}  {:>14.9}  {:>11}",
                i.island, i.objective, i.evaluations
            );
        }
    }
    s.push('\n');
    let ev = Evaluation {
        design: b.params,
        scenarios: b.scenarios.clone(),
        objective: b.objective,
        exposure: b.exposure.clone(),
        feasible: b.feasible,
        violation: 0.0,
        failure: b.failure.clone(),
        constraints: b.constraints.clone(),
        objectives: b.objectives.clone(),
    };
    s.push_str(&evaluation_table(cfg, &ev)?);
    Ok(s)
}
