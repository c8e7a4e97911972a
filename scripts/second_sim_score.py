#!/usr/bin/env python3
"""Scores `gonio joint` on scripts/second_sim.py's sessions against their
truth.

  scripts/second_sim_score.py GONIO DIR... [--live]

(GONIO: the binary, e.g. target/release/gonio; --live: `gonio joint
--live`, else in hindsight, its default.)

Per session: RMSE over all samples and over the trusted ones from the
first movement on, the untrusted share there, samples outside ±180°, the
sign that fits (anatomical or not), seconds from the first movement to
the first trusted value, and how often the error is within twice the
uncertainty. The zero is the truth's mean over the reference pose the
binary says it took (on stderr): the start's, the first still second
later on, or the functional quarter second; the sign is the one that
fits, and which one is reported.
"""
import bisect
import csv
import json
import math
import os
import re
import subprocess
import sys


def read(path):
    with open(path) as f:
        r = csv.reader(f)
        next(r)
        return [[float(x) if x != "" else math.nan for x in row] for row in r]


def score(gonio, d, live):
    cmd = [gonio, "joint", "--upper", f"{d}/upper.csv", "--forearm", f"{d}/forearm.csv"] + (["--live"] if live else [])
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        return {"name": os.path.basename(d), "error": p.stderr.strip().splitlines()[-1] if p.stderr else "failed"}
    lines = p.stdout.strip().splitlines()
    rows = [[float(x) if x != "" else math.nan for x in l.split(",")] for l in lines[1:]]
    meta = json.load(open(f"{d}/meta.json"))
    truth = read(f"{d}/truth.csv")
    tt = [r[0] for r in truth]

    def at(t):
        i = bisect.bisect_left(tt, t)
        if i == 0 or i >= len(tt):
            return None
        a, b = truth[i - 1], truth[i]
        return a[1] + (b[1] - a[1]) * (t - a[0]) / (b[0] - a[0])

    # The reference pose's truth: the pose the product says it took.
    t0 = rows[0][0]
    m = re.search(r"first still moment, ([0-9.]+) s in", p.stderr)
    f = re.search(r"moment it moved least, ([0-9.]+) s in", p.stderr)
    if m:
        kind, zero_from, span = "later", t0 + float(m.group(1)), 1.0
    elif f:
        kind, zero_from, span = "functional", t0 + float(f.group(1)), 0.25
    else:
        kind, zero_from, span = "start", t0, 1.0
    window = [r[1] for r in truth if zero_from <= r[0] < zero_from + span]
    zero = sum(window) / len(window)
    t_move = meta["start_rest_s"]
    scored = [(r[0], r[1], r[5], r[6] == 1, at(r[0])) for r in rows if r[0] >= t_move]
    scored = [s for s in scored if s[4] is not None]
    if not scored:
        return {"name": os.path.basename(d), "error": "no sample scored"}
    best = None
    for sign in (1, -1):
        errs = [s[1] - sign * (s[4] - zero) for s in scored]
        rmse = math.sqrt(sum(e * e for e in errs) / len(errs))
        if best is None or rmse < best[0]:
            best = (rmse, sign, errs)
    rmse, sign, errs = best
    tr = [e for e, s in zip(errs, scored) if s[3]]
    first_trusted = next((s[0] for s in scored if s[3]), None)
    outside = sum(1 for r in rows if abs(r[1]) > 180.0)
    within = sum(1 for e, s in zip(errs, scored) if not math.isnan(s[2]) and abs(e) <= 2 * s[2]) / len(scored)
    # Trusted errors over 5° (a wrong value shown as fact).
    bad = sum(1 for e in tr if abs(e) > 5)
    return {
        "name": os.path.basename(d),
        "rate": meta["rate"], "peak": meta["peak_dps"], "free": meta["free"], "carrying": meta["carrying"],
        "elev": meta["elev0"], "skin": meta["skin_follow"], "bulge": meta["bulge"], "inertial": meta["sta_inertial"],
        "rmse_all": rmse,
        "rmse_trusted": math.sqrt(sum(e * e for e in tr) / len(tr)) if tr else None,
        "untrusted": 1 - len(tr) / len(scored),
        "outside": outside, "sign": sign, "kind": kind,
        "trusted_after": None if first_trusted is None else first_trusted - t_move,
        "within_2u": within, "trusted_over_5": bad / max(1, len(tr)),
    }


def main():
    args = sys.argv[1:]
    live = "--live" in args
    args = [a for a in args if a != "--live"]
    gonio, dirs = args[0], args[1:]
    res = [score(gonio, d, live) for d in dirs]
    f = lambda v: "—" if v is None else f"{v:.2f}"
    print("| session | Hz | peak °/s | free | γ | elev | RMSE all | RMSE trusted | untrusted | ±180 | sign | trusted after (s) | within 2u | trusted >5° |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    ok = [r for r in res if "error" not in r]
    for r in res:
        if "error" in r:
            print(f"| {r['name']} | error: {r['error']} |")
            continue
        print(f"| {r['name']} | {r['rate']:.0f} | {'varied' if r['peak'] is None else format(r['peak'], '.0f')} | {'free' if r['free'] else 'prot'} | {r['carrying']:.0f} | {r['elev']:.0f} | "
              f"{r['rmse_all']:.2f} | {f(r['rmse_trusted'])} | {100 * r['untrusted']:.1f} % | {r['outside']} | {r['sign']:+d} {r['kind']} | "
              f"{f(r['trusted_after'])} | {100 * r['within_2u']:.0f} % | {100 * r['trusted_over_5']:.1f} % |")
    n = len(ok)
    if n == 0:
        sys.exit(f"no session scored ({len(res)} errors)")
    tr = [r["rmse_trusted"] for r in ok if r["rmse_trusted"] is not None]
    after = sorted(r["trusted_after"] for r in ok if r["trusted_after"] is not None)
    trusted = f"trusted mean {sum(tr) / len(tr):.2f} worst {max(tr):.2f}" if tr else "trusted: none"
    pct = lambda v: "—" if not v else f"{v[len(v) // 2]:.1f} s, 90th {v[int(0.9 * (len(v) - 1))]:.1f} s"
    print(
        f"\n{n} sessions scored, {len(res) - n} errors; "
        f"RMSE all mean {sum(r['rmse_all'] for r in ok) / n:.2f} worst {max(r['rmse_all'] for r in ok):.2f}; "
        f"{trusted} ({n - len(tr)} never trusted); "
        f"untrusted mean {100 * sum(r['untrusted'] for r in ok) / n:.1f} %; "
        f"trusted > 2°: {sum(1 for v in tr if v > 2)}; all > 3°: {sum(1 for r in ok if r['rmse_all'] > 3)}; "
        f"untrusted > 10 %: {sum(1 for r in ok if r['untrusted'] > 0.1)}; outside ±180°: {sum(1 for r in ok if r['outside'])}; "
        f"sign −: {sum(1 for r in ok if r['sign'] < 0)}; trusted after median {pct(after)}"
    )


if __name__ == "__main__":
    main()
