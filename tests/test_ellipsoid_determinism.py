"""A verdict and its bounds must not depend on what the process certified before."""
from gainsynth.families.ellipsoid import EllipsoidFamily
from gainsynth.gains import DisturbanceBound, Gains


def test_bounds_do_not_depend_on_call_order():
    fam = EllipsoidFamily()
    d = DisturbanceBound()
    sets = [(30, 0, 0.5, 0.001), (5, 1, 1, 0.1), (30, 1, 0.5, 0.001), (10, 2, 5, 0), (30, 2, 3, 0.001)]

    def bounds(k):
        c = fam.certify(Gains(*k), d).certificate
        return c.Z_norm, c.S_norm
    first = {k: bounds(k) for k in sets}
    again = {k: bounds(k) for k in reversed(sets)}
    assert first == again


def test_paper_case_gets_the_lemma1_exponential_estimate():
    """With k2, k4 > 0 the 3-state form (alpha2 > 0) is preferred: Lemma 1 constants exist."""
    from gainsynth.lemma1 import lemma1_envelope
    r = EllipsoidFamily().certify(Gains(30, 1, 0.5, 0.001), DisturbanceBound())
    lem = r.evidence["lemma1"]
    assert r.evidence["form"] == "3-state" and lem["available"]
    assert lem["gamma"] == lem["beta"] == r.evidence["alpha2"] > 0
    assert 0 < lem["lam_min_P"] <= lem["lam_max_P"]
    # (59) from V0 = 4 decays towards beta/gamma = 1
    assert lemma1_envelope(1e6, 4.0, lem["gamma"], lem["beta"]) < 4.0
