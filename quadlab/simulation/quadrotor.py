"""The vehicle: Drake's QuadrotorPlant, a variant that takes an external force,
and the primitive geometry that shows it in meshcat.

State layout (Drake's ``QuadrotorPlant``): ``x, y, z, roll, pitch, yaw`` and
their time derivatives; world frame, z up; orientation
``R = Rz(yaw) Ry(pitch) Rx(roll)``.  Input: the four rotor "forces" ``u``
(rotor thrust ``kF u``); rotors in a "+" with 0 on +x, 1 on +y, 2 on -x,
3 on -y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.examples import QuadrotorPlant
from pydrake.geometry import (Box, Cylinder, FramePoseVector, GeometryFrame, GeometryInstance,
                              MakePhongIllustrationProperties, Sphere)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import BasicVector, LeafSystem

from quadlab.simulation import _kernels

__all__ = [
    "QuadrotorGeometrySource",
    "QuadrotorParameters",
    "QuadrotorWithDisturbance",
    "ThrustAcceleration",
    "add_thrust_acceleration",
    "quadrotor_parameters",
    "thrust_acceleration",
]


@dataclass(frozen=True)
class QuadrotorParameters:
    """Physical constants of a QuadrotorPlant (read from the plant, never assumed).

    Attributes: mass ``m`` (kg), arm length ``L`` (m), inertia ``I`` (3x3,
    kg m^2), force constant ``kF``, moment constant ``kM``, gravity ``g`` (m/s^2).
    """

    m: float
    L: float
    I: np.ndarray
    kF: float
    kM: float
    g: float

    @property
    def hover_input(self) -> float:
        """Per-rotor input that balances gravity."""
        return self.m * self.g / (4 * self.kF)

    @property
    def mixer(self) -> np.ndarray:
        """Matrix ``A`` with ``[thrust, Mx, My, Mz] = A u`` (as in QuadrotorPlant)."""
        kF, kM, L = self.kF, self.kM, self.L
        return np.array([
            [kF, kF, kF, kF],
            [0.0, L * kF, 0.0, -L * kF],
            [-L * kF, 0.0, L * kF, 0.0],
            [kM, -kM, kM, -kM],
        ])


def quadrotor_parameters(plant: QuadrotorPlant) -> QuadrotorParameters:
    """The constants of a Drake QuadrotorPlant."""
    return QuadrotorParameters(
        m=float(plant.m()), L=float(plant.length()), I=np.array(plant.inertia(), dtype=float),
        kF=float(plant.force_constant()), kM=float(plant.moment_constant()), g=float(plant.g()),
    )


class QuadrotorWithDisturbance(LeafSystem):
    """QuadrotorPlant's rigid-body dynamics plus an external force on the centre of mass.

    Drake's ``QuadrotorPlant`` has only the ``propeller_force`` input, so a wind
    gust cannot be applied to it.  This block reproduces its equations exactly
    (same state, same input, same constants, taken from a plant) and adds a
    world-frame force input: ``m xdd = R [0, 0, kF sum(u)] - m g e_z + f_ext``.
    The tests check that with zero force its derivatives equal QuadrotorPlant's.

    Input ports
    -----------
    propeller_force : 4-vector
    external_force : 3-vector (N, world frame)

    Output ports
    ------------
    state : 12-vector
    """

    def __init__(self, params: QuadrotorParameters):
        super().__init__()
        self.params = params
        I = np.array(params.I, dtype=float)
        self._I_rows = tuple(tuple(float(v) for v in row) for row in I)
        self._I_inv_rows = tuple(tuple(float(v) for v in row) for row in np.linalg.inv(I))
        self._u_port = self.DeclareVectorInputPort("propeller_force", 4)
        self._f_port = self.DeclareVectorInputPort("external_force", 3)
        self.DeclareContinuousState(12)
        self.DeclareVectorOutputPort("state", BasicVector(12), self._copy_state, {self.xc_ticket()})

    def _copy_state(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

    def DoCalcTimeDerivatives(self, context, derivatives):
        x = context.get_continuous_state_vector().CopyToVector()
        u = self._u_port.Eval(context)
        f_ext = self._f_port.Eval(context)
        derivatives.get_mutable_vector().SetFromVector(self.derivatives(x, u, f_ext))

    def derivatives(self, x, u, f_ext=(0.0, 0.0, 0.0)) -> np.ndarray:
        """State derivative for state ``x``, rotor input ``u`` and external force.

        Plain scalar arithmetic on purpose: it runs at every integrator stage
        and numpy calls on 3-vectors would dominate.
        """
        p = self.params
        r, pt, y = x[3], x[4], x[5]
        rd, pd, yd = x[9], x[10], x[11]
        sr, cr = math.sin(r), math.cos(r)
        sp, cp = math.sin(pt), math.cos(pt)
        sy, cy = math.sin(y), math.cos(y)
        # R = Rz(yaw) Ry(pitch) Rx(roll), by rows
        R = ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
             (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
             (-sp, cp * sr, cp * cr))
        kF, kM, L = p.kF, p.kM, p.L
        thrust = kF * (u[0] + u[1] + u[2] + u[3])
        M = (L * kF * (u[1] - u[3]), L * kF * (u[2] - u[0]), kM * (u[0] - u[1] + u[2] - u[3]))
        m = p.m
        acc = ((R[0][2] * thrust + f_ext[0]) / m, (R[1][2] * thrust + f_ext[1]) / m,
               (R[2][2] * thrust + f_ext[2]) / m - p.g)
        # angular velocity in the world from the roll-pitch-yaw rates, then in the body
        wN = (cy * cp * rd - sy * pd, sy * cp * rd + cy * pd, -sp * rd + yd)
        wB = tuple(R[0][k] * wN[0] + R[1][k] * wN[1] + R[2][k] * wN[2] for k in range(3))
        I, Iinv = self._I_rows, self._I_inv_rows
        Iw = tuple(I[k][0] * wB[0] + I[k][1] * wB[1] + I[k][2] * wB[2] for k in range(3))
        rhs = (M[0] - (wB[1] * Iw[2] - wB[2] * Iw[1]),
               M[1] - (wB[2] * Iw[0] - wB[0] * Iw[2]),
               M[2] - (wB[0] * Iw[1] - wB[1] * Iw[0]))
        aB = tuple(Iinv[k][0] * rhs[0] + Iinv[k][1] * rhs[1] + Iinv[k][2] * rhs[2] for k in range(3))
        aN = tuple(R[k][0] * aB[0] + R[k][1] * aB[1] + R[k][2] * aB[2] for k in range(3))
        # w_N = Rz(yaw) N(pitch) rpyDt, so rpyDDt = N^-1 Rz^T (alpha_N - d/dt(Rz N) rpyDt)
        b0 = aN[0] - ((-sy * cp * yd - cy * sp * pd) * rd - cy * yd * pd)
        b1 = aN[1] - ((cy * cp * yd - sy * sp * pd) * rd - sy * yd * pd)
        b2 = aN[2] + cp * pd * rd
        bz0, bz1 = cy * b0 + sy * b1, -sy * b0 + cy * b1
        return np.array([x[6], x[7], x[8], x[9], x[10], x[11], acc[0], acc[1], acc[2],
                         bz0 / cp, bz1, b2 + sp / cp * bz0])


class QuadrotorGeometrySource(LeafSystem):
    """Registers a quadrotor drawn from primitives with a SceneGraph and moves it.

    The body is a flat box and four arms (dark, or ``body_rgba``: a team's vehicle
    colour), the arms along +-x and +-y of length ``L``, a rotor disc at each arm end and
    a red marker on the front (+x) arm.

    Input ports
    -----------
    state : 12-vector (QuadrotorPlant layout)

    Output ports
    ------------
    geometry_pose : FramePoseVector (connect to ``scene_graph.get_source_pose_port``)
    """

    def __init__(self, scene_graph, params: QuadrotorParameters, name: str = "quadrotor", body_rgba=None):
        super().__init__()
        self._source_id = scene_graph.RegisterSource(name)
        self._frame_id = scene_graph.RegisterFrame(self._source_id, GeometryFrame(f"{name}_body"))
        L = params.L
        parts = [
            ("body", Box(0.5 * L, 0.5 * L, 0.04), RigidTransform(), body_rgba or (0.2, 0.2, 0.25, 1.0)),
            ("arm_x", Box(2 * L, 0.015, 0.01), RigidTransform(), body_rgba or (0.1, 0.1, 0.1, 1.0)),
            ("arm_y", Box(0.015, 2 * L, 0.01), RigidTransform(), body_rgba or (0.1, 0.1, 0.1, 1.0)),
            ("front", Sphere(0.02), RigidTransform([L * 0.6, 0.0, 0.02]), (0.9, 0.1, 0.1, 1.0)),
        ]
        for k, (dx, dy) in enumerate(((1, 0), (0, 1), (-1, 0), (0, -1))):
            parts.append((f"rotor_{k}", Cylinder(0.4 * L, 0.005), RigidTransform([dx * L, dy * L, 0.015]),
                          (0.9, 0.5, 0.1, 0.8) if k == 0 else (0.3, 0.3, 0.35, 0.8)))
        for part, shape, X_FG, rgba in parts:
            inst = GeometryInstance(X_FG, shape, f"{name}_{part}")
            inst.set_illustration_properties(MakePhongIllustrationProperties(np.array(rgba)))
            scene_graph.RegisterGeometry(self._source_id, self._frame_id, inst)
        self._state_port = self.DeclareVectorInputPort("state", 12)
        self.DeclareAbstractOutputPort("geometry_pose", lambda: _pose_value(), self._calc_pose)

    @property
    def source_id(self):
        return self._source_id

    @property
    def frame_id(self):
        """The body frame (an onboard camera's parent frame)."""
        return self._frame_id

    def _calc_pose(self, context, output):
        x = self._state_port.Eval(context)
        poses = output.get_mutable_value()
        poses.clear()
        poses.set_value(self._frame_id, RigidTransform(RollPitchYaw(x[3], x[4], x[5]), x[:3]))


def _pose_value():
    from pydrake.common.value import AbstractValue

    return AbstractValue.Make(FramePoseVector())


def add_thrust_acceleration(builder, params: QuadrotorParameters, name: str = "thrust_acceleration"):
    """:class:`ThrustAcceleration`'s equation as Drake's C++ ``SymbolicVectorSystem``
    (no Python call per evaluation) behind a ``Multiplexer`` of its two inputs.

    Returns ``(propeller_force input, attitude input, acceleration output)`` ports."""
    from pydrake.symbolic import MakeVectorVariable, cos, sin
    from pydrake.systems.primitives import Multiplexer, SymbolicVectorSystem

    w = MakeVectorVariable(10, "w")
    r, p, y = w[4], w[5], w[6]
    a = params.kF / params.m * (w[0] + w[1] + w[2] + w[3])
    out = [a * (cos(y) * sin(p) * cos(r) + sin(y) * sin(r)), a * (sin(y) * sin(p) * cos(r) - cos(y) * sin(r)),
           a * cos(p) * cos(r) - params.g]
    mux = builder.AddNamedSystem(f"{name}_inputs", Multiplexer([4, 6]))
    # a constant dummy continuous state: without one, Drake aborts when a diagram with
    # continuous state asks this system for its (empty) derivatives
    dummy = MakeVectorVariable(1, "s")
    block = builder.AddNamedSystem(name, SymbolicVectorSystem(state=dummy, input=w, dynamics=[0.0 * dummy[0]],
                                                              output=out))
    builder.Connect(mux.get_output_port(), block.get_input_port())
    return mux.get_input_port(0), mux.get_input_port(1), block.get_output_port()


class ThrustAcceleration(LeafSystem):
    """The acceleration a rotor command produces at the measured attitude.

    ``a = R(roll, pitch, yaw) [0, 0, kF sum(u)] / m - g e_z``: QuadrotorPlant's
    translational model without disturbances.  The position filter uses it as
    its known input, so it only has to estimate what the model does not know
    (gusts, attitude errors).

    Input ports
    -----------
    propeller_force : 4-vector, the rotor command being applied.
    attitude : 6-vector, roll, pitch, yaw and rates (IMU).

    Output ports
    ------------
    acceleration : 3-vector (m/s^2, world frame).
    """

    def __init__(self, params: QuadrotorParameters):
        super().__init__()
        self._k = params.kF / params.m
        self._g = params.g
        self._u_port = self.DeclareVectorInputPort("propeller_force", 4)
        self._att_port = self.DeclareVectorInputPort("attitude", 6)
        self.DeclareVectorOutputPort("acceleration", BasicVector(3), self._calc)

    def _calc(self, context, output):
        output.SetFromVector(thrust_acceleration(self._u_port.Eval(context), self._att_port.Eval(context),
                                                 self._k, self._g))


def thrust_acceleration(u, attitude, k: float, g: float) -> tuple[float, float, float]:
    """``R(roll, pitch, yaw) [0, 0, k sum(u)] - g e_z`` (``k = kF / m``): the world
    acceleration rotor command ``u`` gives at ``attitude`` (roll, pitch, yaw first),
    in plain floats (it runs at the filter's rate and at every estimate)."""
    u0, u1, u2, u3 = u.tolist() if hasattr(u, "tolist") else u
    r, p, y = attitude[:3].tolist() if hasattr(attitude, "tolist") else attitude[:3]
    return _kernels.thrust_acceleration(u0, u1, u2, u3, r, p, y, k, g)
