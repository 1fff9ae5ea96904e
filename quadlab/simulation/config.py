"""Plain configuration records of the simulation (no Drake import here).

Every record is a frozen dataclass that validates itself on construction and
raises :class:`FlightConfigError` (an :class:`~quadlab.errors.InputError`)
with a one-line message naming the field, so bad input fails before a
simulation is built.  :class:`FlightConfig` holds a flight's whole
configuration and serialises to and from plain dicts (JSON-compatible), see
:mod:`quadlab.simulation.flight_config`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quadlab.errors import FlightConfigError
from quadlab.io.reading import show as _short

__all__ = ["FlightConfigError", "Gust", "ImuConfig", "LqrWeights", "MocapConfig", "PidGains", "check_number",
           "check_profile", "MAX_SPEED", "MAX_ACCELERATION"]

#: Upper limits above which a speed or acceleration is taken as a mistake
#: (a small indoor quadrotor tilting by about 27 degrees at 5 m/s^2).
MAX_SPEED = 5.0
MAX_ACCELERATION = 5.0



def check_number(name: str, value, *, minimum: float | None = None, maximum: float | None = None,
                 strict: bool = False) -> float:
    """``value`` as a finite float within bounds, or a one-line :class:`FlightConfigError`.

    ``strict`` makes ``minimum`` exclusive.

    Examples
    --------
    >>> check_number("speed", "0.5", minimum=0.0)
    0.5
    >>> check_number("speed", -1, minimum=0.0)
    Traceback (most recent call last):
    ...
    quadlab.errors.FlightConfigError: speed must be >= 0, got -1
    """
    if isinstance(value, bool):
        raise FlightConfigError(f"{name} must be a number, got {value!r}", field=name)
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise FlightConfigError(f"{name} must be a number, got {_short(value)}", field=name) from None
    if not math.isfinite(x):
        raise FlightConfigError(f"{name} must be finite, got {_short(value)}", field=name)
    if minimum is not None and (x <= minimum if strict else x < minimum):
        raise FlightConfigError(f"{name} must be {'>' if strict else '>='} {minimum:g}, got {x:g}", field=name)
    if maximum is not None and x > maximum:
        raise FlightConfigError(f"{name} must be <= {maximum:g}, got {x:g}", field=name)
    return x


def check_int(name: str, value, *, minimum: int = 0) -> int:
    """``value`` as an int (not a bool, not a float) of at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int):
        try:
            import numpy as np

            if isinstance(value, np.integer):
                value = int(value)
            else:
                raise TypeError
        except TypeError:
            raise FlightConfigError(f"{name} must be an integer, got {_short(value)}", field=name) from None
    if value < minimum:
        raise FlightConfigError(f"{name} must be >= {minimum}, got {value}", field=name)
    return int(value)


def check_profile(speed: float, acceleration: float, what: str = "cruise") -> tuple[float, float]:
    """Validate a speed and an acceleration bound (positive, finite, not absurd)."""
    v = check_number(f"{what}_speed", speed, minimum=0.0, maximum=MAX_SPEED, strict=True)
    a = check_number("max_acceleration", acceleration, minimum=0.0, maximum=MAX_ACCELERATION, strict=True)
    return v, a


def _set_float(obj, prefix: str, name: str, **bounds) -> None:
    """Check ``obj.name`` and store it back as a float (frozen dataclasses)."""
    object.__setattr__(obj, name, check_number(f"{prefix}.{name}", getattr(obj, name), **bounds))


@dataclass(frozen=True)
class MocapConfig:
    """Motion capture and position estimator settings.

    Attributes
    ----------
    rate : float
        Sampling rate of the motion capture system (Hz).
    noise_std : float
        Standard deviation of the Gaussian position noise on every axis (m).
    latency : float
        Delay between taking a sample and delivering it (s); rounded to a whole
        number of sample periods.  Samples carry the time they were taken and
        the filter predicts them forward.
    dropout : float
        Probability that a sample is lost; the last delivered sample is then
        held and the filter skips the update.
    model : {'ca', 'cv'}
        Kalman filter motion model per axis, driven by the setpoint's
        acceleration as a known input: 'ca' adds a constant residual
        acceleration (white-noise jerk) to the state, 'cv' models the residual
        acceleration as white noise.
    process_noise : float or None
        Spectral density of the filter's white residual jerk ('ca', m^2/s^5) or
        acceleration ('cv', m^2/s^3); None picks 0.1 for 'ca', 0.003 for 'cv'.

    The noise and dropout draws come from the flight's seed
    (:attr:`FlightConfig.seed`).
    """

    rate: float = 120.0
    noise_std: float = 0.0005
    latency: float = 0.0
    dropout: float = 0.0
    model: str = "ca"
    process_noise: float | None = None

    def __post_init__(self):
        _set_float(self, "mocap", "rate", minimum=1.0, maximum=10000.0)
        _set_float(self, "mocap", "noise_std", minimum=0.0, maximum=0.5)
        _set_float(self, "mocap", "latency", minimum=0.0, maximum=1.0)
        _set_float(self, "mocap", "dropout", minimum=0.0, maximum=0.99)
        if self.model not in ("cv", "ca"):
            raise FlightConfigError(f"mocap.model must be 'ca' or 'cv', got {_short(self.model)}")
        if self.process_noise is None:
            object.__setattr__(self, "process_noise", 0.1 if self.model == "ca" else 0.003)
        _set_float(self, "mocap", "process_noise", minimum=0.0, strict=True)

    @property
    def latency_samples(self) -> int:
        """The latency as a whole number of sample periods."""
        return int(round(self.latency * self.rate))


