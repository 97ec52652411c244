"""Bounds read off a verified ellipsoid certificate's exact P (theory.md (Part II) §II.4).

Direct bounds over {V <= 1}, the cascade bound, the section bound and the energy cascade on
||S|| of the whole-space forms and region links; the gsta form has its own direct and cascade
bounds (``gsta``), the energy cascade (:func:`with_energy`) applies to it too.  Each form
calls what applies to it (``EllipsoidForm.bounds``): nothing here reads which form a file claims.
Float arithmetic on exact data, rounded outwards.
"""
from __future__ import annotations

import math
from fractions import Fraction

from gainsynth.families.ellipsoid.energy_cascade import energy_cascade
from gainsynth.families.ellipsoid.form import Bounds

__all__ = ["whole_space_bounds", "with_energy", "section_cascade", "SECTION_CELLS"]


def whole_space_bounds(P, k, Lq: Fraction, two_state: bool = False) -> Bounds:
    """Bounds read off the exact P of a verified whole-space certificate or region link (theory.md §II.4).

    ||Z|| <= sqrt((P^-1)_33); ||S|| <= (P^-1)_11 (from s^2 = ||S||) and, in the 3-state form,
    ||S|| <= sqrt((P^-1)_22) (from zeta_2 = S): the smaller is the direct bound.  For the 2-state
    form (``two_state``: zero s^2 row/column, the pattern's, never the file's) the inverse is that of
    the 2x2 block on (s, a).  Cascade: k1 r^(1/2) + k2 r = Zmax + L; section
    (:func:`section_cascade`); energy cascade
    (:func:`~gainsynth.families.ellipsoid.energy_cascade.energy_cascade`).  The ultimate bound
    ``S_cascade`` is the smallest of the three, ``S`` the smaller of it and the direct bound."""
    if two_state:
        a, b, d = P[0][0], P[0][2], P[2][2]
        det = a * d - b * b
        inv11, inv33, inv22 = d / det, a / det, None
    else:
        Pinv = _inv3(P)
        inv11, inv33, inv22 = Pinv[0][0], Pinv[2][2], Pinv[1][1]
    up = 1 + 1e-12
    Z = math.sqrt(float(inv33)) * up
    S_direct = float(inv11) * up
    if inv22 is not None:
        S_direct = min(S_direct, math.sqrt(float(inv22)) * up)
    k1, k2 = float(k[0]), float(k[1])
    c = Z + float(Lq)
    if k2 > 0:
        sq = (-k1 + math.sqrt(k1 * k1 + 4 * k2 * c)) / (2 * k2)
        S_casc = sq * sq * up
    else:
        S_casc = (c / k1) ** 2 * up
    S_sec = section_cascade([[float(v) for v in row] for row in P], k1, k2, float(Lq),
                            math.sqrt(min(float(inv11), S_casc)))
    S_ult = min(S_casc, S_sec)
    kind = "direct" if S_direct <= S_ult else ("cascade" if S_casc <= S_sec else "section")
    return with_energy(Bounds(min(S_direct, S_ult), Z, kind, S_direct, S_ult,
                              {"S_cascade_plain": S_casc, "S_section": S_sec}), k, Lq)


def with_energy(b: Bounds, k, Lq: Fraction) -> Bounds:
    """``b`` with the energy cascade from its ||Z|| bound (kind ``energy-cascade`` when it is the
    smallest ||S|| bound)."""
    k1, k2, k3, k4 = (float(v) for v in k)
    S_en = energy_cascade(k1, k2, k3, k4, float(Lq), b.Z)
    extra = dict(b.extra, S_energy=S_en)
    S, kind, S_casc = b.S, b.kind, b.S_cascade
    if S_en < S_casc:
        S_casc = S_en
        if S_en < S:
            S, kind = S_en, "energy-cascade"
    return Bounds(S, b.Z, kind, b.S_direct, S_casc, extra)


