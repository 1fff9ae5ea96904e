"""One value for a flight's whole configuration: :class:`FlightConfig` (no Drake here).

A flight is configured by nested frozen records, each checked on construction
(a one-line :class:`~quadlab.simulation.config.FlightConfigError` naming the
field):

=====================  ========================================================
``controller``         ``'pid'`` or ``'lqr'``, with optional ``gains``
``profile``            :class:`Profile`: speeds, altitude, hover, arrival test
``mocap``              :class:`~quadlab.simulation.config.MocapConfig`: noise,
                       dropout, latency, filter
``imu``                :class:`~quadlab.simulation.config.ImuConfig`
``gust``               :class:`~quadlab.simulation.config.Gust` or None (faults)
``projector``          :class:`ProjectorConfig`: what the regions show
``loop``               :class:`LoopConfig`: rates and integrator
``fidelity``           ``'exact'`` (the loop below) or ``'fast'`` (Drake's C++
                       systems, its own rates: :data:`FAST_RATES`)
``sensing``            ``'projector'`` (read what it shows) or ``'camera'``
                       (an onboard camera), with ``camera_noise`` and
                       ``camera_resolution``
``record``             record the flight in meshcat (``result.html``)
``max_time``, ``seed`` time limit; the seed of everything random in the flight
=====================  ========================================================

:meth:`FlightConfig.to_dict` gives plain, JSON-compatible dicts and
:meth:`FlightConfig.from_dict` reads them back (missing keys take their
defaults, unknown keys are errors), so ``FlightConfig.from_dict(c.to_dict()) == c``.

Examples
--------
>>> c = FlightConfig(controller="lqr", projector=ProjectorConfig("observe", ("base", "rwd1", "base")),
...                  mocap=MocapConfig(noise_std=0.002), seed=3)
>>> FlightConfig.from_dict(c.to_dict()) == c
True
>>> c.to_dict()["projector"]
{'mode': 'observe', 'observations': ['base', 'rwd1', 'base']}
>>> FlightConfig.from_dict({"mocap": {"noise": 1}})
Traceback (most recent call last):
...
quadlab.errors.FlightConfigError: flight config: unknown field 'mocap.noise' (known: rate, noise_std, latency, dropout, model, process_noise)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields

from quadlab.simulation.config import (
    FlightConfigError,
    Gust,
    ImuConfig,
    LqrWeights,
    MocapConfig,
    PidGains,
    _set_float,
    _short,
    check_int,
    check_number,
    check_profile,
)

__all__ = ["CONTROLLERS", "FAST_RATES", "FIDELITIES", "PROJECTOR_MODES", "SENSING", "FlightConfig", "LoopConfig",
           "Profile", "ProjectorConfig"]

#: The position controllers (``quadlab.simulation.tracking``).
CONTROLLERS = ("pid", "lqr")
#: What the projector shows at each visit: the control automaton's adversary,
#: uniformly at random, drawn from the regions' probabilities, or scripted.
PROJECTOR_MODES = ("adversary", "random", "sample", "observe")
#: The closed loops: ``exact`` (Python blocks, time-varying filter, faults) and
#: ``fast`` (Drake's C++ systems, :mod:`quadlab.simulation.fast_loop`).
FIDELITIES = ("exact", "fast")
#: How the supervisor learns what a region shows: from the projector, or from
#: an onboard camera's frame (:mod:`quadlab.simulation.camera`).
SENSING = ("projector", "camera")
#: The fast loop's own rates (Hz) and integrator (fixed step, s); the exact
#: loop's (:class:`LoopConfig`, ``MocapConfig.rate``) cannot be set with it.
FAST_RATES: dict = {"control_rate": 200.0, "mocap_rate": 100.0, "supervisor_rate": 10.0, "integrator": "runge_kutta2",
              "step": 0.005}
#: Highest flight altitude accepted (m).
MAX_ALTITUDE = 20.0


@dataclass(frozen=True)
class Profile:
    """How the quadrotor flies the plan: speeds, altitude, hover and arrival test.

    Attributes
    ----------
    cruise_speed, max_acceleration : float
        Horizontal speed profile (m/s, m/s^2).
    climb_speed : float
        Take-off and landing speed (m/s).
    altitude : float
        Flight altitude (m).
    hover_time : float
        Hover over a region centre before sensing (s).
    tolerance, rest_speed : float
        Arrival test on the estimate (m, m/s).
    land : bool
        Land after acceptance (else hover).
    abort_distance : float
        Abort when the estimate is farther than this from the setpoint (m).
    """

    cruise_speed: float = 0.5
    max_acceleration: float = 0.5
    climb_speed: float = 0.3
    altitude: float = 1.0
    hover_time: float = 1.0
    tolerance: float = 0.05
    rest_speed: float = 0.05
    land: bool = True
    abort_distance: float = 0.5

    def __post_init__(self):
        for what, speed in (("cruise", "cruise_speed"), ("climb", "climb_speed")):
            v, a = check_profile(getattr(self, speed), self.max_acceleration, f"profile.{what}")
            object.__setattr__(self, speed, v)
        _set_float(self, "profile", "max_acceleration")
        _set_float(self, "profile", "altitude", minimum=0.0, maximum=MAX_ALTITUDE, strict=True)
        _set_float(self, "profile", "hover_time", minimum=0.0, maximum=60.0)
        _set_float(self, "profile", "tolerance", minimum=0.0, maximum=10.0, strict=True)
        _set_float(self, "profile", "rest_speed", minimum=0.0, maximum=10.0, strict=True)
        _set_float(self, "profile", "abort_distance", minimum=0.0, maximum=100.0, strict=True)
        if not isinstance(self.land, bool):
            raise FlightConfigError(f"profile.land must be true or false, got {_short(self.land)}")


@dataclass(frozen=True)
class ProjectorConfig:
    """What each region shows when the quadrotor senses it.

    Attributes
    ----------
    mode : {'adversary', 'random', 'sample', 'observe'}
        ``adversary``: the control automaton's worst observation at every visit;
        ``random``: uniformly among the region's properties;
        ``sample``: a probabilistic region draws from its probabilities
        (``Region.probabilities``), an adversarial one is played by the
        adversary;
        ``observe``: the scripted ``observations`` (the paper's runs).
        The draws of ``random`` and ``sample`` come from the flight's seed.
    observations : tuple of str
        For ``observe``: the property shown at each visit, the initial first.
    """

    mode: str = "adversary"
    observations: tuple[str, ...] = ()

    def __post_init__(self):
        if self.mode not in PROJECTOR_MODES:
            raise FlightConfigError(f"projector.mode must be one of {', '.join(PROJECTOR_MODES)}, got {_short(self.mode)}")
        if isinstance(self.observations, str):
            raise FlightConfigError("projector.observations must be a list of property names, not one string")
        try:
            obs = tuple(self.observations)
        except TypeError:
            raise FlightConfigError(f"projector.observations must be a list of property names, got {_short(self.observations)}") from None
        for k, o in enumerate(obs):
            if not isinstance(o, str) or not o:
                raise FlightConfigError(f"projector.observations[{k}] must be a property name, got {_short(o)}")
        if self.mode == "observe" and not obs:
            raise FlightConfigError("projector.observations: the 'observe' mode needs at least one observation")
        if self.mode != "observe" and obs:
            raise FlightConfigError(f"projector.observations are only for the 'observe' mode, not {self.mode!r}")
        object.__setattr__(self, "observations", obs)


@dataclass(frozen=True)
class LoopConfig:
    """Rates and integration of the closed loop.

    Attributes
    ----------
    control_rate, supervisor_rate, log_rate : float
        Rates (Hz) of the controller, the supervisor/projector, the logs.
    integrator : str
        Drake integrator scheme (``ResetIntegratorFromFlags``), checked when
        the simulator is built.
    accuracy : float
        Integrator accuracy (error-controlled schemes).
    realtime_rate : float
        Pace the simulation at this multiple of real time (0: as fast as
        possible), e.g. 1.0 to watch a live meshcat.
    """

    control_rate: float = 200.0
    supervisor_rate: float = 50.0
    log_rate: float = 100.0
    integrator: str = "runge_kutta3"
    accuracy: float = 1e-4
    realtime_rate: float = 0.0

    def __post_init__(self):
        _set_float(self, "loop", "control_rate", minimum=10.0, maximum=10000.0)
        _set_float(self, "loop", "supervisor_rate", minimum=1.0, maximum=1000.0)
        _set_float(self, "loop", "log_rate", minimum=1.0, maximum=10000.0)
        _set_float(self, "loop", "accuracy", minimum=0.0, maximum=1.0, strict=True)
        _set_float(self, "loop", "realtime_rate", minimum=0.0, maximum=1000.0)
        if not isinstance(self.integrator, str) or not self.integrator.isidentifier():
            raise FlightConfigError(f"loop.integrator must be a Drake integrator name, got {_short(self.integrator)}")


@dataclass(frozen=True)
class FlightConfig:
    """A flight's whole configuration (see the module docstring).

    ``seed`` seeds everything random in the flight: the projector's draws
    (``random``, ``sample``), the motion-capture noise and dropouts and the IMU
    noise, from independent streams.
    """

    controller: str = "pid"
    gains: PidGains | LqrWeights | None = None
    profile: Profile = field(default_factory=Profile)
    mocap: MocapConfig = field(default_factory=MocapConfig)
    imu: ImuConfig = field(default_factory=ImuConfig)
    gust: Gust | None = None
    projector: ProjectorConfig = field(default_factory=ProjectorConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)
    record: bool = False
    max_time: float = 300.0
    seed: int = 0
    fidelity: str = "exact"
    sensing: str = "projector"
    camera_noise: float = 0.0
    camera_resolution: int = 64

    def __post_init__(self):
        if self.controller not in CONTROLLERS:
            raise FlightConfigError(f"controller must be one of {', '.join(CONTROLLERS)}, got {_short(self.controller)}")
        expected = PidGains if self.controller == "pid" else LqrWeights
        if self.gains is not None and not isinstance(self.gains, expected):
            raise FlightConfigError(f"gains of the {self.controller!r} controller must be {expected.__name__}, "
                                    f"got {type(self.gains).__name__}")
        for name, cls in (("profile", Profile), ("mocap", MocapConfig), ("imu", ImuConfig),
                          ("projector", ProjectorConfig), ("loop", LoopConfig)):
            if not isinstance(getattr(self, name), cls):
                raise FlightConfigError(f"{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")
        if self.gust is not None and not isinstance(self.gust, Gust):
            raise FlightConfigError(f"gust must be a Gust or None, got {type(self.gust).__name__}")
        if not isinstance(self.record, bool):
            raise FlightConfigError(f"record must be true or false, got {_short(self.record)}")
        object.__setattr__(self, "max_time", check_number("max_time", self.max_time, minimum=0.0, maximum=36000.0,
                                                          strict=True))
        object.__setattr__(self, "seed", check_int("seed", self.seed))
        if self.seed >= 2 ** 63:
            raise FlightConfigError(f"seed must be < 2**63, got {self.seed}", field="seed")
        self._check_fidelity()
        self._check_sensing()

    def _check_fidelity(self) -> None:
        if self.fidelity not in FIDELITIES:
            raise FlightConfigError(f"fidelity must be one of {', '.join(FIDELITIES)}, got {_short(self.fidelity)}", field="fidelity")
        if self.fidelity != "fast":
            return
        own = (f"fidelity fast runs at its own rates (control {FAST_RATES['control_rate']:g} Hz, motion capture "
               f"{FAST_RATES['mocap_rate']:g} Hz, supervisor {FAST_RATES['supervisor_rate']:g} Hz, "
               f"{FAST_RATES['integrator']} at {FAST_RATES['step'] * 1000:g} ms)")
        exact = LoopConfig()
        for name in ("control_rate", "supervisor_rate", "integrator", "accuracy"):
            if getattr(self.loop, name) != getattr(exact, name):
                raise FlightConfigError.at(f"loop.{name}", f"{own}; the exact loop's rates cannot be set with it")
        if self.mocap.rate != MocapConfig().rate:
            raise FlightConfigError.at("mocap.rate", f"{own}; the exact loop's rates cannot be set with it")
        for name, what in (("dropout", "motion-capture dropouts"), ("latency", "motion-capture latency")):
            if getattr(self.mocap, name):
                raise FlightConfigError.at(f"mocap.{name}", f"fidelity fast cannot model {what} (use fidelity exact)")
        if self.imu.noisy:
            raise FlightConfigError.at("imu", "fidelity fast cannot model IMU noise (use fidelity exact)")

    def _check_sensing(self) -> None:
        if self.sensing not in SENSING:
            raise FlightConfigError(f"sensing must be one of {', '.join(SENSING)}, got {_short(self.sensing)}", field="sensing")
        object.__setattr__(self, "camera_noise", check_number("camera_noise", self.camera_noise, minimum=0.0,
                                                              maximum=1.0))
        res = check_int("camera_resolution", self.camera_resolution, minimum=8)
        if res > MAX_CAMERA_RESOLUTION:
            raise FlightConfigError(f"camera_resolution must be <= {MAX_CAMERA_RESOLUTION}, got {res}",
                                    field="camera_resolution")
        object.__setattr__(self, "camera_resolution", res)
        if self.sensing != "camera":
            for name in ("camera_noise", "camera_resolution"):
                if getattr(self, name) != _DEFAULTS[name]:
                    raise FlightConfigError(f"{name} is only for sensing camera, not {self.sensing!r}", field=name)

    # ------------------------------------------------------------------ dicts
    def to_dict(self) -> dict:
        """Plain, JSON-compatible nested dicts (tuples become lists); the fidelity
        and sensing fields only when they differ from their defaults."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in _DEFAULTS and v == _DEFAULTS[f.name]:
                continue
            if dataclasses.is_dataclass(v):
                v = {g.name: _plain(getattr(v, g.name)) for g in fields(v)}
            out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, data: dict) -> FlightConfig:
        """The configuration from plain dicts as :meth:`to_dict` writes them.

        Missing keys take their defaults; an unknown key, a value of the wrong
        type or out of range is a :class:`FlightConfigError` naming the field.
        """
        if not isinstance(data, dict):
            raise FlightConfigError(f"flight config: expected a mapping, got {type(data).__name__}")
        _no_unknown(data, [f.name for f in fields(cls)], "")
        kw = dict(data)
        controller = kw.get("controller", "pid")
        nested = {"profile": Profile, "mocap": MocapConfig, "imu": ImuConfig, "projector": ProjectorConfig,
                  "loop": LoopConfig, "gust": Gust,
                  "gains": PidGains if controller == "pid" else LqrWeights}
        for name, sub in nested.items():
            value = kw.get(name)
            if value is None or dataclasses.is_dataclass(value):
                continue
            if not isinstance(value, dict):
                raise FlightConfigError(f"flight config: {name} must be a mapping, got {type(value).__name__}")
            _no_unknown(value, [f.name for f in fields(sub)], f"{name}.")
            try:
                kw[name] = sub(**value)
            except TypeError as exc:  # a required field missing (gust)
                raise FlightConfigError(f"flight config: {name}: {exc}") from None
        return cls(**kw)

    # ------------------------------------------------------------------ flat parameters
    #: The flat parameters of a campaign row and of ``quadlab simulate``'s options.
    PARAMETERS = ("controller", "projector", "noise", "dropout", "latency", "gust", "seed")
    #: Flat parameters a row carries only when its campaign has that axis.
    OPTIONAL_PARAMETERS = ("fidelity", "sensing")

    @classmethod
    def from_parameters(cls, *, controller: str = "pid", projector: str = "adversary", noise: float = 0.0005,
                        dropout: float = 0.0, latency: float = 0.0, gust: str | Gust | None = None, seed: int = 0,
                        observations=(), **changes) -> FlightConfig:
        """The configuration of a campaign row or of ``quadlab simulate``'s options.

        ``projector`` is a mode name (``observations`` for ``observe``),
        ``noise``, ``dropout`` and ``latency`` are the motion capture's, ``gust``
        is ``"start,duration,fx,fy"`` or None; ``changes`` are other fields
        of :class:`FlightConfig` (``max_time``, ``record``, ``profile``...).

        >>> c = FlightConfig.from_parameters(projector="random", noise=0.002, gust="28,1,0,0.3", seed=4)
        >>> c.mocap.noise_std, c.gust.force, c.seed
        (0.002, (0.0, 0.3, 0.0), 4)
        >>> c.parameters()["gust"]
        '28,1,0,0.3'
        """
        if isinstance(gust, str):
            gust = Gust.parse(gust)
        mocap = changes.pop("mocap", MocapConfig())
        mocap = dataclasses.replace(mocap, noise_std=noise, dropout=dropout, latency=latency)
        return cls(controller=controller, projector=ProjectorConfig(projector, tuple(observations)), mocap=mocap,
                   gust=gust, seed=seed, **changes)

    def parameters(self) -> dict:
        """The flat parameters (:attr:`PARAMETERS`, and :attr:`OPTIONAL_PARAMETERS`
        that differ from their defaults), the inverse of :meth:`from_parameters`."""
        out = {"controller": self.controller, "projector": self.projector.mode, "noise": self.mocap.noise_std,
               "dropout": self.mocap.dropout, "latency": self.mocap.latency,
               "gust": None if self.gust is None else self.gust.label(), "seed": self.seed}
        out.update({k: getattr(self, k) for k in self.OPTIONAL_PARAMETERS if getattr(self, k) != _DEFAULTS[k]})
        return out

    def replace(self, **changes) -> FlightConfig:
        """A copy with some fields changed (checked again)."""
        return dataclasses.replace(self, **changes)


#: Fields left out of :meth:`FlightConfig.to_dict` at these values (output compatibility).
_DEFAULTS = {"fidelity": "exact", "sensing": "projector", "camera_noise": 0.0, "camera_resolution": 64}
#: Largest camera image side (pixels).
MAX_CAMERA_RESOLUTION = 1024


def _plain(v):
    return list(v) if isinstance(v, tuple) else v


def _no_unknown(data: dict, known: list[str], prefix: str) -> None:
    for key in data:
        if key not in known:
            raise FlightConfigError(f"flight config: unknown field {prefix + str(key)!r} (known: {', '.join(known)})")
