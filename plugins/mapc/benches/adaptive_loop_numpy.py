#!/usr/bin/env python3
"""The default job's adaptive loop rls -> kfp -> mapc in NumPy, timed: the comparison the
benchmark adaptive_loop.rs prints, which also checks this script's results against the ACTs'.

Usage: python3 adaptive_loop_numpy.py CONFIG DATA_FILE
CONFIG: configs/default.toml (the rls, kfp and mapc instances' params are read from it; every
other parameter is the ACT's default, written below). DATA_FILE: little-endian f64 triples
(sp, u, y) per sample, u the valve applied over the last period (what rls and kfp read, and
mapc's u_track). Prints "seconds <part> <seconds per sample>" for the parts rls, kfp, mapc and
loop (the three in a row), and "vector <name> <numbers>" for theta, kfp_gain, y_free and step
after the last sample and u at every sample.

The same three updates as the Rust ACTs (multicon_control::estimation, ::mkfp, ::multistep),
written as a NumPy user would (vector operations, dense matrices; Python loops where the
algorithm is a recursion), doing every computation the ACTs' steps do:

rls   the CARIMA regression on Delta/T-filtered data (T from t_filter: T x^f = Delta x for
      u and y, the filters at rest at the first sample), the regressor
      [-y^f(t-1..t-na), u^f(t-d..t-d-nb+1)], the estimator updating once every regressor entry
      comes from data (max(na + 1, d + nb) samples); the a-priori error, Cluett's normalisation
      (c = norm_c), Ydstie's forgetting lambda = max(lambda_min, 1 - e_n^2/(sigma (1 + x'Px)))
      raised to keep trace P <= trace_max (the constant-trace root), Bierman's UDU update
      (a Python loop over the columns), the checks of D, the trace (trace_fault) and theta.
      No dead-zone (the default job turns it off), so no outlier guard either.
kfp   the MKFP of order n = max(na, nb) and delay d: the model read every sample, the filter on
      deviations from the first sample's u, y (state 0, P = p0 I there), Phi and Lambda built
      dense every sample, M = Phi P Phi^T + R1 e0 e0^T, L = M H^T/(H M H^T + R2),
      P = M - L H M, the positive semi-definiteness test of P (eigvalsh; the ACT's is a
      Cholesky factorisation tolerating zero pivots), X = Xbar + L omega; the predictions
      Y(t+j|t), j = 1..max(N2, d + 1), input held (N2 matrix-vector products), y_free
      (j = N1..N2) and y_pred; the step response s_1..s_N2 (scipy.signal.lfilter); the
      innovations polynomial C' = E0 A Delta + z^-d (K1 Delta + D) and F_j for j = d + 1 by long
      division (the residual filter G_f output).
mapc  the multistep law of eq. 4.4.12: G[r][m] = s_{N1+r-m}, H = G^T Gamma_y G + Gamma_u, its
      Cholesky factor (the ACT's test that the moves are distinct), the gain row
      k = first row of H^-1 G^T Gamma_y, the plan dU = H^-1 G^T Gamma_y (w - y_free) and
      y_plan = y_free + G dU, w = sp (the setpoint filter off, as in the default job), and
      U(t) = clamp(U(t-1) + clamp(dU(t), -du_max, du_max), u_min, u_max) from U(t-1) = u_track.

numpy 2.4, scipy 1.17.
"""

import sys
import time
import tomllib

import numpy as np
import scipy.signal as ss

# The rls ACT's defaults for what the default job does not set (plugins/rls/src/lib.rs).
RLS_DEFAULTS = {
    "na": 1, "nb": 1, "delay": 0, "nc": 0, "a0": [], "b0": [], "p0": 10.0, "forgetting": 1,
    "sigma": 100.0, "lambda_min": 0.95, "trace_max": 1e4, "trace_fault": 1e10, "trace_reset": 0.0,
    "normalize": True, "norm_c": 1.0, "dead_zone_on": True, "udu": True, "t_filter": [1.0],
    "prefiltered": False, "estimate": True,
}
# kfp's (plugins/kfp/src/lib.rs).
KFP_DEFAULTS = {
    "na": 1, "nb": 1, "delay": 0, "nc": 0, "r1": 0.001, "r2": 1.0, "p0": 3.0, "adaptive": True,
    "n1": 1, "n2": 10, "gf_horizon": 0, "feedforward": False,
}
# mapc's (plugins/multistep/src/lib.rs, plugins/mapc/src/lib.rs).
MAPC_DEFAULTS = {
    "n1": 1, "n2": 10, "nu": 1, "gamma_y": [1.0], "gamma_u": [0.0], "sp_filter": False,
    "u_min": -np.inf, "u_max": np.inf, "du_max": np.inf, "track": False, "sp_track": False,
}


