"""Columns of the per-run statistics array filled by the integrators.

Shared by the compiled kernel, the NumPy reference and :class:`SimulationResult` (this module
must not import numba).  The integer constants are the column indices.
"""
from __future__ import annotations

__all__ = ["STAT_NAMES", "NSTAT", "column"]

#: Column names, in order (see :class:`gainsynth.simulation.sliding.SimulationResult`).
STAT_NAMES = (
    "max_S_steady", "max_Z_steady", "t_max_S_steady", "t_max_Z_steady",
    "V0", "t_enter", "max_env_excess", "t_env_excess", "V_env_excess", "env_at_excess",
    "max_V_inside", "t_max_V_inside", "max_S_inside", "max_Z_inside",
    "t_max_S_inside", "t_max_Z_inside", "max_xi", "max_xi_rate", "nan_step",
    "max_S", "max_Z", "mean_S_steady", "t_S_zero",
)
NSTAT = len(STAT_NAMES)

(MAX_S_STEADY, MAX_Z_STEADY, T_MAX_S_STEADY, T_MAX_Z_STEADY,
 V0, T_ENTER, MAX_ENV_EXCESS, T_ENV_EXCESS, V_ENV_EXCESS, ENV_AT_EXCESS,
 MAX_V_INSIDE, T_MAX_V_INSIDE, MAX_S_INSIDE, MAX_Z_INSIDE,
 T_MAX_S_INSIDE, T_MAX_Z_INSIDE, MAX_XI, MAX_XI_RATE, NAN_STEP,
 MAX_S, MAX_Z, MEAN_S_STEADY, T_S_ZERO) = range(NSTAT)


def column(name: str) -> int:
    """Index of the statistic ``name``.

    Raises
    ------
    KeyError
        Unknown name.
    """
    return STAT_NAMES.index(name)
