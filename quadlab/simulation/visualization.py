"""Meshcat drawing of the mission: the map, region colours, plans and the flown trail.

The quadrotor itself is drawn by Drake's ``MeshcatVisualizer`` from the
SceneGraph geometry of :class:`~quadlab.simulation.quadrotor.QuadrotorGeometrySource`.
This module draws the rest:

* :func:`draw_environment`: boundary outline, regions as flat triangulated
  meshes, obstacles as prisms of their height (boxes for rectangles);
* :class:`RegionColorPainter`: colours each region by the property the
  projector currently shows, once the vehicle has sensed it; before that a
  region that may show more than one property is drawn in the neutral
  :data:`~quadlab.viz.palette.NOT_SENSED` grey;
* :class:`FlightPainter`: each commanded path as a line, the flown trail, and
  the vehicle's ground track and shadow on the floor (from above at an angle
  a vehicle at 1 m height seems to fly beside the region it is over: the
  shadow shows where it is).

The colours are those of the figures (:mod:`quadlab.viz.palette`, one palette
for matplotlib, meshcat and the legends).  Each region is drawn once per
property it may show, in that property's colour, plus once unsensed, and only
the copy of what it currently shows is visible.
When meshcat is recording, every change is also written into the animation at
the simulation time as ``visible`` keys: a colour change is a sharp step (an
animated ``material.color`` would blend between keys and renders the colour
differently from the initial material), and new lines stay hidden until they
appear.
"""

from __future__ import annotations

import numpy as np
import shapely
from matplotlib.colors import to_rgb
from pydrake.common.value import AbstractValue
from pydrake.geometry import Rgba
from pydrake.systems.framework import LeafSystem

from quadlab.viz.palette import PLAN_COLOR, TRACK_COLOR, TRAIL_COLOR

__all__ = ["FlightPainter", "RegionColorPainter", "draw_environment", "polygon_mesh"]

PREFIX = "/quadlab"
REGION_HEIGHT = 0.003
#: The name of the copy of a region drawn before it is sensed.
UNSENSED = "_not_sensed"


def polygon_mesh(polygon, z: float = 0.0):
    """Triangulate a shapely polygon: vertices (3, n) at height ``z`` and faces (3, m)."""
    tris = shapely.get_parts(shapely.constrained_delaunay_triangles(polygon))
    verts: dict[tuple[float, float], int] = {}
    faces = []
    for tri in tris:
        ids = []
        for x, y in list(tri.exterior.coords)[:3]:
            ids.append(verts.setdefault((round(x, 9), round(y, 9)), len(verts)))
        faces.append(ids)
    V = np.array([[x, y, z] for x, y in verts], dtype=float).T
    F = np.array(faces, dtype=np.int32)
    a, b, c = V[:2, F[:, 0]], V[:2, F[:, 1]], V[:2, F[:, 2]]
    clockwise = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) < 0
    F[clockwise] = F[clockwise][:, ::-1]  # normals up
    return V, F.T


def prism_mesh(polygon, height: float):
    """A closed triangle mesh of ``polygon`` extruded from 0 to ``height``."""
    Vb, Fb = polygon_mesh(polygon, 0.0)
    n = Vb.shape[1]
    Vt = Vb.copy()
    Vt[2] = height
    faces = [Fb[::-1], Fb + n]
    ring = np.asarray(polygon.exterior.coords)[:-1]
    m = len(ring)
    side_v = np.concatenate([np.c_[ring, np.zeros(m)], np.c_[ring, np.full(m, height)]]).T
    k = np.arange(m)
    side_f = np.concatenate([np.stack([k, (k + 1) % m, (k + 1) % m + m]), np.stack([k, (k + 1) % m + m, k + m])], axis=1)
    V = np.concatenate([Vb, Vt, side_v], axis=1)
    F = np.concatenate([*faces, side_f + 2 * n], axis=1).astype(np.int32)
    return V, F


def _rgba(color, alpha: float = 1.0) -> Rgba:
    r, g, b = to_rgb(color)
    return Rgba(r, g, b, alpha)


def region_path(region_id: str, prop: str, prefix: str = PREFIX) -> str:
    """Meshcat path of the copy of a region drawn in the colour of ``prop``."""
    return f"{prefix}/regions/{region_id}/{prop}"


def sensed_from_start(env) -> dict[str, bool]:
    """Whether each region's property is known before it is sensed: only when it may show one property."""
    return {r.id: len(r.properties) == 1 for r in env.regions}