def settings(defaults, given, what):
    unknown = set(given) - set(defaults)
    if unknown:
        raise SystemExit(f"{what}: this script does not implement the parameters {sorted(unknown)}")
    return {**defaults, **given}


def lambda_for_trace(trace, s, q, target):
    b = trace - target * s
    c = max(s * trace - q, 0.0)
    root = np.sqrt(b * b + 4.0 * target * c)
    return (b + root) / (2.0 * target) if b >= 0.0 else 2.0 * c / (root - b)


class Rls:
    def __init__(self, p):
        # What this script implements of the estimator's options.
        assert p["udu"] and p["forgetting"] == 1 and p["normalize"] and p["nc"] == 0
        assert not p["dead_zone_on"] and not p["prefiltered"] and p["estimate"] and p["trace_reset"] == 0
        self.na, self.nb, self.d = p["na"], p["nb"], p["delay"]
        self.sigma, self.lambda_min = p["sigma"], p["lambda_min"]
        self.trace_max, self.trace_fault, self.c = p["trace_max"], p["trace_fault"], p["norm_c"]
        self.t = np.asarray(p["t_filter"], float)
        a0 = p["a0"] or [0.0] * self.na
        b0 = p["b0"] or [0.0] * self.nb
        self.theta = np.array(a0 + b0, float)
        n = len(self.theta)
        self.U = np.eye(n)
        self.D = np.full(n, float(p["p0"]))
        self.trace = n * p["p0"]
        nt = len(self.t) - 1
        self.yhist = np.zeros(max(self.na, nt))
        self.uhist = np.zeros(max(self.d + self.nb, nt))
        self.last = None
        self.since = 0
        self.warm_up = max(self.na + 1, self.d + self.nb)
        self.error = 0.0

    def filtered(self, x, last, hist):
        """T x^f = Delta x: this sample's filtered value from the raw one and the history."""
        return (x - last - self.t[1:] @ hist[: len(self.t) - 1]) / self.t[0]

    def step(self, u, y):
        if self.last is None:
            self.last = (u, y)
        else:
            self.since += 1
        u_last, y_last = self.last
        uf = self.filtered(u, u_last, self.uhist)
        self.uhist = np.roll(self.uhist, 1)
        self.uhist[0] = uf
        yf = self.filtered(y, y_last, self.yhist)
        phi = np.concatenate((-self.yhist[: self.na], self.uhist[self.d : self.d + self.nb]))
        self.error = yf - self.theta @ phi
        if not (np.isfinite(self.error) and np.all(np.isfinite(phi))):
            raise ValueError("data fault")
        if self.since >= self.warm_up:
            self.update(phi)
        self.last = (u, y)
        self.yhist = np.roll(self.yhist, 1)
        self.yhist[0] = yf

    def update(self, phi):
        nrm = max(np.max(np.abs(phi)), self.c)
        x, en = phi / nrm, self.error / nrm
        f = self.U.T @ x
        g = self.D * f
        s = float(f @ g)
        lam = min(max(1.0 - en * en / (self.sigma * (1.0 + s)), self.lambda_min), 1.0)
        if lam < 1.0:
            pphi = self.U @ g
            lam = max(lam, min(lambda_for_trace(self.trace, s, float(pphi @ pphi), self.trace_max), 1.0))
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
        self.D /= lam
        theta = self.theta + k / alpha * en
        self.trace = float(np.sum(self.D * np.sum(self.U * self.U, axis=0)))
        if not (np.all(self.D > 0.0) and np.all(np.isfinite(self.D)) and np.isfinite(self.trace)):
            raise ValueError("covariance fault")
        if self.trace > self.trace_fault or not np.all(np.isfinite(theta)):
            raise ValueError("trace or estimate fault")
        self.theta = theta

    def a(self):
        return self.theta[: self.na]

    def b(self):
        return self.theta[self.na : self.na + self.nb]


