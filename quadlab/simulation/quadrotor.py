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

__all__ = [
    "QuadrotorGeometrySource",
    "QuadrotorParameters",
    "QuadrotorWithDisturbance",
    "quadrotor_parameters",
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
        self._I = np.array(params.I, dtype=float)
        self._I_inv = np.linalg.inv(self._I)
        self._mixer = params.mixer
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

    def derivatives(self, x: np.ndarray, u: np.ndarray, f_ext=(0.0, 0.0, 0.0)) -> np.ndarray:
        """State derivative for state ``x``, rotor input ``u`` and external force."""
        p = self.params
        r, pt, y = x[3], x[4], x[5]
        rd, pd, yd = x[9], x[10], x[11]
        R = RollPitchYaw(r, pt, y).ToRotationMatrix().matrix()
        thrust, *moment = self._mixer @ u
        acc = (R[:, 2] * thrust + np.asarray(f_ext, dtype=float)) / p.m
        acc[2] -= p.g
        # Angular velocity in the world (N) from the roll-pitch-yaw rates.
        sr, cr = math.sin(r), math.cos(r)
        sp, cp = math.sin(pt), math.cos(pt)
        sy, cy = math.sin(y), math.cos(y)
        w_N = np.array([cy * cp * rd - sy * pd, sy * cp * rd + cy * pd, -sp * rd + yd])
        w_B = R.T @ w_N
        alpha_B = self._I_inv @ (np.asarray(moment) - np.cross(w_B, self._I @ w_B))
        alpha_N = R @ alpha_B
        # w_N = Rz(y) N(p) rpyDt, so rpyDDt = N^-1 Rz^T (alpha_N - d/dt(Rz N) rpyDt).
        Mdot_rpyDt = np.array([
            (-sy * cp * yd - cy * sp * pd) * rd - cy * yd * pd,
            (cy * cp * yd - sy * sp * pd) * rd - sy * yd * pd,
            -cp * pd * rd,
        ])
        b = alpha_N - Mdot_rpyDt
        bz = np.array([cy * b[0] + sy * b[1], -sy * b[0] + cy * b[1], b[2]])
        rpy_dd = np.array([bz[0] / cp, bz[1], bz[2] + sp / cp * bz[0]])
        out = np.empty(12)
        out[:6] = x[6:]
        out[6:9] = acc
        out[9:] = rpy_dd
        return out


class QuadrotorGeometrySource(LeafSystem):
    """Registers a quadrotor drawn from primitives with a SceneGraph and moves it.

    The body is a flat box, four arms along +-x and +-y of length ``L``, a rotor
    disc at each arm end and a red marker on the front (+x) arm.

    Input ports
    -----------
    state : 12-vector (QuadrotorPlant layout)

    Output ports
    ------------
    geometry_pose : FramePoseVector (connect to ``scene_graph.get_source_pose_port``)
    """

    def __init__(self, scene_graph, params: QuadrotorParameters, name: str = "quadrotor"):
        super().__init__()
        self._source_id = scene_graph.RegisterSource(name)
        self._frame_id = scene_graph.RegisterFrame(self._source_id, GeometryFrame(f"{name}_body"))
        L = params.L
        parts = [
            ("body", Box(0.5 * L, 0.5 * L, 0.04), RigidTransform(), (0.2, 0.2, 0.25, 1.0)),
            ("arm_x", Box(2 * L, 0.015, 0.01), RigidTransform(), (0.1, 0.1, 0.1, 1.0)),
            ("arm_y", Box(0.015, 2 * L, 0.01), RigidTransform(), (0.1, 0.1, 0.1, 1.0)),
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

    def _calc_pose(self, context, output):
        x = self._state_port.Eval(context)
        poses = output.get_mutable_value()
        poses.clear()
        poses.set_value(self._frame_id, RigidTransform(RollPitchYaw(x[3], x[4], x[5]), x[:3]))


def _pose_value():
    from pydrake.common.value import AbstractValue

    return AbstractValue.Make(FramePoseVector())
