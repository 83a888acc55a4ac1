#!/usr/bin/env python3
"""Reference values for the relay auto-tuner (plugins/autotune, tests/tests/e2e/autotune.rs).

Run from this directory:  python3 autotune_reference.py   (needs numpy and scipy)
It writes autotune_reference.rs, plain Rust constants the e2e test `include!`s.

Everything here is computed by a route of its own, not by multicon-control:
  * the sampled loop's frequency response G(e^{jwT}) = sum_k g_k e^{-jwkT}, g_k the pulse
    response of the zero-order-hold-sampled FOPDT, s(kT) - s((k-1)T) with the continuous step
    response s(t) = K (1 - e^{-(t - theta)/tau}) for t > theta (no z-transform, no state space);
  * the exact crossover: the first w where Im G = 0 with Re G < 0 (Brent), Ku = 1/|G|, Pu = 2pi/w;
  * the describing-function prediction of a relay of amplitude d with hysteresis eps: the limit
    cycle sits where G = -1/N(a) = -(pi/4d)(sqrt(a^2 - eps^2) + j eps), i.e. Im G = -pi eps/(4d)
    (Brent again), Ku_df = 1/|Re G| = 4d/(pi sqrt(a^2 - eps^2)), Pu_df = 2pi/w;
  * the relay experiment itself, simulated in continuous time exactly (the plant's first-order
    state integrated in closed form over each interval where its delayed input is constant,
    sampled every T), with the ACT's rules (quiet samples at u0, the first push up, switch down
    above y0 + eps, up below y0 - eps), then the period and the fundamental over the last
    cycles of a long run: what the ACT must find when noise-free;
  * the tolerance of the relay's estimate against the exact crossover, derived in docs/autotune.md:
    the limit cycle's phase lies within half a sample (w T / 2) plus the harmonics' shift of the
    switching instants (asin(r), r the harmonics' amplitude at the switch over the fundamental's
    slope) plus, with noise, 3 sigma / a, of -pi + asin(eps/a); over that window of frequencies
    the relay reports Ku = 1/(kappa |G(w)| sqrt(1 - eps^2/a^2)), kappa = (pi/N)/sin(pi/N) the
    sampled square wave's fundamental over 4d/pi (N samples a period), and Pu = 2pi/w. The bound
    is the largest relative distance from the exact (Ku, Pu) over that window (and over the range
    of eps that a noise estimate gives, 3 sigma x [0.6, 1.4]).
"""

import numpy as np
from scipy.optimize import brentq

OUT = "autotune_reference.rs"


def pulse_response(k, tau, theta, ts):
    """g_j = s(jT) - s((j-1)T), j = 0..n-1, until the tail is below 1e-18 of K."""
    n = int((theta + 45 * tau) / ts) + 3
    t = np.arange(n) * ts
    s = np.where(t > theta, k * (1 - np.exp(-(t - theta) / tau)), 0.0)
    g = np.diff(np.concatenate([[0.0], s]))
    return g


def freq(g, w, ts):
    j = np.arange(len(g))
    return np.sum(g * np.exp(-1j * w * ts * j))


def first_root(f, w_max, n=20000):
    ws = np.linspace(w_max * 1e-5, w_max, n)
    vals = [f(w) for w in ws]
    for a, b, fa, fb in zip(ws, ws[1:], vals, vals[1:]):
        if fa == 0:
            return a
        if fa * fb < 0:
            return brentq(f, a, b, xtol=1e-15, rtol=1e-14)
    raise ValueError("no root")


def crossover(g, ts):
    # Im G < 0 from w = 0 up to the first -180 degrees, where it turns positive.
    w = first_root(lambda w: freq(g, w, ts).imag, np.pi / ts)
    G = freq(g, w, ts)
    assert G.real < 0
    return 1 / abs(G), 2 * np.pi / w, w


def root_below(f, w_top, n=20000):
    """The first sign change of f going down from w_top."""
    ws = np.linspace(w_top, w_top * 1e-4, n)
    vals = [f(w) for w in ws]
    for a, b, fa, fb in zip(ws, ws[1:], vals, vals[1:]):
        if fa * fb <= 0:
            return brentq(f, b, a, xtol=1e-15, rtol=1e-14)
    raise ValueError("no root")