class Kfp:
    def __init__(self, p):
        assert p["adaptive"] and p["nc"] == 0 and not p["feedforward"] and "xi" not in p
        self.na, self.nb, self.d = p["na"], p["nb"], p["delay"]
        self.n = max(self.na, self.nb, 1)
        self.n1, self.n2 = p["n1"], p["n2"]
        self.r1, self.r2, self.p0 = p["r1"], p["r2"], p["p0"]
        self.gf_horizon = p["gf_horizon"] or self.d + 1
        self.xi = np.zeros(self.n)
        self.xi[-1] = 1.0
        self.a = np.zeros(self.n)
        self.b = np.zeros(self.n)
        self.big_n = self.n + self.d + 1
        self.x = np.zeros(self.big_n)
        self.p = np.eye(self.big_n)
        self.origin = None

    def build(self):
        n, d, big_n = self.n, self.d, self.big_n
        phi = np.zeros((big_n, big_n))
        phi[0, 0] = 1.0
        phi[1 : n + 1, 0] = self.xi
        phi[2 : n + 1, 1:n] = np.eye(n - 1)
        phi[1 : n + 1, n] -= self.a[::-1]
        phi[n + 1 :, n : big_n - 1] = np.eye(d)
        lam = np.zeros(big_n)
        lam[1 : n + 1] = self.b[::-1]
        return phi, lam

    def step(self, u, y, a, b, estimator_fault):
        if not estimator_fault:
            self.a[:] = 0.0
            self.a[: self.na] = a
            self.b[:] = 0.0
            self.b[: self.nb] = b
        if self.origin is None:
            self.origin = (u, y)
            self.x[:] = 0.0
            self.p = self.p0 * np.eye(self.big_n)
        u0, y0 = self.origin
        u, y = u - u0, y - y0
        # The time-varying Kalman filter.
        phi, lam = self.build()
        xb = phi @ self.x + lam * u
        m = phi @ self.p @ phi.T
        m[0, 0] += self.r1
        s = m[-1, -1] + self.r2
        if not (s > 0.0 and np.isfinite(s)):
            raise ValueError("innovation variance")
        gain = m[-1, :] / s
        p = m - np.outer(gain, m[-1, :])
        eig = np.linalg.eigvalsh(p)
        if not eig[0] >= -1e-9 * eig[-1]:
            raise ValueError("P is not positive semi-definite")
        omega = y - xb[-1]
        x = xb + gain * omega
        if not np.all(np.isfinite(x)):
            raise ValueError("state not finite")
        self.x, self.p, self.gain, self.innovation = x, p, gain, omega
        # Predictions with the input held: y_free and y_pred.
        horizon = max(self.n2, self.d + 1)
        z = x.copy()
        pred = np.empty(horizon)
        for j in range(horizon):
            z = phi @ z + lam * u
            pred[j] = z[-1]
        pred += y0
        self.y_free = pred[self.n1 - 1 : self.n2]
        self.y_pred = pred[self.d]
        # Step response s_1..s_N2 of z^-(d+1) B/A.
        self.step_response = ss.lfilter(
            np.r_[np.zeros(self.d + 1), self.b], np.r_[1.0, self.a], np.ones(self.n2 + 1)
        )[1:]
        # C' and F_j (the residual filter G_f = F_j/C').
        n, d = self.n, self.d
        a_delta = np.convolve(np.r_[1.0, self.a], [1.0, -1.0])
        e0 = np.r_[1.0, gain[n + d - 1 : n : -1]] if d >= 1 else np.array([1.0 - gain[n]])
        k1 = gain[n:0:-1]
        dd = np.r_[0.0, gain[0] * self.xi[::-1]]
        f0 = np.convolve(k1, [1.0, -1.0]) + dd
        c_prime = np.zeros(n + d + 2)
        ea = np.convolve(e0, a_delta)
        c_prime[: len(ea)] += ea
        c_prime[d : d + len(f0)] += f0
        j = self.gf_horizon
        rest = np.r_[c_prime, np.zeros(j + len(a_delta))]
        for k in range(j):
            rest[k : k + len(a_delta)] -= rest[k] * a_delta
        self.c_prime = c_prime[: self.big_n if d >= 1 else self.big_n + 1]
        self.f = rest[j : j + len(c_prime) - 1]


