#!/usr/bin/env python3
"""A second simulator of two IMUs on an elbow, written apart from
`server/src/sim` (no code, constants or motion model shared): other
kinematics (a shoulder elevating in any plane, a two-axis elbow whose
flexion follows minimum-jerk moves between random targets, pronation
wandering on its own), other sensor errors (constant bias, bias walk,
scale and cross-axis errors, white noise, a per-board sample phase) and
soft tissue of three kinds (inertial lag, the skin following only part of
the pronation, a muscle's bulge turning the upper board as the elbow
flexes). The gyroscope reads the instantaneous rate at its timestamp.

  scripts/second_sim.py OUT_DIR SEED [SEED...]

writes OUT_DIR/s<SEED>/{upper,forearm}.csv (t,gx,gy,gz,ax,ay,az in s,
rad/s, m/s², the layout `gonio joint` reads), truth.csv
(t,flexion_deg,moving) and meta.json (the drawn parameters); score them
with scripts/second_sim_score.py. Standard library only (~15 s a session
at 208 Hz).

Ablations, in the environment: IDEAL=1 (no sensor error, no soft
tissue), HOLD=pronation,shoulder,skin,inertial,bulge,carrying (that part
held still or at zero; comma-separated).

Seeds 1-40 were looked at while this simulator was written and debugged
(and found the reference-pose bug of `reference::still_part`); report on
seeds not looked at.
"""
import bisect
import json
import math
import os
import random
import sys

G = 9.80665


# --- quaternions (w, x, y, z) -------------------------------------------------
def qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def qconj(q):
    return (q[0], -q[1], -q[2], -q[3])


def qaxis(axis, deg):
    n = math.sqrt(sum(c * c for c in axis))
    h = math.radians(deg) / 2
    s = math.sin(h) / n
    return (math.cos(h), axis[0] * s, axis[1] * s, axis[2] * s)


def qvec(v):
    """Rotation by the rotation vector v (radians)."""
    a = math.sqrt(sum(c * c for c in v))
    if a < 1e-12:
        return (1.0, v[0] / 2, v[1] / 2, v[2] / 2)
    s = math.sin(a / 2) / a
    return (math.cos(a / 2), v[0] * s, v[1] * s, v[2] * s)


def qlog(q):
    """Rotation vector of q (radians)."""
    w, x, y, z = q
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    n = math.sqrt(x * x + y * y + z * z)
    if n < 1e-12:
        return (2 * x, 2 * y, 2 * z)
    a = 2 * math.atan2(n, w)
    return (x / n * a, y / n * a, z / n * a)


def rot(q, v):
    p = qmul(qmul(q, (0.0, v[0], v[1], v[2])), qconj(q))
    return (p[1], p[2], p[3])


def random_rotation(r):
    u1, u2, u3 = r.random(), r.random(), r.random()
    return (math.sqrt(u1) * math.cos(2 * math.pi * u3), math.sqrt(1 - u1) * math.sin(2 * math.pi * u2),
            math.sqrt(1 - u1) * math.cos(2 * math.pi * u2), math.sqrt(u1) * math.sin(2 * math.pi * u3))


# --- slow random signals ------------------------------------------------------
class Wander:
    """A sum of three sines of random frequency and phase, amplitude ~1."""

    def __init__(self, r, f_lo, f_hi):
        self.parts = [(r.uniform(f_lo, f_hi), r.uniform(0, 2 * math.pi), r.uniform(0.5, 1.0)) for _ in range(3)]
        self.norm = math.sqrt(sum(a * a for _, _, a in self.parts) / 2)

    def at(self, t):
        return sum(a * math.sin(2 * math.pi * f * t + p) for f, p, a in self.parts) / self.norm


# --- the movement: minimum-jerk moves and rests -------------------------------
def min_jerk(s):
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