def df_prediction(g, ts, d, eps, w180):
    if eps == 0:
        ku, pu, w = crossover(g, ts)
        return ku, pu, 4 * d / (np.pi * ku), w
    # Im G rises through -pi eps/(4d) just below the crossover.
    target = -np.pi * eps / (4 * d)
    w = root_below(lambda w: freq(g, w, ts).imag - target, w180)
    G = freq(g, w, ts)
    a = np.hypot(4 * d * abs(G.real) / np.pi, eps)
    return 1 / abs(G.real), 2 * np.pi / w, a, w


def simulate_relay(k, tau, theta, ts, d, eps, quiet=10, periods=60):
    """The relay loop in continuous time: exact first-order response to the delayed input."""
    x = 0.0  # deviation of the plant's state (y - y0) at the current time
    u_log = []  # (time the value starts being applied, deviation u - u0)
    y = []
    ups = []
    downs = []
    high = True
    t = 0.0
    k_samples = 0
    while len(ups) < periods + 2 and k_samples < 200000:
        # Measurement at t_k, then the relay's decision for [t_k, t_k+1).
        yk = x
        y.append(yk)
        if k_samples < quiet - 1:
            u = 0.0
        else:
            if k_samples >= quiet:
                if high and yk > eps:
                    high = False
                    downs.append(k_samples)
                elif not high and yk < -eps:
                    high = True
                    ups.append(k_samples)
            u = d if high else -d
        u_log.append((t, u))
        # Advance to t + T: the delayed input u(s - theta) is piecewise constant.
        t_next = t + ts
        changes = sorted({t, t_next} | {ts0 + theta for ts0, _ in u_log if t < ts0 + theta < t_next})
        for a, b in zip(changes, changes[1:]):
            mid = 0.5 * (a + b) - theta
            ud = 0.0
            for ts0, uv in u_log:
                if ts0 <= mid:
                    ud = uv
            x = k * ud + (x - k * ud) * np.exp(-(b - a) / tau)
        t = t_next
        k_samples += 1
    return np.array(y), ups, downs


def measured(y, ups, d, eps, cycles=4):
    window = y[ups[-1 - cycles]:ups[-1]]
    n = len(window)
    kk = np.arange(n)
    c = 2 / n * np.sum((window - window.mean()) * np.exp(-2j * np.pi * cycles * kk / n))
    a = abs(c)
    return 4 * d / (np.pi * np.sqrt(a * a - eps * eps)), n / cycles, a


def tolerance(g, ts, d, eps_range, sigma, ku0, pu0):
    """The largest relative distance of the relay's (Ku, Pu) from the exact crossover."""
    worst_k, worst_p = 0.0, 0.0
    for eps in eps_range:
        ku_df, pu_df, a, w_c = df_prediction(g, ts, d, eps, 2 * np.pi / pu0)
        n_samples = pu_df / ts
        G = freq(g, w_c, ts)
        # The harmonics at the switching instant, over the fundamental's slope there.
        A = lambda m: 2 * d / ((n_samples / 2) * abs(np.sin(m * np.pi / n_samples)))
        harm = sum(abs(freq(g, m * w_c, ts)) * A(m) for m in range(3, int(n_samples / 2), 2))
        a1 = abs(G) * A(1)
        r = min(harm / (a1 * np.sqrt(max(1 - (eps / a1) ** 2, 1e-12))), 0.99)
        budget = w_c * ts / 2 + np.arcsin(r) + 3 * sigma / a1
        centre = -np.pi + np.arcsin(eps / a1)
        # Frequencies whose phase is within the budget of the centre.
        phase = lambda w: np.angle(freq(g, w, ts) * np.exp(1j * np.pi)) - np.pi
        nyquist = np.pi / ts * (1 - 1e-9)
        lo = first_root(lambda w: phase(w) - (centre + budget), nyquist)
        try:
            hi = first_root(lambda w: phase(w) - (centre - budget), nyquist)
        except ValueError:
            hi = nyquist
        for w in np.linspace(lo, hi, 200):
            n = 2 * np.pi / (w * ts)
            kappa = (np.pi / n) / np.sin(np.pi / n)
            Gw = abs(freq(g, w, ts))
            a = Gw * 4 * d * kappa / np.pi
            ku = 1 / (kappa * Gw * np.sqrt(max(1 - (eps / a) ** 2, 1e-12)))
            worst_k = max(worst_k, abs(ku / ku0 - 1))
            worst_p = max(worst_p, abs(2 * np.pi / w / pu0 - 1))
    return worst_k, worst_p


