#!/usr/bin/env python3
"""Search speed of two builds side by side (docs/benchmarks.md, "search speed against kernel
speed"): `ridega run` of the BEFORE and the AFTER binary on the three searches, interleaved,
with the kernel's rate (the AFTER binary's bench ga kernel rows) measured in each round (4000
designs: short, so a burst of load can skew it; `ridega bench ga` measures the kernel on as many
designs as each search instead). Best of each figure over the rounds; prints
every figure, then the ratios and a JSON summary."""
import json, os, subprocess, sys, tempfile
ROUNDS = int(sys.argv[3]) if len(sys.argv) > 3 else 3
GENS = int(sys.argv[4]) if len(sys.argv) > 4 else 300
# Usage: python3 docs/search-speed.py BEFORE_DIR AFTER_DIR [ROUNDS] [GENERATIONS], from the
# repository root; each DIR holds a release build of ridega and ridega-worker.
BINS = {"before": sys.argv[1], "after": sys.argv[2]}

best = {}
kernel = {}
def run(which, search, t):
    b = BINS[which]
    env = dict(os.environ, RIDEGA_WORKER=f"{b}/ridega-worker")
    env.pop("RAYON_NUM_THREADS", None)
    sets = [f"ga.max_generations={GENS}", "ga.window=0"]
    if search == "single":
        cfg = "configs/paper.toml"; env["RAYON_NUM_THREADS"] = str(t)
    elif search == "in-process":
        cfg = "configs/paper-islands.toml"; sets.append("islands.workers=0"); env["RAYON_NUM_THREADS"] = str(t)
    else:
        cfg = "configs/paper-islands.toml"; sets.append(f"islands.workers={t}")
        if t == 1:
            env["RAYON_NUM_THREADS"] = "1"
    out = tempfile.mkdtemp(prefix="ridega-speed-")
    cmd = [f"{b}/ridega", "run", "--config", cfg, "--out", out, "--force", "--quiet"]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, env=env, check=True)
    tm = json.load(open(f"{out}/timing.json"))
    res = json.load(open(f"{out}/result.json"))
    subprocess.run(["rm", "-rf", out])
    return tm, res["best"]["objective"]["value"] if "objective" in res.get("best", {}) else None
for r in range(ROUNDS):
    k = json.loads(subprocess.run([f"{BINS['after']}/ridega", "bench", "ga", "--generations", "1", "--rounds", "1", "--evals", "4000", "--format", "json"], check=True, capture_output=True, text=True).stdout)
    for row in k["kernel"]:
        kernel[row["threads"]] = max(kernel.get(row["threads"], 0), row["evaluations_per_second"])
    for t in (1, 2):
        for search in ("single", "in-process", "workers"):
            for which in ("before", "after"):
                tm, j = run(which, search, t)
                key = f"{which} {search} {t}"
                eps = tm["evaluations_per_second"]
                if key not in best or eps > best[key]["evaluations_per_second"]:
                    best[key] = dict(tm, best=j)
                print(f"round {r} {key}: {eps:.0f}/s wall {tm['wall_seconds']:.2f} evals {tm['evaluations']} share {tm.get('kernel_share')}", flush=True)
print("kernel", kernel)
summary = {}
for key, tm in best.items():
    t = int(key.split()[-1])
    summary[key] = {"evaluations_per_second": tm["evaluations_per_second"], "ratio": tm["evaluations_per_second"] / kernel[t], "evaluations": tm["evaluations"], "wall_seconds": tm["wall_seconds"], "kernel_share": tm.get("kernel_share")}
    print(f"{key:28s} {tm['evaluations_per_second']:8.0f}/s  ratio {tm['evaluations_per_second']/kernel[t]:.3f}  share {tm.get('kernel_share')}")
json.dump({"kernel": kernel, "rounds": ROUNDS, "generations": GENS, "best": summary}, sys.stdout, indent=1)