class Flexion:
    def __init__(self, r, start_rest_s):
        self.theta0 = r.uniform(0, 25)
        lo = self.theta0 + r.uniform(-5, 10)
        hi = min(150.0, lo + r.uniform(50, 130))
        self.peak_dps = r.uniform(10, 300) if r.random() < 0.8 else None  # None: a new speed each move
        segs = []  # (t0, t1, a, b): moving a -> b over [t0, t1]; rests between
        t, a = start_rest_s, self.theta0
        duration = r.uniform(50, 110)
        while t < duration:
            b = r.uniform(lo, hi)
            if abs(b - a) < 10:
                continue
            peak = self.peak_dps or r.uniform(10, 300)
            # A minimum-jerk move peaks at 1.875 times its mean rate.
            d = max(0.2, 1.875 * abs(b - a) / peak)
            segs.append((t, t + d, a, b))
            t += d
            a = b
            t += r.uniform(1.0, 8.0) if r.random() < 0.35 else r.uniform(0.0, 0.4)
        # Back near the start and a final rest.
        b = self.theta0 + r.uniform(-3, 3)
        d = max(0.3, 1.875 * abs(b - a) / (self.peak_dps or 60.0))
        segs.append((t, t + d, a, b))
        self.segs = segs
        self.starts = [sg[0] for sg in segs]
        self.end_s = t + d + r.uniform(2, 5)

    def at(self, t):
        """(theta, activity): activity 1 while moving, ramping smoothly to 0
        within 0.5 s either side (a shoulder settles; no step in any pose)."""
        i = bisect.bisect_right(self.starts, t) - 1
        nxt = self.starts[i + 1] if i + 1 < len(self.starts) else math.inf
        if i < 0:
            return self.theta0, ramp(nxt - t)
        t0, t1, a, b = self.segs[i]
        if t <= t1:
            return a + (b - a) * min_jerk((t - t0) / (t1 - t0)), 1.0
        # Either move's ramp, combined so that the activity stays smooth
        # (a minimum of the two distances has a kink, and with it the
        # shoulder's rate a step and its acceleration a spike).
        return b, 1.0 - (1.0 - ramp(t - t1)) * (1.0 - ramp(nxt - t))


def ramp(d):
    """1 at distance 0 from a move, 0 from 0.5 s on, smooth in between."""
    if d >= 0.5:
        return 0.0
    return 1.0 - min_jerk(d / 0.5)