CASES = [
    # name, K, tau, theta, T, d, eps (None: 3 sigma from the noise), sigma
    ("ctf_fopdt", 2.0, 20.0, 7.5, 1.0, 1.0, 0.0, 0.0),
    ("ctf_fopdt_hysteresis", 2.0, 20.0, 7.5, 1.0, 1.0, 0.05, 0.0),
    ("csth_tc1", 0.76, 70.0, 8.0, 8.0, 5.0, None, 0.02),
    ("csth_tc2", 0.76, 70.0, 46.0, 8.0, 5.0, None, 0.02),
    ("csth_tc3", 0.75, 70.0, 78.0, 8.0, 5.0, None, 0.02),
]

rows = []
for name, k, tau, theta, ts, d, eps, sigma in CASES:
    g = pulse_response(k, tau, theta, ts)
    ku0, pu0, w180 = crossover(g, ts)
    eps_nominal = 3 * sigma if eps is None else eps
    ku_df, pu_df, a_df, _ = df_prediction(g, ts, d, eps_nominal, w180)
    y, ups, _ = simulate_relay(k, tau, theta, ts, d, eps_nominal)
    ku_sim, p_sim, a_sim = measured(y, ups, d, eps_nominal)
    eps_range = [eps_nominal] if eps is not None else list(np.linspace(0.6, 1.4, 5) * eps_nominal)
    tol_k, tol_p = tolerance(g, ts, d, eps_range, sigma, ku0, pu0)
    print(f"{name}: exact Ku {ku0:.5f} Pu {pu0:.4f}; DF Ku {ku_df:.5f} Pu {pu_df:.4f} a {a_df:.5f}; "
          f"sim Ku {ku_sim:.5f} Pu {p_sim * ts:.4f} a {a_sim:.5f}; tolerance Ku {tol_k:.4f} Pu {tol_p:.4f}")
    rows.append((name, k, tau, theta, ts, d, eps_nominal, sigma, ku0, pu0, ku_df, pu_df, a_df, ku_sim, p_sim * ts,
                 a_sim, tol_k, tol_p))

with open(OUT, "w") as f:
    f.write("// @generated by autotune_reference.py -- do not edit by hand.\n\n")
    f.write("""/// One relay case: the plant, the relay, and what the model predicts.
pub struct RelayCase {
    pub name: &'static str,
    /// FOPDT K e^{-theta s}/(tau s + 1), sampled every ts.
    pub gain: f64,
    pub tau: f64,
    pub theta: f64,
    pub ts: f64,
    /// Relay amplitude d and hysteresis eps (3 sigma of the noise for the noisy cases).
    pub d: f64,
    pub eps: f64,
    pub sigma: f64,
    /// The exact crossover of the sampled loop.
    pub ku_exact: f64,
    pub pu_exact: f64,
    /// The describing-function prediction.
    pub ku_df: f64,
    pub pu_df: f64,
    pub a_df: f64,
    /// The relay experiment simulated (noise-free): the limit cycle's Ku, Pu and fundamental.
    pub ku_sim: f64,
    pub pu_sim: f64,
    pub a_sim: f64,
    /// Derived bounds on |Ku/Ku_exact - 1| and |Pu/Pu_exact - 1| (docs/autotune.md).
    pub tol_ku: f64,
    pub tol_pu: f64,
}

pub const RELAY_CASES: &[RelayCase] = &[
""")
    for r in rows:
        fields = ["gain", "tau", "theta", "ts", "d", "eps", "sigma", "ku_exact", "pu_exact", "ku_df", "pu_df", "a_df",
                  "ku_sim", "pu_sim", "a_sim", "tol_ku", "tol_pu"]
        body = ", ".join(f"{n}: {repr(float(v))}" for n, v in zip(fields, r[1:]))
        f.write(f"    RelayCase {{ name: \"{r[0]}\", {body} }},\n")
    f.write("];\n")
print("wrote", OUT)
