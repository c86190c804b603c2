#!/usr/bin/env bash
# The 20-seed studies behind docs/optimisers.md ("Which optimiser"): every variant at a budget of
# 5000 evaluations on configs/paper.toml and configs/rough-road.toml, then `ridega compare` against
# the dense-search optimum (cargo run --release -p ridega-coordinator --example optimum -- CONFIG).
#
#   bash docs/optimisers.sh [OUT]        (default OUT = results/optimisers; run from the repo root)
#
# Writes OUT/<config>/<variant>/ (study folders), OUT/<config>.md (the compare tables) and
# OUT/walls.txt (each study's wall time).
set -euo pipefail
B=$(realpath "${RIDEGA:-target/release/ridega}")
OUT=$(realpath -m "${1:-results/optimisers}")
mkdir -p "$OUT"
declare -A OPTIMUM=([paper]=0.003471909307780915 [rough-road]=19.245719394525192)
variant() {
  case $1 in
    seed)           echo "ga.max_evaluations=5000" ;;
    reliable)       echo "ga.preset=reliable" ;;
    seed-polish)    echo "ga.max_evaluations=5000 ga.polish=pattern" ;;
    ga-feas-polish) echo "ga.preset=reliable ga.algorithm=ga ga.selection=tournament ga.elitism=2 ga.population=100" ;;
    de)             echo "ga.preset=reliable ga.algorithm=de ga.de_variant=current-to-best-1-bin ga.population=40" ;;
    cmaes-nopolish) echo "ga.preset=reliable ga.polish=none" ;;
  esac
}
VARIANTS=(seed reliable seed-polish ga-feas-polish de cmaes-nopolish)
for cfg in paper rough-road; do
  for v in "${VARIANTS[@]}"; do
    sets=()
    for s in $(variant "$v"); do sets+=(--set "$s"); done
    rm -rf "${OUT:?}/$cfg/$v"
    t0=$(date +%s.%N)
    "$B" study --config "configs/$cfg.toml" --runs 20 --seed 1 --out "$OUT/$cfg/$v" --quiet "${sets[@]}"
    t1=$(date +%s.%N)
    echo "$cfg $v $(echo "$t1 - $t0" | bc) s" | tee -a "$OUT/walls.txt"
  done
  (cd "$OUT/$cfg" && "$B" compare "${VARIANTS[@]}" --target "${OPTIMUM[$cfg]}" --format md) > "$OUT/$cfg.md"
done
