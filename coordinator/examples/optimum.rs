//! The reference optimum of a config: a dense search for the constrained minimum of the config's
//! objective on the GA chromosome's own grid, the yardstick GA runs are measured against.
//!
//!     cargo run --release -p ridega-coordinator --example optimum -- configs/paper.toml
//!     cargo run --release -p ridega-coordinator --example optimum -- configs/paper.toml --grid 33
//!
//! Options: `--grid G` (levels per variable of the coarse grid, default 17), `--starts K`
//! (pattern searches, default 8), `--set KEY=VALUE` (repeatable, as `ridega run --set`), `--json`
//! (one JSON object on stdout instead of the text report).
//!
//! # Method
//!
//! Every design variable of `ga.variables` is on the chromosome's uniform grid of 2^bits levels
//! over its `[bounds]` (index k decodes to lo + (hi - lo) k / (2^bits - 1)); the search works on
//! those grid indices, so the optimum it reports is a chromosome the GA could reach.
//!
//! 1. **Coarse grid.** A full-factorial grid of G levels per variable, the levels at grid indices
//!    round(k (2^bits - 1) / (G - 1)), k = 0..G-1 (both bounds included; G^n designs for n
//!    variables, 17^4 = 83521 by default).
//! 2. **Ranking, by Deb's feasibility rules.** A feasible design beats an infeasible one; two
//!    feasible designs are ranked by the objective value J; two infeasible ones by their total
//!    constraint violation (the evaluation's own `violation` and `feasible`: the sum of the
//!    relative violations of every constraint of the config, the shorthand's and each
//!    `[[constraint]]`'s, on every load case), then by J. Remaining ties go to the smaller chromosome, so the result does not depend on the order
//!    of evaluation or the number of threads.
//! 3. **Pattern search.** From each of the best K distinct grid designs (K = 8 by default), a
//!    compass search on the full-resolution grid: with a step of 2^k grid quanta, k from
//!    (largest bits - 1) down to 0, poll +step and -step on each variable in turn (2n points,
//!    each clamped into its field so that a step can land on a bound), move to the best poll
//!    point if it beats the current design (Deb's rules; ties go to the first in poll order)
//!    and poll again at the same k; when no poll point improves, halve the step (k - 1). The
//!    compass search stops when no poll improves at k = 0; then the search polls the whole box
//!    around its point (every variable at -1, 0 or +1 quantum, 3^n - 1 designs: the diagonal
//!    moves along two active constraints that no compass move finds), moves to the best of
//!    them if it improves and starts its compass search again from the largest step. The search
//!    ends at a point that no move in its box improves.
//! 4. **Report.** The best of the K end points (Deb's rules): its chromosome (bits), decoded
//!    design, J and its parts, feasibility, every constraint of the evaluation with its value,
//!    bound, margin and whether it binds, and the design-level quantities (sags, natural
//!    frequencies, damping ratios) on each distinct vehicle of the scenarios; the model evaluations used
//!    (distinct designs; repeats are answered from a cache); how many of the K searches ended at
//!    the same point; and, as the check of local optimality, all 2n neighbours at one quantum,
//!    none of which may be better; beyond that, all 3^n - 1 neighbours of the box at -1, 0 or +1
//!    quantum per variable (diagonal moves too, which a compass search does not poll: they can
//!    improve along an active constraint), and how many of them are better. The configured
//!    `[design]` is evaluated too, as a reference.
//!
//! Evaluations run in batches of the SIMD kernel's width (`batch::LANES` = 16 designs) spread
//! over rayon's threads; every evaluation is a pure function of its design, so the result is the
//! same for any thread count. The method finds the optimum of the grid's basin it starts in;
//! the K starts and the neighbour check are the evidence that it is the global one, and a finer
//! coarse grid (`--grid 33`) is the way to confirm it.

use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use ridega::config::ValidConfig;
use ridega::objective::Objective;
use ridega::physics::batch::LANES;
use ridega::physics::model::Params;
use ridega::physics::modes::DesignQuantities;
use ridega::search::encoding::{Chromosome, Encoding};
use serde_json::{json, Value};
use std::cmp::Ordering;
use std::collections::HashMap;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