@dataclass(frozen=True)
class ImuConfig:
    """Simulated onboard IMU: the true roll/pitch/yaw and their rates plus
    optional Gaussian noise, redrawn at ``rate`` (Hz) from the flight's seed."""

    angle_noise_std: float = 0.0  # rad
    rate_noise_std: float = 0.0  # rad/s
    rate: float = 200.0

    def __post_init__(self):
        _set_float(self, "imu", "angle_noise_std", minimum=0.0, maximum=0.2)
        _set_float(self, "imu", "rate_noise_std", minimum=0.0, maximum=2.0)
        _set_float(self, "imu", "rate", minimum=1.0, maximum=10000.0)

    @property
    def noisy(self) -> bool:
        return self.angle_noise_std > 0 or self.rate_noise_std > 0


@dataclass(frozen=True)
class Gust:
    """A wind gust: a constant force on the centre of mass during
    ``[start, start + duration)``.

    Attributes
    ----------
    start : float
        Simulation time the gust begins (s).
    duration : float
        Length of the pulse (s).
    force : tuple of float
        World-frame force (N), ``(fx, fy)`` for a horizontal gust or
        ``(fx, fy, fz)``; stored with three components.
    """

    start: float
    duration: float
    force: tuple[float, ...]

    def __post_init__(self):
        _set_float(self, "gust", "start", minimum=0.0, maximum=36000.0)
        _set_float(self, "gust", "duration", minimum=0.0, maximum=36000.0, strict=True)
        try:
            f = tuple(self.force)
        except TypeError:
            raise FlightConfigError(f"gust.force must be a list of 2 or 3 numbers, got {_short(self.force)}") from None
        if len(f) not in (2, 3):
            raise FlightConfigError(f"gust.force must have 2 or 3 components, got {len(f)}")
        f = tuple(check_number(f"gust.force[{k}]", c, minimum=-1000.0, maximum=1000.0) for k, c in enumerate(f))
        object.__setattr__(self, "force", f + (0.0,) * (3 - len(f)))

    @property
    def end(self) -> float:
        return self.start + self.duration

    @classmethod
    def parse(cls, text: str, where: str = "gust") -> Gust:
        """A horizontal gust from ``"START,DURATION,FX,FY"`` (the command's and the
        campaign table's form).

        >>> Gust.parse("28,1,0,0.3")
        Gust(start=28.0, duration=1.0, force=(0.0, 0.3, 0.0))
        """
        try:
            vals = [float(v) for v in str(text).split(",")]
        except ValueError:
            vals = []
        if len(vals) != 4:
            raise FlightConfigError.at(where, f"expected START,DURATION,FX,FY, got {_short(text)}")
        try:
            return cls(vals[0], vals[1], (vals[2], vals[3]))
        except FlightConfigError as exc:
            raise FlightConfigError.at(where, str(exc)) from None

    def label(self) -> str:
        """``"start,duration,fx,fy"`` (the inverse of :meth:`parse` for a horizontal gust)."""
        return ",".join(f"{v:g}" for v in (self.start, self.duration, *self.force[:2])) + (
            f",{self.force[2]:g}" if self.force[2] else "")


@dataclass(frozen=True)
class PidGains:
    """Gains of the nested PID position / PD attitude controller.

    Position loop per axis (horizontal ``xy``, vertical ``z``): desired
    acceleration ``a = a_ff + kp e + kd de + ki int(e)``; the integral is clamped
    to ``integral_limit`` (m s).  Attitude loop: desired angular acceleration
    ``kp_att (angle_d - angle) - kd_att rate`` for roll/pitch, ``kp_yaw``,
    ``kd_yaw`` for yaw.
    """

    kp_xy: float = 12.0
    kd_xy: float = 6.0
    ki_xy: float = 4.0
    kp_z: float = 12.0
    kd_z: float = 6.0
    ki_z: float = 4.0
    integral_limit: float = 0.5
    kp_att: float = 900.0
    kd_att: float = 50.0
    kp_yaw: float = 100.0
    kd_yaw: float = 20.0
    max_tilt: float = 0.6  # rad

    def __post_init__(self):
        for name in ("kp_xy", "kd_xy", "ki_xy", "kp_z", "kd_z", "ki_z", "integral_limit", "kp_att", "kd_att",
                     "kp_yaw", "kd_yaw"):
            _set_float(self, "gains", name, minimum=0.0)
        _set_float(self, "gains", "max_tilt", minimum=0.0, maximum=1.5, strict=True)


@dataclass(frozen=True)
class LqrWeights:
    """Diagonal LQR weights on the hover-linearised quadrotor: position,
    attitude, velocity, attitude rate errors and rotor forces."""

    position: float = 100.0
    attitude: float = 10.0
    velocity: float = 10.0
    rate: float = 1.0
    input: float = 1.0

    def __post_init__(self):
        for name in ("position", "attitude", "velocity", "rate"):
            _set_float(self, "gains", name, minimum=0.0)
        _set_float(self, "gains", "input", minimum=0.0, strict=True)
