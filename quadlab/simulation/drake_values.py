"""Reading and writing a Python ``LeafSystem``'s discrete state at the least pydrake cost.

The exact loop's Python blocks run hundreds of times per simulated second, and the
accessor, not the arithmetic, is much of their cost.  Measured with pydrake 1.51.1
on this project's machine: ``context.get_discrete_state().get_value(i).tolist()`` makes
a numpy view kept alive by its context (about 6 us);
``context.get_discrete_state(i).CopyToVector()`` copies instead (about 3 us).  Writing ``discrete_state.get_mutable_value(i)[:] = values``
costs about 6 us; ``discrete_state.set_value(i, array)`` about 1 us plus the array.
"""

from __future__ import annotations

import numpy as np

__all__ = ["set_state", "state_values"]


def state_values(context, group) -> list:
    """The discrete state group ``group`` of ``context`` as a list of floats (a copy)."""
    return context.get_discrete_state(group).CopyToVector().tolist()


def set_state(discrete_state, group, values) -> None:
    """Write ``values`` (a sequence of floats of the group's size) into the group ``group``
    of ``discrete_state`` (the DiscreteValues an update handler is given)."""
    discrete_state.set_value(group, np.array(values, dtype=float))