/// What the ranking needs of one evaluated design.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Score {
    /// The objective value J (NaN read as +inf).
    value: f64,
    /// The penalty term: rho times the total relative constraint violation (0 when feasible).
    penalty: f64,
    /// The evaluation's total relative violation of every constraint (0 when feasible): what
    /// two infeasible designs are ranked by.
    violation: f64,
    /// Whether every constraint holds.
    feasible: bool,
}

/// Deb's feasibility rules: `Less` when `a` is the better design.
fn deb(a: &Score, b: &Score) -> Ordering {
    match (a.feasible, b.feasible) {
        (true, false) => Ordering::Less,
        (false, true) => Ordering::Greater,
        (true, true) => a.value.total_cmp(&b.value),
        (false, false) => a
            .violation
            .total_cmp(&b.violation)
            .then(a.value.total_cmp(&b.value)),
    }
}

/// Whether `a` is strictly better than `b` under Deb's rules.
fn better(a: &Score, b: &Score) -> bool {
    deb(a, b) == Ordering::Less
}

fn finite_or_inf(v: f64) -> f64 {
    if v.is_nan() {
        f64::INFINITY
    } else {
        v
    }
}

/// Grid indices of the variables <-> chromosome (the first field in the most significant bits,
/// as [`Encoding::decode`] reads it).
fn pack(enc: &Encoding, idx: &[u64]) -> Chromosome {
    enc.fields()
        .iter()
        .zip(idx)
        .fold(0, |c, (f, &k)| (c << f.bits) | k)
}

fn unpack(enc: &Encoding, c: Chromosome) -> Vec<u64> {
    let mut shift = enc.bits();
    enc.fields()
        .iter()
        .map(|f| {
            shift -= f.bits;
            (c >> shift) & ((1u64 << f.bits) - 1)
        })
        .collect()
}

/// The top grid index of each variable (2^bits - 1).
fn top(enc: &Encoding) -> Vec<u64> {
    enc.fields().iter().map(|f| (1u64 << f.bits) - 1).collect()
}

/// The objective on chromosomes, with a cache: a design is evaluated once.
#[derive(Debug)]
struct Evaluator<'a> {
    cfg: &'a ValidConfig,
    enc: &'a Encoding,
    objective: &'a Objective,
    cache: HashMap<Chromosome, Score>,
    /// Model evaluations run (distinct designs).
    evaluations: u64,
}

impl Evaluator<'_> {
    /// The scores of `cs`, in order; the designs not seen before are evaluated in parallel, in
    /// batches of the kernel's width.
    fn scores(&mut self, cs: &[Chromosome]) -> Vec<Score> {
        let mut todo: Vec<Chromosome> = cs
            .iter()
            .copied()
            .filter(|c| !self.cache.contains_key(c))
            .collect();
        todo.sort_unstable();
        todo.dedup();
        if !todo.is_empty() {
            let params: Vec<Params> = todo
                .iter()
                .map(|&c| self.cfg.params_with(self.enc, &self.enc.decode(c)))
                .collect();
            let objective = self.objective;
            let scores: Vec<Score> = params
                .par_chunks(LANES)
                .flat_map_iter(|chunk| {
                    objective.evaluate_batch(chunk).into_iter().map(|e| Score {
                        value: finite_or_inf(e.objective.value),
                        penalty: finite_or_inf(e.objective.penalty),
                        violation: finite_or_inf(e.violation),
                        feasible: e.feasible,
                    })
                })
                .collect();
            self.evaluations += todo.len() as u64;
            self.cache.extend(todo.into_iter().zip(scores));
        }
        cs.iter().map(|c| self.cache[c]).collect()
    }

    fn score(&mut self, c: Chromosome) -> Score {
        self.scores(&[c])[0]
    }
}

/// One compass search: where it started, where it is, its step exponent.
#[derive(Debug, Clone)]
struct Search {
    /// Rank of its start among the coarse grid's designs (0 = best).
    rank: usize,
    start: Chromosome,
    start_score: Score,
    at: Chromosome,
    score: Score,
    /// The step is 2^k grid quanta; `None` once the search has ended.
    k: Option<u32>,
    moves: usize,
}

