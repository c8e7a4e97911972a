#!/usr/bin/env bash
# The simulated 7-subject cohort of the README's validation table: every
# subject in P1 and P2, arm at 0°, 45° and 90° (sagittal), all three
# velocities, recorded with `gonio sim --record` and analysed with
# `gonio validate` (all algorithms, method total).
#   scripts/cohort.sh [OUT_DIR]   (default: target/cohort)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/cohort}
cargo build --release -q -p gonio
gonio=target/release/gonio
mkdir -p "$out"
dirs=()
for p in p1 p2; do
  for incl in 0 45 90; do
    for seed in 1 2 3 4 5 6 7; do
      d="$out/$p-$incl-s$seed"
      "$gonio" sim --record "$d" --seed "$seed" --placement "$p" --inclination "$incl" > /dev/null
      dirs+=("$d")
    done
    echo "recorded $p at ${incl}°" >&2
  done
done
"$gonio" validate "${dirs[@]}" --out "$out/table.csv"
