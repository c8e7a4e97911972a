#!/usr/bin/env bash
# The REST API fuzzed from its own OpenAPI document with schemathesis
# (PyPI): `gonio serve --simulate` on a fresh database, logged in as an
# admin, every operation generated from the document (valid and invalid
# input), every schemathesis check. Fails on any finding, on a 5xx, or if
# the server is not alive and healthy afterwards.
#
#   scripts/api-fuzz.sh [MAX_EXAMPLES]     (default 30 per operation)
#
# Needs target/debug/gonio (cargo build) and python3; installs schemathesis
# into target/schemathesis-venv on first use. Not fuzzed, and why:
#   /api/logout, /api/me/password, /api/users/{id}: would end or lock the
#     fuzzer's own login (tests/accounts.rs covers them);
#   /api/login, /api/setup: the failed-login limit answers 429 by design;
#   /api/stations/{station}/live: a WebSocket (tests/server_live.rs);
#   frequency, relative and gyroscope calibration: they take up to 300 s of
#     wall-clock time each by design (their inputs' bounds are tested in
#     tests/server_live.rs).
# Accepted findings (tests/api-fuzz-baseline.json, by operation, check and
# status; anything else fails the run): a 422 for input the schema allows
# but the request cannot mean, each with its reason in the answer —
#   a CSV export without `stream`; an algorithm parameter the algorithm does
#   not have; a session (or recording) for a patient id that does not exist;
#   validating a session that has no joint angles; assessing one with no
#   trusted angle or no whole repetition; a device path that is not a serial
#   port on this computer.
# To accept a new one after review: ST_EXTRA=--baseline-update scripts/api-fuzz.sh
set -euo pipefail
cd "$(dirname "$0")/.."
examples="${1:-30}"
bin="${GONIO_BIN:-target/debug/gonio}"
venv=target/schemathesis-venv
if [ ! -x "$venv/bin/schemathesis" ]; then
  echo "[api-fuzz] installing schemathesis into $venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q "schemathesis==4.32.5"
fi
work=$(mktemp -d)
trap 'kill $server 2>/dev/null || true; rm -rf "$work"' EXIT
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
base="http://127.0.0.1:$port"
echo "fuzz-admin-password" | "$bin" user add fuzz --role admin --db "$work/g.db" > /dev/null
"$bin" serve --simulate --db "$work/g.db" --bind "127.0.0.1:$port" > "$work/serve.log" 2>&1 &
server=$!
for _ in $(seq 100); do curl -sf "$base/api/health" > /dev/null && break; sleep 0.2; done
cookie=$(curl -s -i -X POST -H 'content-type: application/json' \
  -d '{"username":"fuzz","password":"fuzz-admin-password"}' "$base/api/login" |
  sed -n 's/^set-cookie: gonio_session=\([0-9a-f]*\).*/\1/Ip')
[ -n "$cookie" ] || { echo "[api-fuzz] could not log in"; cat "$work/serve.log"; exit 1; }
printf '[auth.openapi.session]\napi_key = "%s"\n' "$cookie" > "$work/schemathesis.toml"
# A body over the 64 kB limit is refused from its Content-Length with 413
# (RFC 9110), before it is read: a right answer to schema-violating data.
printf '\n[checks.negative_data_rejection]\nexpected-statuses = ["400", "401", "403", "404", "405", "406", "409", "413", "415", "422", "428", "429"]\n' >> "$work/schemathesis.toml"
# Under CI one fixed seed, so a red run can be replayed; elsewhere a new one
# each time (printed at the end) to explore further.
seed=()
if [ "${CI:-}" = true ]; then seed=(--seed "${API_FUZZ_SEED:-20261213}"); fi
echo "[api-fuzz] schemathesis, $examples examples per operation, against $base ${seed[*]}"
fuzz() {
  "$venv/bin/schemathesis" --config-file "$work/schemathesis.toml" run "$base/api/openapi.json" \
    --checks all --max-examples "$examples" --request-timeout 20 --workers 1 \
    --exclude-path /api/logout --exclude-path /api/me/password --exclude-path '/api/users/{id}' \
    --exclude-path /api/login --exclude-path /api/setup --exclude-path '/api/stations/{station}/live' \
    --exclude-path '/api/stations/{station}/acquisition/frequency' \
    --exclude-path '/api/stations/{station}/acquisition/relative-calibration' \
    --exclude-path '/api/stations/{station}/devices/gyro-calibration' \
    --suppress-health-check all "${seed[@]}" --baseline tests/api-fuzz-baseline.json ${ST_EXTRA:-} 2>&1 | tee target/api-fuzz-report.txt | grep -vE '^\s*$' | tail -40
  return "${PIPESTATUS[0]}"
}
set +e
fuzz
rc=$?
# One worker: hypothesis (inside schemathesis) parses lambdas' source with
# `ast.parse`, and two worker threads doing that at once on CPython before
# 3.11.8/3.12.1 corrupt the AST constructor's recursion count (CPython
# gh-106905: "SystemError: AST constructor recursion depth mismatch"). This
# machine's Python is 3.11.7; with --workers 2 a CI run crashed so on both
# tries, every request having passed. Should the tool still crash with no
# finding, it is run once more, and says so; a finding never is.
if [ "$rc" -ne 0 ] && grep -q "SystemError" target/api-fuzz-report.txt && ! grep -q "^Failures:" target/api-fuzz-report.txt; then
  echo "[api-fuzz] schemathesis crashed (a Python SystemError, not a finding about the API): running it once more"
  fuzz
  rc=$?
fi
set -e
alive=ok
kill -0 $server 2>/dev/null || alive="the server died"
health=$(curl -s "$base/api/health" || true)
echo "[api-fuzz] after the run: server $alive; health: $health"
if grep -q "panicked" "$work/serve.log"; then
  echo "[api-fuzz] the server panicked:"; grep -A5 panicked "$work/serve.log"; exit 1
fi
[ "$alive" = ok ] && echo "$health" | grep -q '"database":"ok"' || exit 1
exit "$rc"