/// The compass poll points of `c` at a step of `step` quanta: +step then -step on each variable
/// in field order, clamped into the field (so a step can land on a bound); a point that clamps
/// back onto `c` itself is left out.
fn polls(enc: &Encoding, c: Chromosome, step: u64) -> Vec<Chromosome> {
    let idx = unpack(enc, c);
    let top = top(enc);
    let mut out = Vec::with_capacity(2 * idx.len());
    for i in 0..idx.len() {
        for k in [(idx[i] + step).min(top[i]), idx[i].saturating_sub(step)] {
            if k != idx[i] {
                let mut p = idx.clone();
                p[i] = k;
                out.push(pack(enc, &p));
            }
        }
    }
    out
}

/// Runs every search to its end, in lockstep so that one round's polls of all of them are
/// evaluated as one parallel batch.
fn pattern_search(ev: &mut Evaluator<'_>, searches: &mut [Search]) {
    let enc = ev.enc;
    loop {
        let mut round: Vec<(usize, Vec<Chromosome>)> = Vec::new();
        for (s, search) in searches.iter().enumerate() {
            if let Some(k) = search.k {
                round.push((s, polls(enc, search.at, 1u64 << k)));
            }
        }
        if round.is_empty() {
            return;
        }
        let all: Vec<Chromosome> = round.iter().flat_map(|(_, p)| p.iter().copied()).collect();
        ev.scores(&all);
        for (s, points) in round {
            let scores = ev.scores(&points);
            let search = &mut searches[s];
            // The best poll point; the first in poll order on ties.
            let best = points
                .iter()
                .zip(&scores)
                .reduce(|a, b| if better(b.1, a.1) { b } else { a });
            match best {
                Some((&c, sc)) if better(sc, &search.score) => {
                    search.at = c;
                    search.score = *sc;
                    search.moves += 1;
                }
                _ => search.k = search.k.and_then(|k| k.checked_sub(1)),
            }
        }
    }
}

/// The designs of the box around `at`: every variable at -1, 0 or +1 quantum (at most 3^n - 1,
/// fewer on a bound), in a fixed order.
fn box_neighbours(enc: &Encoding, at: Chromosome) -> Vec<Chromosome> {
    let tops = top(enc);
    let idx = unpack(enc, at);
    let mut out = Vec::new();
    for code in 0..3usize.pow(idx.len() as u32) {
        let mut p = idx.clone();
        let mut rest = code;
        let mut inside = true;
        for (i, k) in p.iter_mut().enumerate() {
            let d = (rest % 3) as i64 - 1;
            rest /= 3;
            let v = *k as i64 + d;
            inside &= v >= 0 && v as u64 <= tops[i];
            *k = v.max(0) as u64;
        }
        if inside && p != idx {
            out.push(pack(enc, &p));
        }
    }
    out
}

/// The compass searches, each continued by box moves: when no compass poll improves, a search
/// moves to the best of its box neighbours if that one is better (a diagonal move along an
/// active constraint, which a compass search does not poll) and starts its compass search again
/// from the largest step; it ends where neither improves. Returns the box moves made.
fn search_to_box_optimum(ev: &mut Evaluator<'_>, searches: &mut [Search], kmax: u32) -> u64 {
    let mut box_moves = 0;
    loop {
        pattern_search(ev, searches);
        let mut moved = false;
        for search in searches.iter_mut() {
            let cube = box_neighbours(ev.enc, search.at);
            let scores = ev.scores(&cube);
            let best = cube
                .iter()
                .zip(&scores)
                .reduce(|a, b| if better(b.1, a.1) { b } else { a });
            if let Some((&c, sc)) = best.filter(|(_, sc)| better(sc, &search.score)) {
                search.at = c;
                search.score = *sc;
                search.moves += 1;
                search.k = Some(kmax);
                box_moves += 1;
                moved = true;
            }
        }
        if !moved {
            return box_moves;
        }
    }
}