def camera_pose(env):
    """Meshcat's starting camera: its position and target, from the south and
    high above the map (so that a vehicle at 1 m appears close to the spot it
    is over) and close enough that the map fills the frame (meshcat's vertical
    field of view is 75 degrees)."""
    x0, y0, x1, y1 = env.boundary.bounds
    size = max(x1 - x0, y1 - y0)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    return np.array([cx, cy - 0.22 * size, 0.78 * size]), np.array([cx, cy + 0.02 * size, 0.0])


def draw_environment(meshcat, env, shown: dict[str, str] | None = None, prefix: str = PREFIX,
                     set_camera: bool = True) -> None:
    """Draw the static map: boundary, regions, obstacles; hide the grid and look at the map.

    ``shown`` maps region ids to the property each shows (default: none is
    sensed yet, so a region that may show several properties is drawn in the
    neutral :data:`~quadlab.viz.palette.NOT_SENSED` grey and one that may show
    only one in that property's colour)."""
    from quadlab.viz.palette import NOT_SENSED, property_colors

    known = sensed_from_start(env)
    shown = shown or {r.id: r.properties[0] if known[r.id] else UNSENSED for r in env.regions}
    meshcat.Delete(prefix)
    if set_camera:
        meshcat.SetProperty("/Grid", "visible", False)
        meshcat.SetProperty("/Axes", "visible", False)
        meshcat.SetCameraPose(*camera_pose(env))
    ring = np.asarray(env.boundary.exterior.coords)
    meshcat.SetLine(f"{prefix}/boundary", np.c_[ring, np.zeros(len(ring))].T, 3.0, Rgba(0.1, 0.1, 0.1, 1))
    V, F = polygon_mesh(env.boundary, -0.002)
    meshcat.SetTriangleMesh(f"{prefix}/floor", V, F, Rgba(0.97, 0.97, 0.97, 1.0))
    colors = {**property_colors(env), UNSENSED: NOT_SENSED}
    for r in env.regions:
        V, F = polygon_mesh(r.polygon, REGION_HEIGHT)
        ring = np.asarray(r.polygon.exterior.coords)
        meshcat.SetLine(f"{prefix}/outlines/{r.id}", np.c_[ring, np.full(len(ring), 2 * REGION_HEIGHT)].T, 2.0,
                        Rgba(0.2, 0.2, 0.2, 1))
        for p in (*r.properties, *(() if known[r.id] else (UNSENSED,))):
            path = region_path(r.id, p, prefix)
            meshcat.SetTriangleMesh(path, V, F, _rgba(colors[p]))
            meshcat.SetProperty(path, "visible", p == shown[r.id])
    for o in env.obstacles:
        V, F = prism_mesh(o.polygon, o.height)
        meshcat.SetTriangleMesh(f"{prefix}/obstacles/{o.id}", V, F, Rgba(0.35, 0.3, 0.25, 0.9))