class Session:
    def __init__(self, seed):
        r = random.Random(seed * 7919 + 17)
        self.r = r
        self.rate = r.choice([50.0, 52.0, 100.0, 104.0, 200.0, 208.0])
        self.start_rest_s = 0.0 if r.random() < 0.1 else r.uniform(1.0, 10.0)
        self.flex = Flexion(r, self.start_rest_s)
        self.elev0 = r.uniform(0, 110)              # shoulder elevation, degrees
        self.plane = r.uniform(-180, 180)           # its plane (azimuth)
        self.axial0 = r.uniform(-40, 40)            # humeral rotation
        self.carrying = r.uniform(0, 25)
        self.pron0 = r.uniform(-60, 60)
        self.pron_coupling = r.uniform(-0.25, 0.25)  # degrees of pronation per degree of flexion
        self.pron_wander = r.uniform(0, 15)
        self.shoulder_wander = r.uniform(0, 8)
        self.shoulder_coupling = r.uniform(-0.15, 0.15)
        self.w = [Wander(r, 0.03, 0.4) for _ in range(4)]
        self.upper_len, self.forearm_len = r.uniform(0.26, 0.34), r.uniform(0.22, 0.3)
        self.free = r.random() < 0.5
        # Soft tissue: inertial lag gain (degrees per 1000 °/s² of the segment),
        # the share of pronation the forearm board follows, the upper board's
        # turn about the hinge at full flexion (a muscle bulging).
        self.sta_inertial = r.uniform(0, 4)
        self.skin_follow = r.uniform(0.3, 1.0)
        self.bulge = r.uniform(-3, 3)
        self.mount = []
        self.site = []
        for seg in range(2):
            d = r.uniform(0.3, 0.8) * (self.upper_len if seg == 0 else self.forearm_len)
            az = r.uniform(-180, 180)
            radius = r.uniform(0.03, 0.05)
            self.site.append((radius * math.cos(math.radians(az)), radius * math.sin(math.radians(az)), -d))
            if self.free:
                m = random_rotation(r)
            else:
                # Board z out of the skin at its azimuth, x down the segment, ±12°.
                m = qmul(qaxis((0, 0, 1), az), qaxis((0, 1, 0), -90))
                for ax in [(1, 0, 0), (0, 1, 0), (0, 0, 1)]:
                    m = qmul(m, qaxis(ax, r.uniform(-12, 12)))
            self.mount.append(m)
        self.errors = []
        for seg in range(2):
            self.errors.append({
                "gyro_bias": [r.gauss(0, math.radians(0.15)) for _ in range(3)],
                "gyro_walk": math.radians(r.uniform(0.0, 0.01)),  # rad/s per sqrt(s)
                "gyro_scale": [1 + r.gauss(0, 0.01) for _ in range(3)],
                "gyro_cross": [r.gauss(0, math.radians(0.5)) for _ in range(3)],
                "gyro_noise": math.radians(0.004) * math.sqrt(self.rate / 2),
                "acc_bias": [r.gauss(0, 0.02 * G) for _ in range(3)],
                "acc_scale": [1 + r.gauss(0, 0.01) for _ in range(3)],
                "acc_noise": 80e-6 * G * math.sqrt(self.rate / 2),
                "phase": r.uniform(0, 1.0 / self.rate),
            })

    def angles(self, t):
        theta, act = self.flex.at(t)
        calm = 0.03 + act  # held still, a shoulder barely moves
        elev = self.elev0 + self.shoulder_wander * calm * self.w[0].at(t) + self.shoulder_coupling * (theta - self.flex.theta0)
        plane = self.plane + self.shoulder_wander * calm * self.w[1].at(t)
        axial = self.axial0 + self.shoulder_wander * calm * self.w[2].at(t)
        pron = self.pron0 + self.pron_coupling * (theta - self.flex.theta0) + self.pron_wander * calm * self.w[3].at(t)
        return theta, elev, plane, axial, pron

    def segments(self, t):
        """World orientations and the elbow's position: upper arm, forearm."""
        theta, elev, plane, axial, pron = self.angles(t)
        # Segment frames: z up the segment (distal is -z), y the flexion axis,
        # x anterior when hanging. Elevation turns -z forward in the plane.
        qu = qmul(qmul(qaxis((0, 0, 1), plane), qaxis((0, 1, 0), -elev)), qaxis((0, 0, 1), axial))
        qf = qmul(qmul(qmul(qu, qaxis((0, 1, 0), -theta)), qaxis((1, 0, 0), self.carrying)), qaxis((0, 0, 1), pron))
        elbow = rot(qu, (0, 0, -self.upper_len))
        return qu, qf, elbow, theta, pron

    def board(self, seg, t):
        """A board's world orientation and position at t."""
        qu, qf, elbow, theta, pron = self.segments(t)
        if seg == 0:
            sta = qaxis((0, 1, 0), -self.bulge * theta / 150.0)
            q = qmul(qmul(qu, sta), self.mount[0])
            p = rot(qu, self.site[0])
        else:
            # The skin near the elbow follows only part of the pronation.
            sta = qaxis((0, 0, 1), -(1 - self.skin_follow) * (pron - self.pron0))
            q = qmul(qmul(qf, sta), self.mount[1])
            s = rot(qf, self.site[1])
            p = (elbow[0] + s[0], elbow[1] + s[1], elbow[2] + s[2])
        return q, p

    def board_lagged(self, seg, t):
        """With the inertial soft tissue: the board lags its segment's
        angular acceleration (in the segment's frame)."""
        q, p = self.board(seg, t)
        if self.sta_inertial == 0:
            return q, p
        h = 0.01
        qs = [self.segments(t + k * h)[seg] for k in (-1, 0, 1)]
        w0 = qlog(qmul(qconj(qs[0]), qs[1]))
        w1 = qlog(qmul(qconj(qs[1]), qs[2]))
        alpha = [(b - a) / (h * h) for a, b in zip(w0, w1)]  # rad/s², segment frame
        # Degrees per 1000 °/s² is radians per 1000 rad/s².
        k = self.sta_inertial / 1000.0
        lag = qvec([-k * a for a in alpha])
        # Applied in the segment frame, before the mounting.
        m = self.mount[seg]
        q = qmul(qmul(q, qconj(m)), qmul(lag, m))
        return q, p

    def sample(self, seg, t, state):
        e = self.errors[seg]
        h = 1e-4
        qa, pa = self.board_lagged(seg, t - h)
        qb, pb = self.board_lagged(seg, t + h)
        q, p = self.board_lagged(seg, t)
        w = qlog(qmul(qconj(qa), qb))
        omega = [c / (2 * h) for c in w]
        hp = 2e-3
        _, p1 = self.board_lagged(seg, t - hp)
        _, p2 = self.board_lagged(seg, t + hp)
        acc = [(a - 2 * b + c) / (hp * hp) for a, b, c in zip(p1, p, p2)]
        f_world = (acc[0], acc[1], acc[2] + G)
        f = rot(qconj(q), f_world)
        r = self.r
        dt = state.get("dt", 0.0)
        state["walk"] = [b + e["gyro_walk"] * math.sqrt(dt) * r.gauss(0, 1) for b in state.get("walk", [0.0] * 3)]
        c = e["gyro_cross"]
        g = (omega[0] + c[0] * omega[1], omega[1] + c[1] * omega[2], omega[2] + c[2] * omega[0])
        g = [e["gyro_scale"][i] * g[i] + e["gyro_bias"][i] + state["walk"][i] + r.gauss(0, e["gyro_noise"]) for i in range(3)]
        a = [e["acc_scale"][i] * f[i] + e["acc_bias"][i] + r.gauss(0, e["acc_noise"]) for i in range(3)]
        return g, a


