"""A steady window opened before the transient can end is no evidence (quick mode caps it at 12 s).

Without P the cross-check attacks "ultimately ||Z|| <= bound" in a window t >= t_steady.  With
k3 = 0.05 the Z channel needs about (||Z0|| + 2L)/k3 ~ 100 s to settle from the library's states,
so a value above the bound at t = 12 s is a transient; the confirmation re-runs the candidate over
the uncapped transient estimate, where it falls well below the bound.
"""
from gainsynth.gains import Gains
from gainsynth.simulation.claims import CertifiedBounds
from gainsynth.simulation.crosscheck import cross_check


def test_transient_above_the_bound_is_not_a_violation():
    r = cross_check(Gains(10, 1, 0.05, 0.0), CertifiedBounds(L=1.0, Z_norm=1.3), quick=True)
    assert not r.violations
    late = [u for u in r.unconfirmed if u.startswith("Z_norm") and "still in its transient" in u]
    assert late                                   # the candidates existed, and were re-run late


def test_a_real_excess_is_still_confirmed_late():
    # 0.8 L cannot hold ultimately: xi = -L e holds Z at L forever
    r = cross_check(Gains(10, 1, 0.05, 0.0), CertifiedBounds(L=1.0, Z_norm=0.8), quick=True)
    assert any(v.startswith("Z_norm") and "for t >= " in v.split("confirmed")[1] for v in r.violations)
