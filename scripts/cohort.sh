#!/usr/bin/env bash
# The simulated cohort of the README's validation tables: 7 subjects, each
# in P1 and P2, protocol and free board placement, the arm at 0°, 45° and
# 90° in the sagittal and the frontal plane, all three velocities; recorded
# with `gonio sim --record` and analysed with `gonio validate` (all four
# fusion algorithms, both joint-angle methods).
#   scripts/cohort.sh [OUT_DIR]   (default: target/cohort; ~6 min on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/cohort}
cargo build --release -q -p gonio
gonio=target/release/gonio
mkdir -p "$out"
dirs=()
for p in p1 p2; do
  for m in protocol free; do
    for pose in sagittal:0 sagittal:45 sagittal:90 frontal:45 frontal:90; do
      plane=${pose%%:*} incl=${pose##*:}
      for seed in 1 2 3 4 5 6 7; do
        d="$out/$p-$m-$plane-$incl-s$seed"
        dirs+=("$d")
        [ -f "$d/meta.json" ] && continue
        while [ "$(jobs -rp | wc -l)" -ge "$(nproc)" ]; do wait -n; done
        "$gonio" sim --record "$d" --seed "$seed" --placement "$p" --mounting "$m" \
          --plane "$plane" --inclination "$incl" > /dev/null &
      done
    done
    echo "recording $p, $m placement" >&2
  done
done
wait
"$gonio" validate "${dirs[@]}" --method all --out "$out/table.csv"
