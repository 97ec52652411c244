"""The finite-time T bound against simulation (independent computation)."""
import numpy as np

from gainsynth.pipeline import run_methods
from gainsynth.gains import DisturbanceBound, Gains
from gainsynth.simulation import disturbances as dist
from gainsynth.simulation.sliding import simulate


def test_S_reaches_zero_before_the_certified_T_bound():
    g = Gains(3, 1, 2, 0.5)
    d = DisturbanceBound(L=0.3, L_dot=1.0)
    S0, Z0 = np.array([0.5, 0, 0]), np.array([0, 0.3, 0])
    r = run_methods(g, d, methods="finite-time", options={"finite-time": {"x0": (*S0, *Z0)}}).results["finite-time"]
    assert r.certified
    T = r.evidence["T_bound"]
    specs = [dist.rate_limited(dist.make("square", d.L, period=p), d.L_dot) for p in (0.5, 2.0, 7.0)]
    specs += [dist.rate_limited(dist.make("paper", d.L), d.L_dot), dist.make("constant", d.L)]
    res = simulate(g, specs, S0[None], Z0[None], t_final=1.5 * T, dt=2e-4, record_every=5)
    tr = res.trajectory
    nS = np.linalg.norm(tr["S"], axis=-1)            # (runs, K)
    for i in range(nS.shape[0]):
        moving = np.flatnonzero(nS[i] > 1e-9)
        t_settle = tr["t"][moving[-1]] if len(moving) else 0.0
        assert t_settle <= T, f"run {i} ({specs[res.dist_index[i]].name}) settles at {t_settle} > {T}"
    # and it does settle (the bound is not vacuous here)
    assert np.all(nS[:, -1] <= 1e-9)
