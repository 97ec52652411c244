"""A verdict and its bounds must not depend on what the process certified before."""
from gainsynth.families.ellipsoid import EllipsoidFamily
from gainsynth.gains import Disturbance, Gains


def test_bounds_do_not_depend_on_call_order():
    fam = EllipsoidFamily()
    d = Disturbance()
    sets = [(30, 0, 0.5, 0.001), (5, 1, 1, 0.1), (30, 1, 0.5, 0.001)]
    first = {k: fam.certify(Gains(*k), d).certificate.Z_norm for k in sets}
    again = {k: fam.certify(Gains(*k), d).certificate.Z_norm for k in reversed(sets)}
    assert first == again
