"""The projector: which property each region shows (the nondeterministic environment).

In the paper's testbed, projectors paint each region in the colour of the
property it currently shows (Sec. IV-A).  :class:`Projector` holds one
property per region and chooses a new one for a region when the supervisor
announces that the quadrotor is about to sense it.  Modes:

``scripted``
    a list of observations in visit order (the initial region first), as in
    the paper's Runs 1 and 2;
``random``
    uniformly among the region's properties, from a seed (a separate draw per
    visit, so runs are deterministic);
``adversarial``
    ``run.worst_observation(region)``: the property worst for the policy.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from pydrake.systems.framework import LeafSystem

__all__ = ["PROJECTOR_MODES", "Projector"]

PROJECTOR_MODES = ("scripted", "random", "adversarial")


class Projector(LeafSystem):
    """Holds the property each region shows and changes it before each sensing.

    Parameters
    ----------
    env : Environment
    mode : {'scripted', 'random', 'adversarial'}
    observations : sequence of str, for 'scripted'
        The property shown at the k-th sensing (k = 1, 2, ...).
    seed : int, for 'random'
    ca : a Run of the control automaton, for 'adversarial' (``worst_observation``)
    initial : sequence of str, optional
        Property each region shows at the start (default: its first one).
    rate : float
        Update rate (Hz).

    Input ports
    -----------
    sensing : 2-vector ``(region index or -1, visit number)`` from the
        supervisor; a visit number above the last one handled asks for a new
        property at that region.

    Output ports
    ------------
    properties : n_regions-vector, index into ``env.properties`` of the
        property each region shows.
    acknowledged_visit : 1-vector, the last visit number handled.
    """

    def __init__(self, env, mode: str, *, observations: Sequence[str] = (), seed: int = 0, ca=None,
                 initial: Sequence[str] | None = None, rate: float = 50.0):
        super().__init__()
        if mode not in PROJECTOR_MODES:
            raise ValueError(f"projector mode must be one of {', '.join(PROJECTOR_MODES)}, got {mode!r}")
        if mode == "adversarial" and ca is None:
            raise ValueError("the adversarial projector needs the control automaton")
        self.env = env
        self.mode = mode
        self.observations = tuple(observations)
        self.seed = int(seed)
        self.ca = ca
        self._props = env.properties
        self._region_ids = env.region_ids
        initial = initial if initial is not None else [r.properties[0] for r in env.regions]
        for r, p in zip(env.regions, initial):
            self._check(r.id, p)
        self._shown = self.DeclareDiscreteState(np.array([self._props.index(p) for p in initial], dtype=float))
        self._ack = self.DeclareDiscreteState(1)
        self._sensing_port = self.DeclareVectorInputPort("sensing", 2)
        self.DeclareStateOutputPort("properties", self._shown)
        self.DeclareStateOutputPort("acknowledged_visit", self._ack)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / rate, 0.0, self._update)

    def property_name(self, index: float) -> str:
        return self._props[int(round(index))]

    def _check(self, region_id: str, prop: str):
        if prop not in self.env.region(region_id).properties:
            shows = ", ".join(self.env.region(region_id).properties)
            raise ValueError(f"region {region_id} cannot show {prop!r} (it shows {shows})")

    def choose(self, region_id: str, visit: int) -> str:
        """The property region ``region_id`` shows at the ``visit``-th sensing."""
        props = self.env.region(region_id).properties
        if self.mode == "scripted":
            if visit > len(self.observations):
                raise ValueError(f"the scripted observations ran out at visit {visit} (region {region_id})")
            prop = self.observations[visit - 1]
        elif self.mode == "random":
            prop = props[int(np.random.default_rng([self.seed, visit]).integers(len(props)))]
        else:
            prop = self.ca.worst_observation(region_id)
        self._check(region_id, prop)
        return prop

    def _update(self, context, discrete_state):
        region, visit = self._sensing_port.Eval(context)
        ack = context.get_discrete_state(self._ack).get_value()[0]
        if region < 0 or visit <= ack:
            return
        k, visit = int(round(region)), int(round(visit))
        prop = self.choose(self._region_ids[k], visit)
        discrete_state.get_mutable_vector(self._shown).SetAtIndex(k, float(self._props.index(prop)))
        discrete_state.get_mutable_vector(self._ack).SetAtIndex(0, float(visit))