class RegionColorPainter(LeafSystem):
    """Shows each region in meshcat in the colour of the property it shows,
    from the moment the vehicle has sensed it (before that, a region that may
    show several properties is "not yet sensed", in a neutral grey).

    Parameters
    ----------
    meshcat : pydrake.geometry.Meshcat
        With the map drawn by :func:`draw_environment`.
    env : Environment
    recording : bool
        Also write the changes into meshcat's recording.
    rate : float
        Publish rate (Hz).

    Input ports
    -----------
    properties : n_regions-vector of indices into ``env.properties`` (the projector's).
    sensing : 2-vector ``(region index or -1, visit number)`` (the supervisor's).
    acknowledged_visit : 1-vector, the last visit the projector has answered.
    A region counts as sensed once the projector has answered a visit to it;
    with ``sensing`` not connected every region counts as sensed.
    """

    def __init__(self, meshcat, env, *, recording: bool = False, rate: float = 32.0, prefix: str = PREFIX):
        super().__init__()
        self._meshcat, self._env, self._prefix = meshcat, env, prefix
        self._recording = recording
        self._props = env.properties
        self._known = sensed_from_start(env)
        self._painted: list[str] | None = None
        self._sensed: set[int] = set()
        self._port = self.DeclareVectorInputPort("properties", len(env.regions))
        self._sensing_port = self.DeclareVectorInputPort("sensing", 2)
        self._ack_port = self.DeclareVectorInputPort("acknowledged_visit", 1)
        self.DeclarePeriodicPublishEvent(1.0 / rate, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def _show(self, region, prop: str, visible: bool, t: float):
        path = region_path(region.id, prop, self._prefix)
        if self._recording:
            self._meshcat.SetProperty(path, "visible", visible, time_in_recording=t)
        else:
            self._meshcat.SetProperty(path, "visible", visible)

    def _wanted(self, context) -> list[str]:
        shown = [self._props[int(round(v))] for v in np.asarray(self._port.Eval(context))]
        if not self._sensing_port.HasValue(context):
            return shown
        region, visit = (float(v) for v in np.asarray(self._sensing_port.Eval(context)))
        if region >= 0 and self._ack_port.HasValue(context) and float(np.asarray(self._ack_port.Eval(context))[0]) >= visit:
            self._sensed.add(int(round(region)))
        return [p if self._known[r.id] or i in self._sensed else UNSENSED
                for i, (r, p) in enumerate(zip(self._env.regions, shown))]

    def _publish(self, context):
        t = context.get_time()
        wanted = self._wanted(context)
        if self._painted is None:
            for r, w in zip(self._env.regions, wanted):
                for p in (*r.properties, *(() if self._known[r.id] else (UNSENSED,))):
                    self._show(r, p, p == w, t)
        else:
            for r, old, new in zip(self._env.regions, self._painted, wanted):
                if new != old:
                    self._show(r, old, False, t)
                    self._show(r, new, True, t)
        self._painted = wanted


class FlightPainter(LeafSystem):
    """Draws each commanded path and the flown trail in meshcat.

    Input ports
    -----------
    plan : abstract FlightPlan (a new plan object is drawn once, as a line).
    state : 12-vector, the true plant state (its position is the trail).

    Call :meth:`flush` after the simulation to draw the end of the trail.
    """

    def __init__(self, meshcat, *, recording: bool = False, rate: float = 20.0, chunk: int = 20,
                 prefix: str = PREFIX, plan_rgba=None, trail_rgba=None, shadow: bool = True):
        super().__init__()
        self._meshcat, self._prefix, self._recording = meshcat, prefix, recording
        self._chunk = chunk
        self._plan_rgba = plan_rgba or _rgba(PLAN_COLOR)
        self._trail_rgba = trail_rgba or _rgba(TRAIL_COLOR)
        self._shadow = shadow
        if shadow:
            from pydrake.geometry import Cylinder

            # the vehicle's shadow: a dark disc on the floor under it, moved with it
            meshcat.SetObject(f"{prefix}/shadow", Cylinder(0.12, 0.002), Rgba(0.1, 0.1, 0.1, 0.45))
        self._last_plan = None
        self._plans = 0
        self._trail: list[tuple[float, float, float]] = []
        self._trails = 0
        from quadlab.simulation.trajectory import hold_plan

        self._plan_port = self.DeclareAbstractInputPort("plan", AbstractValue.Make(hold_plan((0, 0, 0))))
        self._state_port = self.DeclareVectorInputPort("state", 12)
        self.DeclarePeriodicPublishEvent(1.0 / rate, 0.0, self._publish)

    def _appear(self, path: str, t: float):
        if self._recording:
            self._meshcat.SetProperty(path, "visible", False, time_in_recording=0.0)
            self._meshcat.SetProperty(path, "visible", True, time_in_recording=t)

    def _publish(self, context):
        t = context.get_time()
        plan = self._plan_port.Eval(context)
        if plan is not self._last_plan:
            self._last_plan = plan
            if len(plan.waypoints) > 1:
                path = f"{self._prefix}/plans/{self._plans}"
                self._meshcat.SetLine(path, np.asarray(plan.waypoints, dtype=float).T, 4.0, self._plan_rgba)
                self._appear(path, t)
                self._plans += 1
        x = self._state_port.Eval(context)
        self._trail.append((x[0], x[1], x[2]))
        if self._shadow:
            from pydrake.math import RigidTransform

            pose = RigidTransform([x[0], x[1], 2.5 * REGION_HEIGHT])
            if self._recording:
                self._meshcat.SetTransform(f"{self._prefix}/shadow", pose, time_in_recording=t)
            else:
                self._meshcat.SetTransform(f"{self._prefix}/shadow", pose)
        if len(self._trail) > self._chunk:
            self.flush(t)

    def flush(self, t: float):
        """Draw the trail points gathered since the last chunk."""
        if len(self._trail) < 2:
            return
        path = f"{self._prefix}/trail/{self._trails}"
        pts = np.asarray(self._trail, dtype=float).T
        self._meshcat.SetLine(path, pts, 3.0, self._trail_rgba)
        self._appear(path, t)
        if self._shadow:                       # the ground track: the trail projected on the floor
            track = f"{self._prefix}/track/{self._trails}"
            self._meshcat.SetLine(track, np.vstack([pts[:2], np.full(pts.shape[1], 2 * REGION_HEIGHT)]), 2.0,
                                  _rgba(TRACK_COLOR))
            self._appear(track, t)
        self._trails += 1
        self._trail = self._trail[-1:]
