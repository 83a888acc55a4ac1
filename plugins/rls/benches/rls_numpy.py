#!/usr/bin/env python3
"""The rls ACT's step in NumPy, for the benchmark's side-by-side ratio (benches/rls_step.rs).

The same update as multicon_control::estimation with the benchmark's settings: Delta-filtered
data (T = 1), the CARIMA regressor, Cluett's normalisation (c = 1), Ydstie's forgetting
(sigma, lambda_min), the trace bound by the trace-keeping lambda, and Bierman's UDU update or
the plain one; no dead-zone (every sample updates). Written as a NumPy user would: vector
operations where the algorithm allows them, a Python loop over Bierman's columns.

usage: rls_numpy.py DATA_FILE na nb delay udu|plain
DATA_FILE: little-endian f64 pairs (u, y). Prints "ns_per_step <value>" and "theta <values>".
"""
import sys
import time

import numpy as np

P0, SIGMA, LAMBDA_MIN, TRACE_MAX, C = 10.0, 100.0, 0.95, 1e4, 1.0


def lambda_for_trace(trace, s, q, target):
    b = trace - target * s
    c = max(s * trace - q, 0.0)
    root = np.sqrt(b * b + 4.0 * target * c)
    return (b + root) / (2.0 * target) if b >= 0.0 else 2.0 * c / (root - b)


class Estimator:
    def __init__(self, na, nb, delay, udu):
        self.na, self.nb, self.d, self.udu = na, nb, delay, udu
        n = na + nb
        self.theta = np.zeros(n)
        self.U = np.eye(n)
        self.D = np.full(n, P0)
        self.P = np.eye(n) * P0
        self.yhist = np.zeros(na)
        self.uhist = np.zeros(delay + nb)
        self.last_y = self.last_u = None
        self.since = 0

    def trace(self):
        if self.udu:
            return float(np.sum(self.D * np.sum(self.U * self.U, axis=0)))
        return float(np.trace(self.P))

    def step(self, u, y):
        if self.last_y is None:
            self.last_y, self.last_u, self.since = y, u, 0
        else:
            self.since += 1
        uf, yf = u - self.last_u, y - self.last_y
        self.last_u, self.last_y = u, y
        self.uhist = np.roll(self.uhist, 1)
        self.uhist[0] = uf
        phi = np.concatenate((-self.yhist, self.uhist[self.d:self.d + self.nb]))
        if self.since >= max(self.na + 1, self.d + self.nb):
            self.update(phi, yf)
        self.yhist = np.roll(self.yhist, 1)
        if self.na:
            self.yhist[0] = yf

    def update(self, phi, yf):
        e = yf - self.theta @ phi
        nrm = max(np.max(np.abs(phi)), C)
        x, en = phi / nrm, e / nrm
        trace = self.trace()
        if self.udu:
            f = self.U.T @ x
            g = self.D * f
            s = float(f @ g)
        else:
            g = self.P @ x
            s = float(x @ g)
        lam = min(max(1.0 - en * en / (SIGMA * (1.0 + s)), LAMBDA_MIN), 1.0)
        if lam < 1.0:
            pphi = self.U @ g if self.udu else g
            lam = max(lam, min(lambda_for_trace(trace, s, float(pphi @ pphi), TRACE_MAX), 1.0))
        if self.udu:
            n = len(x)
            k = np.zeros(n)
            alpha = lam
            for j in range(n):
                alpha_prev = alpha
                alpha = alpha_prev + f[j] * g[j]
                self.D[j] *= alpha_prev / alpha
                old = self.U[:j, j].copy()
                self.U[:j, j] = old - (f[j] / alpha_prev) * k[:j]
                k[:j] += old * g[j]
                k[j] = g[j]
            gain = k / alpha
            self.D /= lam
        else:
            alpha = lam + s
            gain = g / alpha
            self.P = (self.P - np.outer(g, g) / alpha) / lam
        self.theta = self.theta + gain * en


def main():
    path, na, nb, delay, kind = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
    data = np.fromfile(path, dtype="<f8").reshape(-1, 2)
    est = Estimator(na, nb, delay, kind == "udu")
    samples = [(float(u), float(y)) for u, y in data]
    start = time.perf_counter_ns()
    for u, y in samples:
        est.step(u, y)
    elapsed = time.perf_counter_ns() - start
    print(f"ns_per_step {elapsed / len(samples):.1f}")
    print("theta " + " ".join(repr(float(v)) for v in est.theta))


if __name__ == "__main__":
    main()
