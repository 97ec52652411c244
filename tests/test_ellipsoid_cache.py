"""The on-disk cache of compiled conic data is used only when it reproduces the model."""
import numpy as np

from gainsynth.families.ellipsoid import sdp as C
from gainsynth.families.ellipsoid import S0
from gainsynth.families.ellipsoid.sdp import form_for


def _sdp():
    return C.ConicEllipsoidSDP((S0, S0 * S0, 1), form_for("3-state", False, False), 2)


def test_cache_round_trip_and_corruption_is_recompiled(tmp_path, monkeypatch):
    monkeypatch.setenv("GAINSYNTH_CACHE_DIR", str(tmp_path))
    fresh = _sdp()
    files = list(tmp_path.glob("conic-*.npz"))
    assert len(files) == 1
    loaded = _sdp()                                   # from the file
    for n in C.BLOCKS:
        np.testing.assert_array_equal(loaded.G0[n], fresh.G0[n])
    # corrupt the file: same keys, wrong numbers -> detected, recompiled, file rewritten
    with np.load(files[0]) as z:
        bad = {k: z[k] + 1.0 for k in z.files}
    np.savez(files[0], **bad)
    again = _sdp()
    for n in C.BLOCKS:
        np.testing.assert_array_equal(again.G0[n], fresh.G0[n])
    assert again._model_consistent()


def test_cache_can_be_switched_off(tmp_path, monkeypatch):
    monkeypatch.setenv("GAINSYNTH_CACHE_DIR", "off")
    from gainsynth.conic import cache_dir
    assert cache_dir() is None
    _sdp()
    assert not list(tmp_path.glob("*"))
