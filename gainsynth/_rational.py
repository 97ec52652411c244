"""GMP rationals for the exact re-checks (``gmpy2.mpq``).

The exact checks (rebuilding every LMI block from rational data, then LDL^T) only use
+ - * / and comparisons, which ``mpq`` does exactly, 4-10x faster than ``fractions.Fraction``
on these sizes (both are exact: the choice changes the time, never a result).  ``mpq`` and
``Fraction`` compare and hash equal for equal values and mix in arithmetic (the result is an
``mpq``), so converted data can be handed to code written for ``Fraction``.  One trap: never
``Fraction(q)`` of an mpq: it builds a Fraction of mpz parts, which gmpy2 then refuses to mix
("Object does not appear to be Fraction"); build ``Fraction(int(q.numerator), int(q.denominator))``.
"""
from __future__ import annotations

from fractions import Fraction
from typing import Any

from gmpy2 import mpq

__all__ = ["fast_rationals", "mpq"]


def fast_rationals(x: Any) -> Any:
    """``x`` with every Fraction inside (lists, tuples, dicts, nested) replaced by the equal mpq."""
    if isinstance(x, Fraction):
        return mpq(x.numerator, x.denominator)
    if isinstance(x, list):
        return [fast_rationals(v) for v in x]
    if isinstance(x, tuple):
        return tuple(fast_rationals(v) for v in x)
    if isinstance(x, dict):
        return {k: fast_rationals(v) for k, v in x.items()}
    return x

