#!/usr/bin/env bash
# The filters on an emulated Cortex-M4F (QEMU's mps2-an386, the board image's
# compiler settings) against the host: each filter's digest of the reference
# run (firmware/src/fusion/reference.rs) must be bit-identical, and the
# instructions one update executes on the M4 are printed.
# Needs qemu-system-arm (Debian: apt-get install qemu-system-arm) and the
# thumbv7em-none-eabihf target.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v qemu-system-arm >/dev/null 2>&1; then
  echo "qemu-system-arm is not installed (Debian: apt-get install qemu-system-arm)" >&2
  exit 2
fi
echo "building the emulated-board image and the host's digests"
( cd firmware/qemu && cargo build --release -q )
cargo build --release -q -p gonio-firmware --example fusion_digests
echo "running it under qemu-system-arm -machine mps2-an386 -icount shift=0"
board=$(cd firmware/qemu && timeout 300 cargo run --release -q)
host=$(target/release/examples/fusion_digests)
echo "$board"
if ! diff <(grep '^digest' <<<"$board") <(grep '^digest' <<<"$host"); then
  echo "FAIL: the emulated Cortex-M4 and the host disagree (< board, > host)" >&2
  exit 1
fi
echo "digests: the emulated Cortex-M4 and the host agree bit for bit ($(grep -c '^digest' <<<"$host") filters, 2000 updates each)"
echo
echo "| filter | instructions per update on the Cortex-M4 (opt-level z, as the board image) |"
echo "|---|---|"
grep '^instructions' <<<"$board" | while read -r _ name n; do echo "| $name | $n |"; done
