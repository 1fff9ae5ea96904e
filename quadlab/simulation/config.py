"""Plain configuration records of the simulation (no Drake import here).

Every record validates itself on construction and raises :class:`ValueError`
with a one-line message naming the field, so bad input fails before a
simulation is built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["CONTROLLERS", "Gust", "ImuConfig", "LqrWeights", "MocapConfig", "PidGains", "check_number"]

#: The low-level controllers of the closed loop (``quadlab.simulation.control``).
CONTROLLERS = ("pid", "lqr")


def check_number(name: str, value, *, minimum: float | None = None, maximum: float | None = None,
                 strict: bool = False) -> float:
    """``value`` as a finite float within bounds, or a one-line ValueError.

    ``strict`` makes ``minimum`` exclusive.
    """
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if minimum is not None and (x <= minimum if strict else x < minimum):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {minimum:g}, got {x:g}")
    if maximum is not None and x > maximum:
        raise ValueError(f"{name} must be <= {maximum:g}, got {x:g}")
    return x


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
    seed : int
        Seed of the noise and dropout draws (deterministic runs).
    model : {'ca', 'cv'}
        Kalman filter motion model per axis, driven by the setpoint's
        acceleration as a known input: 'ca' adds a constant residual
        acceleration (white-noise jerk) to the state, 'cv' models the residual
        acceleration as white noise.
    process_noise : float or None
        Spectral density of the filter's white residual jerk ('ca', m^2/s^5) or
        acceleration ('cv', m^2/s^3); None picks 0.1 for 'ca', 0.003 for 'cv'.
    """

    rate: float = 120.0
    noise_std: float = 0.0005
    latency: float = 0.0
    dropout: float = 0.0
    seed: int = 0
    model: str = "ca"
    process_noise: float | None = None

    def __post_init__(self):
        check_number("mocap.rate", self.rate, minimum=1.0, maximum=10000.0)
        check_number("mocap.noise_std", self.noise_std, minimum=0.0, maximum=0.5)
        check_number("mocap.latency", self.latency, minimum=0.0, maximum=1.0)
        check_number("mocap.dropout", self.dropout, minimum=0.0, maximum=0.99)
        if self.model not in ("cv", "ca"):
            raise ValueError(f"mocap.model must be 'ca' or 'cv', got {self.model!r}")
        if self.process_noise is None:
            object.__setattr__(self, "process_noise", 0.1 if self.model == "ca" else 0.003)
        check_number("mocap.process_noise", self.process_noise, minimum=0.0, strict=True)
        if not isinstance(self.seed, int):
            raise ValueError(f"mocap.seed must be an int, got {self.seed!r}")

    @property
    def latency_samples(self) -> int:
        """The latency as a whole number of sample periods."""
        return int(round(self.latency * self.rate))


@dataclass(frozen=True)
class ImuConfig:
    """Simulated onboard IMU: the true roll/pitch/yaw and their rates plus
    optional Gaussian noise, redrawn at ``rate`` (Hz)."""

    angle_noise_std: float = 0.0  # rad
    rate_noise_std: float = 0.0  # rad/s
    rate: float = 200.0
    seed: int = 1

    def __post_init__(self):
        check_number("imu.angle_noise_std", self.angle_noise_std, minimum=0.0, maximum=0.2)
        check_number("imu.rate_noise_std", self.rate_noise_std, minimum=0.0, maximum=2.0)
        check_number("imu.rate", self.rate, minimum=1.0, maximum=10000.0)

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
        ``(fx, fy, fz)``.
    """

    start: float
    duration: float
    force: tuple[float, ...]

    def __post_init__(self):
        check_number("gust.start", self.start, minimum=0.0)
        check_number("gust.duration", self.duration, minimum=0.0, strict=True)
        f = tuple(self.force)
        if len(f) not in (2, 3):
            raise ValueError(f"gust.force must have 2 or 3 components, got {len(f)}")
        f = tuple(check_number(f"gust.force[{k}]", c, minimum=-1000.0, maximum=1000.0) for k, c in enumerate(f))
        object.__setattr__(self, "force", f + (0.0,) * (3 - len(f)))

    @property
    def end(self) -> float:
        return self.start + self.duration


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
            check_number(f"pid.{name}", getattr(self, name), minimum=0.0)
        check_number("pid.max_tilt", self.max_tilt, minimum=0.0, maximum=1.5, strict=True)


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
            check_number(f"lqr.{name}", getattr(self, name), minimum=0.0)
        check_number("lqr.input", self.input, minimum=0.0, strict=True)
