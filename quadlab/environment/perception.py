"""What an onboard camera reports: an environment seen through its ``perception`` table.

An environment file may carry the camera's measured error model (the
confusion matrix of ``benchmarks/bench_camera.py``)::

    perception:
      rwd2: {rwd2: 0.98, rwd1: 0.02}
      dmg1: {dmg1: 0.95, dmg2: 0.05}

one global table ``{shown: {read: probability}}`` over the file's properties
(rows sum to 1; a shown property without a row is always read right).
:func:`perceived_environment` composes it with what each region shows, so that
synthesis plans against the readings through the same structure and solvers:

* a probabilistic region shows ``s`` with probability ``p(s)`` and is read
  ``r`` with ``P(r | s)``: it becomes the probabilistic region of the readings,
  ``q(r) = sum_s p(s) P(r | s)`` (exact fractions);
* a deterministic region showing ``s`` becomes the region of ``P(. | s)``
  (deterministic again when ``s`` is always read right);
* an adversarial region may show any of its properties and the environment
  may then choose any reading of positive probability: it becomes the
  adversarial region of all of them (the worst case; a probabilistic objective
  treats the misreading as adversarial too, which is conservative).

Examples
--------
>>> from quadlab.environment import load_environment
>>> import dataclasses
>>> env = load_environment("data/surveillance.yaml")
>>> seen = perceived_environment(dataclasses.replace(env, perception={"rwd3": {"rwd3": 0.9, "base": 0.1}}))
>>> seen.region("r3").properties, seen.region("r3").probabilities
(('rwd3', 'base'), (Fraction(9, 10), Fraction(1, 10)))
>>> seen.region("r2").properties  # adversarial: rwd2, rwd3 or dmg1, and rwd3 may be read base
('rwd2', 'rwd3', 'dmg1', 'base')
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction

from quadlab.environment.definition import Environment, Region

__all__ = ["perceived_environment", "perceived_region"]


def _row(perception, shown: str) -> dict[str, Fraction]:
    row = (perception or {}).get(shown)
    if row is None:
        return {shown: Fraction(1)}
    # a float as the decimal it was written as (0.9 -> 9/10), as the file reader does
    return {r: Fraction(repr(q)) if isinstance(q, float) else Fraction(q) for r, q in row.items()}


def perceived_region(region: Region, perception, order) -> Region:
    """The region of what the camera reads (see the module docstring); ``order`` is
    the file's property order (the readings keep it)."""
    if region.probabilities is None and len(region.properties) > 1:  # adversarial
        reads = {r for s in region.properties for r, q in _row(perception, s).items() if q > 0}
        return dataclasses.replace(region, properties=tuple(p for p in order if p in reads))
    q: dict[str, Fraction] = {}
    for s in region.properties:
        for r, pr in _row(perception, s).items():
            q[r] = q.get(r, Fraction(0)) + region.probability(s) * pr
    support = tuple(p for p in order if q.get(p, 0) > 0)
    if len(support) == 1:
        return dataclasses.replace(region, properties=support, probabilities=None)
    return dataclasses.replace(region, properties=support, probabilities=tuple(q[p] for p in support))


def perceived_environment(env: Environment) -> Environment:
    """``env`` as its camera reports it (its ``perception`` table composed with every
    region); the result has no table.  Without a table: ``env`` itself."""
    if not env.perception:
        return env
    order = tuple(dict.fromkeys((*env.properties, *(r for row in env.perception.values() for r in row))))
    regions = tuple(perceived_region(r, env.perception, order) for r in env.regions)
    return dataclasses.replace(env, regions=regions, perception=None)
