"""The section bound on ||S||: checked against the exact section of {V <= 1} at each s."""
import math

import numpy as np
import pytest

from gainsynth.families.ellipsoid import EllipsoidFamily
from gainsynth.families.ellipsoid.bounds import section_cascade
from gainsynth.families.ellipsoid.forms.registry import FORMS
from gainsynth.gains import DisturbanceBound, Gains


def _a_max(P, s):
    """Largest a with zeta_r' P zeta_r <= 1 at zeta_r = (s, s^2, a) (closed form), or None."""
    x, y = s, s * s
    c = P[0, 2] * x + P[1, 2] * y
    q = P[0, 0] * x * x + 2 * P[0, 1] * x * y + P[1, 1] * y * y
    D = c * c - P[2, 2] * (q - 1)
    if D < 0:
        return None
    return (-c + math.sqrt(D)) / P[2, 2]


@pytest.fixture(scope="module", params=[((8.536, 0.02841, 10.16, 0.05384), 1.648),
                                        ((4.149, 0.04014, 0.5348, 0.3658), 1.111),
                                        ((1.229, 0, 6.836, 0.1044), 2.415)])
def cert(request):
    k, L = request.param
    r = EllipsoidFamily().certify(Gains(*k), DisturbanceBound(L=L, L_dot=None))
    assert r.certified
    return k, L, r.certificate


def test_section_bound_is_used_and_beats_the_plain_cascade(cert):
    k, L, c = cert
    b = FORMS[c.form].bounds(c.exact)
    assert b.extra["S_section"] < b.extra["S_cascade_plain"]
    assert c.S_norm == pytest.approx(min(b.S_direct, b.extra["S_section"], b.extra["S_energy"]))


def test_above_the_section_bound_r_decreases_on_the_whole_section(cert):
    """Independent check: at every s above s* (fine grid, exact section), -k1 s - k2 s^2 + a_max + L < 0."""
    k, L, c = cert
    b = FORMS[c.form].bounds(c.exact)
    P = c.P
    s_star = math.sqrt(b.extra["S_section"])
    s_hi = math.sqrt(min(b.S_direct, b.extra["S_cascade_plain"]))
    for s in np.linspace(s_star, s_hi, 4000):
        a = _a_max(P, s)
        if a is not None:
            assert -k[0] * s - k[1] * s * s + a + L < 0


def test_section_bound_is_not_far_below_the_true_section_root(cert):
    """The cells do not give away much: the exact h(s) is >= 0 somewhere just below s*."""
    k, L, c = cert
    b = FORMS[c.form].bounds(c.exact)
    s_star = math.sqrt(b.extra["S_section"])
    below = [s for s in np.linspace(0, s_star, 2000)
             if (a := _a_max(c.P, s)) is not None and -k[0] * s - k[1] * s * s + a + L >= 0]
    assert below and max(below) > 0.9 * s_star


def test_section_refuses_a_useless_P():
    # P = identity-like with a huge a extent: every cell fails, the bound is the top of the range
    P = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1e-4]]
    assert section_cascade(P, 1.0, 0.0, 1.0, 0.5) == pytest.approx(0.25, rel=1e-6)
