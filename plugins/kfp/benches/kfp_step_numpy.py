#!/usr/bin/env python3
"""The kfp step in NumPy, timed: the comparison the kfp benchmark (kfp_step.rs) prints.

Usage: python3 kfp_step_numpy.py CASES_JSON
CASES_JSON: [{"name": ..., "a": [...], "b": [...], "delay": d, "n2": N2, "r1": R1, "r2": R2}, ...]
Prints one line per case and part: "<name>\t<part>\t<seconds per step>", part "step" (the whole
kfp step, as kfp_step.rs's ACT step computes it) or "update" (the Kalman update alone, dense).

The same computations as the ACT, written as a NumPy user would: Phi and Lambda built from a, b
every step (the adaptive case), M = Phi P Phi^T + Xi R1 Xi^T with dense products, the gain and
P = M - L H M, a semi-definiteness test of P (eigvalsh), the state update, the free response over N2 steps with the
input held, the step response (scipy.signal.lfilter), C' = E0 A Delta + z^-d (K1 Delta + D)
(numpy.convolve) and F_j by long division for j = d + 1. numpy 2.4, scipy 1.17.
"""

import json
import sys
import timeit

import numpy as np
import scipy.signal as ss


def build(a, b, xi, d):
    n = len(b)
    big_n = n + d + 1
    phi = np.zeros((big_n, big_n))
    phi[0, 0] = 1.0
    phi[1 : n + 1, 0] = xi
    phi[2 : n + 1, 1:n] = np.eye(n - 1)
    phi[1 : n + 1, n] -= np.asarray(a)[::-1]
    phi[n + 1 :, n : big_n - 1] = np.eye(d)
    lam = np.zeros(big_n)
    lam[1 : n + 1] = np.asarray(b)[::-1]
    return phi, lam


class Kfp:
    def __init__(self, case):
        self.a = np.asarray(case["a"], float)
        self.b = np.asarray(case["b"], float)
        self.n = len(self.b)
        self.d = case["delay"]
        self.n2 = case["n2"]
        self.r1 = case["r1"]
        self.r2 = case["r2"]
        self.xi = np.zeros(self.n)
        self.xi[-1] = 1.0
        big_n = self.n + self.d + 1
        self.x = np.zeros(big_n)
        self.p = 3.0 * np.eye(big_n)

    def update(self, u, y):
        """The Kalman filter alone: model build, time and measurement update, PD test."""
        phi, lam = build(self.a, self.b, self.xi, self.d)
        xb = phi @ self.x + lam * u
        m = phi @ self.p @ phi.T
        m[0, 0] += self.r1
        s = m[-1, -1] + self.r2
        gain = m[:, -1] / s
        p = m - np.outer(gain, m[-1, :])
        # Positive semi-definite to within rounding (P is singular when the noise does not reach
        # every state, as with xi = e_n here: Cholesky would refuse it).
        eig = np.linalg.eigvalsh(p)
        if eig[0] < -1e-9 * eig[-1]:
            raise ValueError("P is not positive semi-definite")
        omega = y - xb[-1]
        self.x = xb + gain * omega
        self.p = p
        return phi, lam, gain, omega

    def step(self, u, y):
        """The whole kfp step."""
        phi, lam, gain, omega = self.update(u, y)
        n, d = self.n, self.d
        # Free response, input held.
        z = self.x.copy()
        y_free = np.empty(self.n2)
        for j in range(self.n2):
            z = phi @ z + lam * u
            y_free[j] = z[-1]
        # Step response of z^-(d+1) B/A.
        step = ss.lfilter(np.r_[np.zeros(d + 1), self.b], np.r_[1.0, self.a], np.ones(self.n2 + 1))[1:]
        # C' and F_{d+1}.
        a_delta = np.convolve(np.r_[1.0, self.a], [1.0, -1.0])
        e0 = np.r_[1.0, gain[n + d - 1 : n : -1]] if d >= 1 else np.array([1.0 - gain[n]])
        k1 = gain[n:0:-1]
        dd = np.r_[0.0, gain[0] * self.xi[::-1]]
        f0 = np.convolve(k1, [1.0, -1.0]) + dd
        c_prime = np.zeros(n + d + 2)
        ea = np.convolve(e0, a_delta)
        c_prime[: len(ea)] += ea
        c_prime[d : d + len(f0)] += f0
        rest = np.r_[c_prime, np.zeros(d + 2)]
        for k in range(d + 1):
            q = rest[k]
            rest[k : k + len(a_delta)] -= q * a_delta
        f = rest[d + 1 : d + 1 + len(c_prime) - 1]
        return y_free, step, omega, f, c_prime


def per_step(fn, number=500, repeat=15):
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def main():
    cases = json.loads(sys.argv[1])
    for case in cases:
        rng = np.random.default_rng(1)
        u = rng.choice([-1.0, 1.0], 4096)
        y = rng.normal(size=4096)
        for part in ("update", "step"):
            kfp = Kfp(case)
            k = [0]

            def one():
                i = k[0] & 4095
                k[0] += 1
                getattr(kfp, part)(u[i], y[i])

            print(f"{case['name']}\t{part}\t{per_step(one)!r}", flush=True)


if __name__ == "__main__":
    main()
