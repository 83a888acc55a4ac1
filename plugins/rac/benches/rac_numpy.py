#!/usr/bin/env python3
"""The RAC step of plugins/rac (docs/rac.md) in NumPy, timed: what benches/rac_step.rs compares
the Rust step with. Usage: rac_numpy.py CASE STEPS; prints `ns_per_step N`, then the final theta.

The same algorithm as src/core.rs, written the way NumPy code is: arrays for the histories
(newest first, shifted in place), dot products for the filters, the regressor and the law.
The loop is closed on the same difference-equation plant as the Rust bench, with the same
setpoint, so both do the same arithmetic and end at the same theta.
"""
import sys
import time

import numpy as np

# (k, nf, ng, Pn, Pd, Qn, Qd, plant A, plant B, plant delay beyond the hold)
CASES = {
    # Table 3.1 run 4: Rohrs model I, orders 3/3, model delay 0, Q = 5 Delta (theta of 8).
    "rohrs_run4": (1, 3, 5, [1.0], [1.0], [5.0, -5.0], [1.0],
                   [1.0, -0.75916, 0.013708, -0.0000914], [0.31265, 0.19336, 0.0029163], 3),
    # Table 3.2 run 7: heater, na = 1, nb = 2, d^ = 5, P = 3(1 - 0.66 z^-1), Q = 3 Delta/(1 - 0.7 z^-1)
    # (theta of 10).
    "csth_run7": (5, 2, 8, [3.0, -1.98], [1.0], [3.0, -3.0], [1.0, -0.7],
                  [1.0, -0.8668779], [0.02112534, 0.07871623], 7),
}
H = 210  # history length, as the Rust instance's (regressor span + filters + replay)


class Filt:
    def __init__(self, n, d, delay=0):
        d0 = d[0]
        self.n = np.asarray(n, float) / d0
        self.d = np.asarray(d, float) / d0
        self.delay = delay
        self.x = np.zeros(delay + len(n))
        self.y = np.zeros(len(d) - 1)

    def step(self, x):
        push(self.x, x)
        v = self.n @ self.x[self.delay:] - self.d[1:] @ self.y
        if len(self.y):
            push(self.y, v)
        return v


def push(h, v):
    """Shift the history h (newest first) by one in place and put v in front."""
    h[1:] = h[:-1]
    h[0] = v


def main():
    case, steps = sys.argv[1], int(sys.argv[2])
    k, nf, ng, pn, pd, qn, qd, a, b, pdelay = CASES[case]
    tn = np.convolve(pn, qd)
    td = np.array([1.0])
    t1 = tn.sum() / td.sum()
    fp, fq = Filt(pn, pd), Filt(qn, qd, k - 1)
    fz, fu = Filt(td, tn), Filt(td, tn)
    zh, zfh, ufh, uh = np.zeros(H), np.zeros(H), np.zeros(H), np.zeros(H)
    theta = np.ones(nf + ng)
    db, zu2, c, g0min = 0.0, 100.0, 1.0, 1e-4
    a, b = np.asarray(a), np.asarray(b)
    py, pu = np.zeros(len(a) - 1), np.zeros(pdelay + 1 + len(b))
    u_prev = 0.0
    start = time.perf_counter_ns()
    for t in range(steps):
        # the plant: y(t) from U up to t - 1
        push(pu, u_prev)
        y = b @ pu[pdelay:pdelay + len(b)] - a[1:] @ py
        push(py, y)
        sp = 1.0 if (t // 100) % 2 == 0 else -1.0
        # signals
        push(uh, u_prev)
        push(ufh, fu.step(u_prev))
        z = fp.step(y) + fq.step(u_prev)
        push(zh, z)
        push(zfh, fz.step(z))
        dzf = zfh[:-1] - zfh[1:]
        duf = ufh[:-1] - ufh[1:]
        # estimator
        psi = zh[0] - t1 * zfh[k]
        x = np.concatenate([dzf[k:k + nf], duf[k - 1:k - 1 + ng]])
        n = max(c, np.abs(zh[:k + nf + 1]).max(), np.abs(uh[:k + ng]).max())
        x = x / n
        xx = x @ x
        e = psi / n - theta @ x
        if xx > 0 and abs(e) > db:
            z2 = zu2 if abs(e) > (2 + 2 * zu2 * xx) / (2 + zu2 * xx) * db else 2 * (abs(e) - db) / ((2 * db - abs(e)) * xx)
            theta = theta + z2 * e * x / (1 + z2 * xx)
        # law
        f, g = theta[:nf], theta[nf:]
        rest = f @ dzf[:nf] + g[1:] @ duf[:ng - 1] + t1 * zfh[0]
        uf_now = ufh[0] + (sp - rest) / max(g[0], g0min)
        u_prev = float(np.clip(tn @ np.concatenate([[uf_now], ufh[:len(tn) - 1]]) - td[1:] @ uh[:len(td) - 1], -10, 110))
    elapsed = time.perf_counter_ns() - start
    print("ns_per_step", elapsed / steps)
    print("theta", " ".join(repr(float(v)) for v in theta))


if __name__ == "__main__":
    main()
