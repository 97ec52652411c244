"""The ``prop1`` family: the paper's Proposition 1 and the two proofs that it is infeasible.

Modules
-------
family
    :class:`Prop1Family`, :class:`Prop1Options`, :func:`solve_prop1` (what a solver says).
lmi
    The descriptor LMIs (47) on any algebra, the exact witness, the exact facial reduction.
symbolic
    The symbolic facial-reduction proof (SymPy), cached on disk.
explain
    ``gainsynth explain prop1``: the derivation with the user's numbers.
"""
from gainsynth.families.prop1.family import PROP1_SOLVERS, Prop1Family, Prop1Options, solve_prop1

__all__ = ["Prop1Family", "Prop1Options", "solve_prop1", "PROP1_SOLVERS"]