/// The command line.
#[derive(Debug)]
struct Args {
    config: PathBuf,
    grid: usize,
    starts: usize,
    sets: Vec<String>,
    json: bool,
}

const USAGE: &str = "usage: optimum CONFIG [--grid G] [--starts K] [--set KEY=VALUE]... [--json]";

fn parse_args() -> Result<Args> {
    let mut config = None;
    let mut grid = 17;
    let mut starts = 8;
    let mut sets = Vec::new();
    let mut json = false;
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let (flag, inline) = match a.split_once('=') {
            Some((f, v)) if f.starts_with("--") => (f.to_string(), Some(v.to_string())),
            _ => (a.clone(), None),
        };
        let mut value = |name: &str| -> Result<String> {
            match inline.clone() {
                Some(v) => Ok(v),
                None => it
                    .next()
                    .with_context(|| format!("{name} needs a value\n{USAGE}")),
            }
        };
        match flag.as_str() {
            "--grid" => {
                grid = value("--grid")?.parse().context("--grid: a whole number")?;
            }
            "--starts" => {
                starts = value("--starts")?
                    .parse()
                    .context("--starts: a whole number")?;
            }
            "--set" => sets.push(value("--set")?),
            "--json" => json = true,
            "-h" | "--help" => {
                println!("{USAGE}");
                std::process::exit(0);
            }
            f if f.starts_with('-') => bail!("unknown option {f}\n{USAGE}"),
            _ if config.is_none() => config = Some(PathBuf::from(a)),
            _ => bail!("one config path only (got a second: {a})\n{USAGE}"),
        }
    }
    let Some(config) = config else {
        bail!("a config path is required\n{USAGE}");
    };
    if grid < 2 {
        bail!("--grid {grid}: at least 2 levels per variable");
    }
    if starts < 1 {
        bail!("--starts {starts}: at least 1");
    }
    Ok(Args {
        config,
        grid,
        starts,
        sets,
        json,
    })
}

/// Variable name -> decoded value.
fn design_json(enc: &Encoding, c: Chromosome) -> Value {
    Value::Object(
        enc.fields()
            .iter()
            .zip(enc.decode(c))
            .map(|(f, x)| (f.name.clone(), json!(x)))
            .collect(),
    )
}

fn design_text(enc: &Encoding, c: Chromosome) -> String {
    enc.fields()
        .iter()
        .zip(enc.decode(c))
        .map(|(f, x)| format!("{} {x:.4}", f.name))
        .collect::<Vec<_>>()
        .join(", ")
}

