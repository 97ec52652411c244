"""Number formatting for text output (the JSON always keeps numbers whole)."""
from __future__ import annotations

import re
from fractions import Fraction

__all__ = ["MAX_DIGITS", "fmt", "abbreviate", "abbreviate_numbers"]

#: Rationals longer than this are abbreviated in text output (the JSON keeps them whole).
MAX_DIGITS = 24


def fmt(x) -> str:
    """A float to 4 significant digits; anything else as ``str``."""
    return f"{x:.4g}" if isinstance(x, float) else str(x)


def abbreviate(q: str) -> str:
    """A long exact rational "p/q" as "1.2346e+05 (exact: 213 digits)"; short ones unchanged."""
    if len(q) <= MAX_DIGITS:
        return q
    try:
        x = Fraction(q)
    except (ValueError, ZeroDivisionError):
        return q[:MAX_DIGITS] + "..."
    digits = sum(c.isdigit() for c in q)
    try:
        approx = f"{float(x):.6g}"
    except OverflowError:
        approx = ("-" if x < 0 else "") + f"~1e{len(str(abs(x.numerator))) - len(str(x.denominator))}"
    return f"{approx} (exact: {digits} digits)"


def abbreviate_numbers(text: str) -> str:
    """Abbreviate every long rational or integer inside ``text``."""
    return re.sub(r"-?\d+(?:/\d+)?", lambda m: abbreviate(m.group(0)), text)