def write(out, seed):
    s = Session(seed)
    if os.environ.get("IDEAL"):
        # No sensor error and no soft tissue: what is left is the kinematics.
        s.sta_inertial, s.skin_follow, s.bulge = 0.0, 1.0, 0.0
        for e in s.errors:
            e.update(gyro_bias=[0] * 3, gyro_walk=0, gyro_scale=[1] * 3, gyro_cross=[0] * 3, gyro_noise=0,
                     acc_bias=[0] * 3, acc_scale=[1] * 3, acc_noise=0)
    for knob in os.environ.get("HOLD", "").split(","):
        # Ablations: HOLD=pronation,shoulder,... sets that part still.
        if knob == "pronation":
            s.pron_wander, s.pron_coupling = 0.0, 0.0
        elif knob == "shoulder":
            s.shoulder_wander, s.shoulder_coupling = 0.0, 0.0
        elif knob == "inertial":
            s.sta_inertial = 0.0
        elif knob == "bulge":
            s.bulge = 0.0
        elif knob == "skin":
            s.sta_inertial, s.skin_follow, s.bulge = 0.0, 1.0, 0.0
        elif knob == "carrying":
            s.carrying = 0.0
    d = os.path.join(out, f"s{seed}")
    os.makedirs(d, exist_ok=True)
    end = s.flex.end_s
    for seg, name in enumerate(["upper", "forearm"]):
        e = s.errors[seg]
        state = {}
        with open(os.path.join(d, f"{name}.csv"), "w") as f:
            f.write("t,gx,gy,gz,ax,ay,az\n")
            k, last = 0, None
            while True:
                t = e["phase"] + k / s.rate + s.r.gauss(0, 5e-5)
                if t > end:
                    break
                state["dt"] = 0.0 if last is None else t - last
                last = t
                g, a = s.sample(seg, t, state)
                f.write(f"{t:.6f}," + ",".join(f"{v:.7f}" for v in g) + "," + ",".join(f"{v:.6f}" for v in a) + "\n")
                k += 1
    with open(os.path.join(d, "truth.csv"), "w") as f:
        f.write("t,flexion_deg,moving\n")
        k = 0
        while k / 200.0 <= end:
            t = k / 200.0
            th, act = s.flex.at(t)
            f.write(f"{t:.4f},{th:.5f},{1 if act > 0 else 0}\n")
            k += 1
    meta = {k: v for k, v in vars(s).items() if isinstance(v, (int, float, bool))}
    meta["peak_dps"] = s.flex.peak_dps
    meta["theta0"] = s.flex.theta0
    meta["end_s"] = end
    with open(os.path.join(d, "meta.json"), "w") as f:
        json.dump(meta, f, indent=1)


if __name__ == "__main__":
    out = sys.argv[1]
    for a in sys.argv[2:]:
        write(out, int(a))
