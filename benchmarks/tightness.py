"""Tightness: certified bound / worst simulated steady value, for ||S|| and ||Z||.

    python benchmarks/tightness.py

Adversaries (own simple Euler simulation, norm-L disturbances): square waves of several
periods along a fixed axis, xi = -L Z/||Z||, xi = L S/||S||, and the paper's sinusoid.
"""
import sys
import numpy as np

from gainsynth.closed_loop import rhs
from gainsynth.families.ellipsoid import EllipsoidFamily
from gainsynth.gains import Disturbance, Gains, PAPER_L

GAINS = [(30, 1, 0.5, 0.001), (10, 1, 0.5, 0.01), (30, 2, 2, 0.01), (5, 1, 1, 0.1)]


def simulate(g, L, policy, T, dt):
    S, Z = np.array([1e-4, 0, 0]), np.array([0.0, 0, 0])
    e = np.ones(3) / np.sqrt(3)
    Smax = Zmax = 0.0
    n = int(T / dt)
    for i in range(n):
        t = i * dt
        xi = policy(t, S, Z, e) * L
        dS, dZ = rhs(S, Z, xi, g)
        S, Z = S + dt * dS, Z + dt * dZ
        if i > n // 2:
            Smax, Zmax = max(Smax, np.linalg.norm(S)), max(Zmax, np.linalg.norm(Z))
    return Smax, Zmax


def policies(k3):
    out = {}
    for per in (0.5, 2.0, 8.0):
        out[f"square T={per}"] = (lambda per: lambda t, S, Z, e: e * (1 if (t % per) < per / 2 else -1))(per)
    out["-Z/|Z|"] = lambda t, S, Z, e: -Z / np.linalg.norm(Z) if np.linalg.norm(Z) > 0 else e
    out["S/|S|"] = lambda t, S, Z, e: S / np.linalg.norm(S) if np.linalg.norm(S) > 0 else e
    out["sinusoid"] = lambda t, S, Z, e: np.sin(3.5 * t) * e
    return out


def main(T=24.0, dt=2e-5):
    L = PAPER_L
    fam = EllipsoidFamily()
    print(f"{'gains':>24} {'S_cert':>10} {'S_sim':>10} {'ratio':>6} {'Z_cert':>8} {'Z_sim':>8} {'ratio':>6}")
    for ks in GAINS:
        g = Gains(*ks)
        r = fam.certify(g, Disturbance())
        c = r.certificate
        Ss = Zs = 0.0
        for name, p in policies(g.k3).items():
            s, z = simulate(g, L, p, T, dt)
            Ss, Zs = max(Ss, s), max(Zs, z)
        print(f"{str(ks):>24} {c.S_norm:10.4g} {Ss:10.4g} {c.S_norm / Ss:6.3f} {c.Z_norm:8.4f} "
              f"{Zs:8.4f} {c.Z_norm / Zs:6.3f}   ({c.S_bound_kind})")


if __name__ == "__main__":
    main(*(float(a) for a in sys.argv[1:3]))