class Mapc:
    def __init__(self, p):
        assert not p["sp_filter"] and not p["sp_track"] and p["track"]
        self.n1, self.n2, self.nu = p["n1"], p["n2"], p["nu"]
        self.ny = self.n2 - self.n1 + 1
        gy, gu = np.asarray(p["gamma_y"], float), np.asarray(p["gamma_u"], float)
        self.gamma_y = np.full(self.ny, gy[0]) if len(gy) == 1 else gy
        self.gamma_u = np.full(self.nu, gu[0]) if len(gu) == 1 else gu
        self.u_min, self.u_max, self.du_max = p["u_min"], p["u_max"], p["du_max"]
        # G's entries: s_{j-m}, j = N1 + r (s_0 = 0 and below).
        self.index = (self.n1 + np.arange(self.ny))[:, None] - np.arange(self.nu)[None, :]

    def step(self, sp, y_free, step, u_track):
        if not (np.isfinite(sp) and np.isfinite(u_track) and np.all(np.isfinite(y_free))):
            raise ValueError("input not finite")
        if not np.all(np.isfinite(step[: self.n2])):
            raise ValueError("step response not finite")
        s = np.r_[0.0, step[: self.n2]]
        g = np.where(self.index > 0, s[np.maximum(self.index, 0)], 0.0)
        if not np.any(g[:, 0]):
            raise ValueError("the input reaches no output of the horizon")
        gty = g.T * self.gamma_y
        h = gty @ g + np.diag(self.gamma_u)
        np.linalg.cholesky(h)  # raises when the moves are not distinct
        k = np.linalg.solve(h, gty)
        self.w = np.full(self.ny, sp)
        self.gain = k[0]
        self.moves = k @ (self.w - y_free)
        self.y_plan = y_free + g @ self.moves
        u = min(max(u_track + min(max(self.moves[0], -self.du_max), self.du_max), self.u_min), self.u_max)
        self.du = u - u_track
        return u


def load(config_path):
    with open(config_path, "rb") as f:
        config = tomllib.load(f)
    params = {i["name"]: i.get("params", {}) for i in config["instance"]}
    return (
        settings(RLS_DEFAULTS, params["rls"], "rls"),
        settings(KFP_DEFAULTS, params["kfp"], "kfp"),
        settings(MAPC_DEFAULTS, params["mapc"], "mapc"),
    )


def run(record, p, clock=None):
    """One pass over the record on fresh instances; with `clock` (a dict), time each part."""
    rls, kfp, mapc = Rls(p[0]), Kfp(p[1]), Mapc(p[2])
    us = np.empty(len(record))
    for i, (sp, u, y) in enumerate(record):
        if clock is None:
            rls.step(u, y)
            kfp.step(u, y, rls.a(), rls.b(), False)
            us[i] = mapc.step(sp, kfp.y_free, kfp.step_response, u)
        else:
            t0 = time.perf_counter_ns()
            rls.step(u, y)
            t1 = time.perf_counter_ns()
            kfp.step(u, y, rls.a(), rls.b(), False)
            t2 = time.perf_counter_ns()
            us[i] = mapc.step(sp, kfp.y_free, kfp.step_response, u)
            t3 = time.perf_counter_ns()
            for part, ns in (("rls", t1 - t0), ("kfp", t2 - t1), ("mapc", t3 - t2)):
                clock[part] = clock.get(part, 0) + ns
    return rls, kfp, mapc, us


def main():
    config_path, data_path = sys.argv[1], sys.argv[2]
    p = load(config_path)
    data = np.fromfile(data_path, dtype="<f8").reshape(-1, 3)
    record = [(float(sp), float(u), float(y)) for sp, u, y in data]
    n = len(record)
    passes = 5
    best = np.inf
    for _ in range(passes):
        start = time.perf_counter_ns()
        rls, kfp, mapc, us = run(record, p)
        best = min(best, time.perf_counter_ns() - start)
    parts = {}
    for _ in range(passes):
        clock = {}
        run(record, p, clock)
        for part, ns in clock.items():
            parts[part] = min(parts.get(part, np.inf), ns)
    for part in ("rls", "kfp", "mapc"):
        print(f"seconds {part} {parts[part] * 1e-9 / n!r}")
    print(f"seconds loop {best * 1e-9 / n!r}")
    for name, v in (
        ("theta", rls.theta),
        ("kfp_gain", kfp.gain),
        ("y_free", kfp.y_free),
        ("step", kfp.step_response),
        ("u", us),
    ):
        print("vector " + name + " " + " ".join(repr(float(x)) for x in v))


if __name__ == "__main__":
    main()
