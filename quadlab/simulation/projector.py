"""The projector: which property each region shows (the nondeterministic environment).

In the paper's testbed, projectors paint each region in the colour of the
property it currently shows (Sec. IV-A).  :class:`Projector` holds one
property per region and chooses a new one for a region when the supervisor
announces that the quadrotor is about to sense it.  Modes
(:class:`~quadlab.simulation.flight_config.ProjectorConfig`):

``observe``
    a list of observations in visit order (the initial region first), as in
    the paper's Runs 1 and 2;
``random``
    uniformly among the region's properties (a separate draw per visit from
    the flight's seed, so runs are deterministic);
``sample``
    a probabilistic region (``Region.probabilities``) draws its property from
    its probabilities, from the flight's seed; an adversarial region is played
    by the adversary;
``adversary``
    ``run.worst_observation(region)``: the property worst for the policy, given
    the control automaton's current state.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from quadlab.simulation.flight_config import PROJECTOR_MODES, ProjectorConfig
from quadlab.simulation.sensing import PROJECTOR_STREAM

__all__ = ["PROJECTOR_MODES", "Projector", "add_projector"]


class Projector(LeafSystem):
    """Holds the property each region shows and changes it before each sensing.

    Parameters
    ----------
    env : Environment
    config : ProjectorConfig
    seed : int
        The flight's seed ('random', 'sample').
    run : control automaton run, for 'adversary' and 'sample'
        ``worst_observation(region)`` in the automaton's current state.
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

    def __init__(self, env, config: ProjectorConfig, *, seed: int = 0, run=None, initial=None, rate: float = 50.0):
        super().__init__()
        if not isinstance(config, ProjectorConfig):
            raise TypeError("config must be a ProjectorConfig")
        if config.mode in ("adversary", "sample") and run is None:
            raise ValueError(f"the {config.mode!r} projector needs the control automaton's run")
        self.env = env
        self.mode = config.mode
        self.observations = config.observations
        self.seed = int(seed)
        self.run = run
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

    def _check(self, region_id: str, prop: str):
        if prop not in self.env.region(region_id).properties:
            shows = ", ".join(self.env.region(region_id).properties)
            raise ValueError(f"region {region_id} cannot show {prop!r} (it shows {shows})")

    def choose(self, region_id: str, visit: int) -> str:
        """The property region ``region_id`` shows at the ``visit``-th sensing."""
        region = self.env.region(region_id)
        props = region.properties
        rng = np.random.default_rng([self.seed, PROJECTOR_STREAM, visit])
        if self.mode == "observe":
            if visit > len(self.observations):
                raise ValueError(f"the scripted observations ran out at visit {visit} (region {region_id})")
            prop = self.observations[visit - 1]
        elif self.mode == "random":
            prop = props[int(rng.integers(len(props)))]
        elif self.mode == "sample" and getattr(region, "probabilities", None) is not None:
            p = np.array([float(x) for x in region.probabilities])
            prop = props[int(rng.choice(len(props), p=p / p.sum()))]
        else:  # the adversary, and the adversarial regions of a sampled flight
            prop = self.run.worst_observation(region_id)
            if prop not in props:  # a camera's misreading (perception table): show what is most often read so
                table = getattr(self.env, "perception", None) or {}
                prop = max(props, key=lambda s: table.get(s, {s: 1}).get(prop, 0))
        self._check(region_id, prop)
        return prop

    def _update(self, context, discrete_state):
        region, visit = self._sensing_port.Eval(context)
        ack = context.get_discrete_state(self._ack).GetAtIndex(0)
        if region < 0 or visit <= ack:
            return
        k, visit = int(round(region)), int(round(visit))
        prop = self.choose(self._region_ids[k], visit)
        discrete_state.get_mutable_vector(self._shown).SetAtIndex(k, float(self._props.index(prop)))
        discrete_state.get_mutable_vector(self._ack).SetAtIndex(0, float(visit))


#: The longest a single vehicle's projector takes to answer a sensing request (s), within the hover.
ANSWER_TIME = 0.2


def answer_rate(supervisor_rate: float, hover_time: float) -> float:
    """The rate of a projector that answers a supervisor ticking at ``supervisor_rate`` before its
    hover of ``hover_time`` ends: every ``m``-th supervisor tick, ``m`` the largest power of two
    (at least 1) of ticks within ``min(hover_time, ANSWER_TIME)``.  The supervisor asks at arrival
    and senses no earlier than ``hover_time`` later, once the projector has answered; the answer (a
    function of the region, the visit and the control automaton's state, which only a sensing
    changes) and so the sensing are the same as with a projector ticking with the supervisor.  A
    power of two, so that the projector's tick times are the supervisor's exactly (``k (2^j p)`` and
    ``(2^j k) p`` are the same double): no extra integrator stops."""
    ticks = math.floor(min(hover_time, ANSWER_TIME) * supervisor_rate + 1e-9)
    return supervisor_rate / (2 ** max(0, ticks.bit_length() - 1) if ticks > 1 else 1)


def add_projector(builder, env, config, run, supervisor, rate: float, hover_time: float | None = None) -> Projector:
    """The flight's projector (``config``: a FlightConfig) in ``builder``, wired both ways to a
    supervisor (its ``sensing`` output in, ``properties`` and ``acknowledged_visit`` out), ticking
    at the supervisor's ``rate``, or with ``hover_time`` (a single vehicle's hover before
    each sensing) at :func:`answer_rate`."""
    if hover_time is not None:
        rate = answer_rate(rate, hover_time)
    projector = builder.AddNamedSystem("projector", Projector(env, config.projector, seed=config.seed, run=run,
                                                              rate=rate))
    builder.Connect(projector.GetOutputPort("properties"), supervisor.GetInputPort("properties"))
    builder.Connect(projector.GetOutputPort("acknowledged_visit"), supervisor.GetInputPort("acknowledged_visit"))
    builder.Connect(supervisor.GetOutputPort("sensing"), projector.get_input_port())
    return projector