#: Cells of the section argument (uniform in s), then of the one cell refined.
SECTION_CELLS = (256, 64)


def section_cascade(P, k1: float, k2: float, L: float, s_top: float) -> float:
    """Ultimate bound on ||S|| from the section of {V <= 1} at each s (theory.md §II.4).

    Inside {V <= 1}, r' <= -k1 s - k2 s^2 + a + L with a = u'Z, and a <= a_max(s), the largest
    a of the section {zeta_r' P zeta_r <= 1} at zeta_r = (s, s^2, a) (Z_perp only adds to V).
    If h(s) = a_max(s) + L - k1 s - k2 s^2 < 0 on [s*, s_top], where above s_top either the
    ellipsoid has no points or the plain cascade (a <= Zmax) already gives r' < 0, then
    {V <= 1, ||S|| <= s*^2} is invariant and attracting.  On a cell [x0, x1] x [y0, y1] of
    (s, s^2), a_max <= (max_corners(-(p13 x + p23 y)) + sqrt(p33 - lb)) / p33, lb a lower bound of
    the convex form z' M z, M = p33 P_12 - c c' (Schur complement, PSD), by linearisation at the
    centre; -k1 s - k2 s^2 is at most its value at x0.  A cell counts only with a relative margin.
    Returns s*^2 (<= s_top^2) with a relative safety factor.
    """
    p11, p12, p13 = P[0]
    p22, p23, p33 = P[1][1], P[1][2], P[2][2]
    if not (p33 > 0 and s_top > 0 and math.isfinite(s_top)):
        return math.inf
    M = ((p33 * p11 - p13 * p13, p33 * p12 - p13 * p23), (p33 * p12 - p13 * p23, p33 * p22 - p23 * p23))

    def cell_ok(x0: float, x1: float) -> bool:
        y0, y1 = x0 * x0, x1 * x1
        corners = ((x0, y0), (x0, y1), (x1, y0), (x1, y1))
        lin = max(-(p13 * x + p23 * y) for x, y in corners)
        xc, yc = (x0 + x1) / 2, (y0 + y1) / 2
        f0 = M[0][0] * xc * xc + 2 * M[0][1] * xc * yc + M[1][1] * yc * yc
        gx, gy = 2 * (M[0][0] * xc + M[0][1] * yc), 2 * (M[0][1] * xc + M[1][1] * yc)
        lb = f0 + min(gx * (x - xc) + gy * (y - yc) for x, y in corners)
        a_max = (lin + math.sqrt(max(0.0, p33 - lb))) / p33
        h = a_max + L - k1 * x0 - k2 * y0
        return h < -1e-9 * (abs(a_max) + L + k1 * x0 + k2 * y0)

    def first_good(lo: float, hi: float, n: int) -> tuple[float, float | None] | None:
        """(left end of the run of certified cells ending at hi, left end of the failing cell below
        it or None); None when the top cell fails."""
        edges = [lo + (hi - lo) * i / n for i in range(n + 1)]
        j = n
        while j > 0 and cell_ok(edges[j - 1], edges[j]):
            j -= 1
        if j == n:
            return None
        return edges[j], (edges[j - 1] if j > 0 else None)

    got = first_good(0.0, s_top, SECTION_CELLS[0])
    if got is None:
        return s_top * s_top * (1 + 1e-9)
    s_star, below = got
    if below is not None:                      # refine inside the last failing cell
        fine = first_good(below, s_star, SECTION_CELLS[1])
        if fine is not None:
            s_star = fine[0]
    return s_star * s_star * (1 + 1e-9)


def _inv3(P):
    a, b, c = P[0]
    d, e, f = P[1]
    g, h, i = P[2]
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    adj = [[e * i - f * h, c * h - b * i, b * f - c * e],
           [f * g - d * i, a * i - c * g, c * d - a * f],
           [d * h - e * g, b * g - a * h, a * e - b * d]]
    return [[v / det for v in row] for row in adj]