fn main() -> Result<()> {
    let args = parse_args()?;
    let t0 = Instant::now();
    let cfg = ValidConfig::load(&args.config, &args.sets)
        .with_context(|| format!("loading {}", args.config.display()))?;
    let enc = cfg.encoding()?;
    let objective = Objective::new(&cfg)?;
    let n = enc.fields().len();
    let tops = top(enc);
    // The packing must read back as the encoding decodes.
    let probe: Vec<u64> = tops.iter().map(|t| t / 3).collect();
    let decoded: Vec<f64> = enc
        .fields()
        .iter()
        .zip(&probe)
        .map(|(f, &k)| f.decode(k))
        .collect();
    if enc.decode(pack(enc, &probe)) != decoded {
        bail!("the chromosome packing does not match Encoding::decode");
    }

    // (1) The coarse grid's levels per variable (distinct: G can exceed a field's 2^bits).
    let levels: Vec<Vec<u64>> = tops
        .iter()
        .map(|&t| {
            let g = args.grid as u64;
            let mut l: Vec<u64> = (0..g)
                .map(|k| ((k as f64) * (t as f64) / ((g - 1) as f64)).round() as u64)
                .collect();
            l.dedup();
            l
        })
        .collect();
    let total: usize = levels.iter().map(Vec::len).product();
    if total > 50_000_000 {
        bail!("--grid {}: {total} designs is too many", args.grid);
    }
    let mut grid: Vec<Chromosome> = Vec::with_capacity(total);
    let mut idx = vec![0usize; n];
    for _ in 0..total {
        let k: Vec<u64> = idx.iter().zip(&levels).map(|(&i, l)| l[i]).collect();
        grid.push(pack(enc, &k));
        for v in (0..n).rev() {
            idx[v] += 1;
            if idx[v] < levels[v].len() {
                break;
            }
            idx[v] = 0;
        }
    }

    let mut ev = Evaluator {
        cfg: &cfg,
        enc,
        objective: &objective,
        cache: HashMap::with_capacity(total + 4096),
        evaluations: 0,
    };
    let t_grid = Instant::now();
    // Progress on stderr: a line updated in place on a terminal, every fifth of the grid else.
    let tty = std::io::stderr().is_terminal();
    let block = (LANES * 256).max(total / 20);
    let mut scored: Vec<(Chromosome, Score)> = Vec::with_capacity(total);
    for (b, part) in grid.chunks(block).enumerate() {
        let s = ev.scores(part);
        scored.extend(part.iter().copied().zip(s));
        let line = format!(
            "coarse grid: {}/{total} designs, {:.1} s",
            scored.len(),
            t_grid.elapsed().as_secs_f64()
        );
        if !args.json {
            if tty {
                eprint!("\r{line}");
            } else if (b + 1) % 4 == 0 && scored.len() < total {
                eprintln!("{line}");
            }
        }
    }
    if tty && !args.json {
        eprintln!();
    }
    let grid_secs = t_grid.elapsed().as_secs_f64();
    let grid_evals = ev.evaluations;

    // (2) Deb's ranking; ties by chromosome.
    scored.sort_by(|a, b| deb(&a.1, &b.1).then(a.0.cmp(&b.0)));
    let grid_feasible = scored.iter().filter(|s| s.1.feasible).count();

    // (3) A compass search from each of the best K grid designs.
    let t_search = Instant::now();
    let kmax = enc.fields().iter().map(|f| f.bits).max().unwrap_or(1) - 1;
    let mut searches: Vec<Search> = scored
        .iter()
        .take(args.starts)
        .enumerate()
        .map(|(rank, &(c, s))| Search {
            rank,
            start: c,
            start_score: s,
            at: c,
            score: s,
            k: Some(kmax),
            moves: 0,
        })
        .collect();
    let box_moves = search_to_box_optimum(&mut ev, &mut searches, kmax);
    let search_secs = t_search.elapsed().as_secs_f64();
    let search_evals = ev.evaluations - grid_evals;

    // (4) The best end point, the agreement of the starts, the 1-quantum neighbours.
    let Some(best) = searches
        .iter()
        .reduce(|a, b| if better(&b.score, &a.score) { b } else { a })
        .cloned()
    else {
        bail!("no start");
    };
    let agree = searches.iter().filter(|s| s.at == best.at).count();
    let mut distinct_ends: Vec<Chromosome> = searches.iter().map(|s| s.at).collect();
    distinct_ends.sort_unstable();
    distinct_ends.dedup();
    let best_idx = unpack(enc, best.at);
    let mut neighbours = Vec::new();
    for (i, f) in enc.fields().iter().enumerate() {
        for step in [1i64, -1] {
            let k = best_idx[i] as i64 + step;
            if k < 0 || k as u64 > tops[i] {
                neighbours.push((f.name.clone(), step, None));
                continue;
            }
            let mut p = best_idx.clone();
            p[i] = k as u64;
            let c = pack(enc, &p);
            let s = ev.score(c);
            neighbours.push((f.name.clone(), step, Some((c, s))));
        }
    }
    let local_optimum = neighbours
        .iter()
        .all(|(_, _, s)| s.is_none_or(|(_, s)| !better(&s, &best.score)));
    // A stronger check beyond the brief's compass one: the whole 3^n - 1 box of neighbours
    // (every variable at -1, 0 or +1 quantum), which also catches an improving diagonal move
    // along an active constraint.
    let cube = box_neighbours(enc, best.at);
    let cube_scores = ev.scores(&cube);
    let cube_better = cube_scores
        .iter()
        .filter(|s| better(s, &best.score))
        .count();
    let check_evals = ev.evaluations - grid_evals - search_evals;
    let full = objective.evaluate(&cfg.params_with(enc, &enc.decode(best.at)));
    let configured = objective.evaluate(&cfg.params());
    let wall = t0.elapsed().as_secs_f64();

    if args.json {
        let out = json!({
            "config": args.config.display().to_string(),
            "config_hash": cfg.hash(),
            "sets": args.sets,
            "variables": enc.fields(),
            "bits": enc.bits(),
            "grid": args.grid,
            "grid_designs": total,
            "grid_feasible": grid_feasible,
            "starts": args.starts,
            "best": {
                "chromosome": enc.to_bits(best.at),
                "indices": best_idx,
                "design": design_json(enc, best.at),
                "objective": full.objective,
                "feasible": full.feasible,
                "constraints": constraints_json(&cfg, &full),
                "constraint_status": constraint_status(&full)?,
                "binding": binding(&full)?,
                "design_quantities": design_quantities(&cfg, &objective, &full.design),
            },
            "evaluations": ev.evaluations,
            "evaluations_grid": grid_evals,
            "evaluations_search": search_evals,
            "evaluations_check": check_evals,
            "starts_agreeing": agree,
            "box_moves": box_moves,
            "distinct_end_points": distinct_ends.len(),
            "searches": searches.iter().map(|s| json!({
                "rank": s.rank,
                "start": design_json(enc, s.start),
                "start_objective": s.start_score.value,
                "start_feasible": s.start_score.feasible,
                "end_chromosome": enc.to_bits(s.at),
                "end": design_json(enc, s.at),
                "end_objective": s.score.value,
                "end_feasible": s.score.feasible,
                "moves": s.moves,
            })).collect::<Vec<_>>(),
            "neighbours": neighbours.iter().map(|(name, sign, s)| match s {
                Some((c, s)) => json!({
                    "variable": name, "step": sign, "design": design_json(enc, *c),
                    "objective": s.value, "feasible": s.feasible, "penalty": s.penalty,
                    "better": better(s, &best.score),
                }),
                None => json!({ "variable": name, "step": sign, "outside_box": true }),
            }).collect::<Vec<_>>(),
            "local_optimum": local_optimum,
            "box_neighbours": cube.len(),
            "box_neighbours_better": cube_better,
            "configured_design": {
                "design": Value::Object(enc.fields().iter().map(|f| {
                    (f.name.clone(), json!(cfg.params().get(&f.name)))
                }).collect()),
                "objective": configured.objective,
                "feasible": configured.feasible,
            },
            "threads": rayon::current_num_threads(),
            "seconds": { "wall": wall, "grid": grid_secs, "search": search_secs },
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }

    println!(
        "config {} (hash {}), {} variables, {} bits, {} threads",
        args.config.display(),
        cfg.hash(),
        n,
        enc.bits(),
        rayon::current_num_threads()
    );
    for f in enc.fields() {
        println!(
            "  {:<4} [{}, {}], {} bits, quantum {:.6}",
            f.name,
            f.lo,
            f.hi,
            f.bits,
            (f.hi - f.lo) / ((1u64 << f.bits) - 1) as f64
        );
    }
    println!(
        "(1-2) coarse grid {}^{n}: {total} designs, {grid_feasible} feasible, {:.1} s ({:.0} evaluations/s)",
        args.grid,
        grid_secs,
        grid_evals as f64 / grid_secs.max(1e-9)
    );
    println!(
        "(3) compass searches from the best {} grid designs (step 2^{kmax} .. 1 quantum; {box_moves} box moves), {:.2} s:",
        searches.len(),
        search_secs
    );
    for s in &searches {
        println!(
            "  #{:<2} start J {:.9} {} -> end J {:.9} {} ({} moves){}",
            s.rank,
            s.start_score.value,
            if s.start_score.feasible {
                "feasible"
            } else {
                "INFEASIBLE"
            },
            s.score.value,
            if s.score.feasible {
                "feasible"
            } else {
                "INFEASIBLE"
            },
            s.moves,
            if s.at == best.at { "  = best" } else { "" }
        );
        println!("      at {}", design_text(enc, s.at));
    }
    println!(
        "    {agree} of {} starts reached the best point ({} distinct end points)",
        searches.len(),
        distinct_ends.len()
    );
    println!("(4) optimum:");
    println!("  chromosome {}", enc.to_bits(best.at));
    println!("  grid indices {best_idx:?}");
    println!("  design {}", design_text(enc, best.at));
    println!(
        "  J = {} (raw {}, exposure weight {}, penalty {}), feasible: {}",
        full.objective.value,
        full.objective.raw,
        full.objective.exposure_weight,
        full.objective.penalty,
        full.feasible
    );
    for (name, worst, limit, enabled) in constraints(&cfg, &full) {
        println!(
            "  worst {name} {worst:.6} m, limit {limit} m ({:.2}% of it){}",
            100.0 * worst / limit,
            if enabled { "" } else { ", constraint disabled" }
        );
    }
    print_constraint_status(&full)?;
    for (on, q) in design_quantities_list(&cfg, &objective, &full.design) {
        println!("  {on}: {}", quantities_text(&q));
    }
    println!(
        "  model evaluations {} (coarse grid {grid_evals}, searches {search_evals}, neighbour check {check_evals} new)",
        ev.evaluations
    );
    println!("  neighbours at 1 quantum (none may be better):");
    for (name, sign, s) in &neighbours {
        let sign = if *sign > 0 { '+' } else { '-' };
        match s {
            Some((_, s)) => println!(
                "    {name:<4} {sign}1: J {:.9} (dJ {:+.3e}) {}{}",
                s.value,
                s.value - best.score.value,
                if s.feasible { "feasible" } else { "INFEASIBLE" },
                if better(s, &best.score) {
                    "  BETTER"
                } else {
                    ""
                }
            ),
            None => println!("    {name:<4} {sign}1: outside the box"),
        }
    }
    println!(
        "  local optimum on the grid: {}",
        if local_optimum { "yes" } else { "NO" }
    );
    println!(
        "  all {} neighbours in the 3^{n} box at +-1 quantum (diagonals too): {cube_better} better",
        cube.len()
    );
    let configured_design: Vec<String> = enc
        .fields()
        .iter()
        .map(|f| {
            format!(
                "{} {}",
                f.name,
                cfg.params().get(&f.name).unwrap_or(f64::NAN)
            )
        })
        .collect();
    println!(
        "reference: the configured [design] ({}): J = {} ({}), {:.2}% above the optimum",
        configured_design.join(", "),
        configured.objective.value,
        if configured.feasible {
            "feasible"
        } else {
            "infeasible"
        },
        100.0 * (configured.objective.value / full.objective.value - 1.0)
    );
    println!("wall time {wall:.2} s");
    Ok(())
}

/// The worst tyre deflection and suspension travel over the scenarios, each with its limit and
/// whether the constraint is enabled: `(name, worst, limit, enabled)`.
fn constraints(cfg: &ValidConfig, e: &ridega::Evaluation) -> Vec<(&'static str, f64, f64, bool)> {
    let worst = |f: fn(&ridega::physics::metrics::Metrics) -> f64| {
        e.scenarios
            .iter()
            .map(|s| f(&s.metrics))
            .fold(0.0, f64::max)
    };
    let c = cfg.constraints();
    vec![
        (
            "tyre_deflection",
            worst(|m| m.max_tyre_deflection),
            c.max_tyre_deflection,
            c.tyre_deflection,
        ),
        (
            "suspension_travel",
            worst(|m| m.max_suspension_travel),
            c.max_suspension_travel,
            c.suspension_travel,
        ),
    ]
}

fn constraints_json(cfg: &ValidConfig, e: &ridega::Evaluation) -> Value {
    Value::Object(
        constraints(cfg, e)
            .into_iter()
            .map(|(name, worst, limit, enabled)| {
                (
                    name.to_string(),
                    json!({ "worst": worst, "limit": limit, "enabled": enabled }),
                )
            })
            .collect(),
    )
}

/// Every constraint of an evaluation as the evaluation lists it (`constraints` of its JSON form:
/// quantity, value, min/max, margin, relative_margin, satisfied, binds), or an empty list when
/// the evaluation does not list them.
fn constraint_status(e: &ridega::Evaluation) -> Result<Vec<Value>> {
    let v = serde_json::to_value(e)?;
    Ok(match v.get("constraints") {
        Some(Value::Array(list)) => list.clone(),
        _ => Vec::new(),
    })
}

/// The quantities of the constraints that bind (violated, or within 1% of a bound).
fn binding(e: &ridega::Evaluation) -> Result<Vec<String>> {
    Ok(constraint_status(e)?
        .iter()
        .filter(|c| c.get("binds") == Some(&Value::Bool(true)))
        .filter_map(|c| c.get("quantity").and_then(Value::as_str).map(String::from))
        .collect())
}

/// One line per constraint of the evaluation: value, bound, margin, whether it binds.
fn print_constraint_status(e: &ridega::Evaluation) -> Result<()> {
    let list = constraint_status(e)?;
    if list.is_empty() {
        return Ok(());
    }
    println!("  constraints (every one of the config; binds = violated or within 1% of a bound):");
    let num = |c: &Value, k: &str| c.get(k).and_then(Value::as_f64);
    for c in &list {
        let bound = match (num(c, "min"), num(c, "max")) {
            (Some(lo), Some(hi)) => format!("in [{lo}, {hi}]"),
            (Some(lo), None) => format!(">= {lo}"),
            (None, Some(hi)) => format!("<= {hi}"),
            (None, None) => "-".to_string(),
        };
        println!(
            "    {} = {:.6} {bound}, margin {:.6} ({:.2}%){}",
            c.get("quantity").and_then(Value::as_str).unwrap_or("?"),
            num(c, "value").unwrap_or(f64::NAN),
            num(c, "margin").unwrap_or(f64::NAN),
            100.0 * num(c, "relative_margin").unwrap_or(f64::NAN),
            if c.get("binds") == Some(&Value::Bool(true)) {
                "  BINDS"
            } else {
                ""
            }
        );
    }
    Ok(())
}

/// The design-level quantities of design `p` on each distinct vehicle of the scenarios (the
/// `[vehicle]` itself first, then each scenario whose load case differs from it), named by
/// where they are read: `[vehicle]` or the scenario's name.
fn design_quantities_list(
    cfg: &ValidConfig,
    objective: &Objective,
    p: &Params,
) -> Vec<(String, DesignQuantities)> {
    let mut seen = vec![*p];
    let mut out = vec![(
        "[vehicle]".to_string(),
        DesignQuantities::of(&objective.model(p)),
    )];
    for (i, s) in cfg.scenarios().iter().enumerate() {
        let case = objective.case_params(i, p);
        if !seen.contains(&case) {
            seen.push(case);
            out.push((
                s.name.clone(),
                DesignQuantities::of(&objective.model(&case)),
            ));
        }
    }
    out
}

fn quantities_text(q: &DesignQuantities) -> String {
    let f = q.natural_frequencies;
    let z = q.damping_ratios();
    format!(
        "sag suspension {:.4} m, seat {:.4} m; natural frequencies {:.3}, {:.3}, {:.3} Hz; damping ratios {:.3}, {:.3}, {:.3}",
        q.static_deflection_suspension, q.static_deflection_seat, f[0], f[1], f[2], z[0], z[1], z[2]
    )
}

fn design_quantities(cfg: &ValidConfig, objective: &Objective, p: &Params) -> Value {
    Value::Object(
        design_quantities_list(cfg, objective, p)
            .into_iter()
            .map(|(on, q)| {
                (
                    on,
                    json!({
                        "static_deflection_suspension": q.static_deflection_suspension,
                        "static_deflection_seat": q.static_deflection_seat,
                        "natural_frequencies": q.natural_frequencies,
                        "damping_ratios": q.damping_ratios(),
                    }),
                )
            })
            .collect(),
    )
}
