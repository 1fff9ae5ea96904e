"""Meshcat drawing of the mission: the map, region colours, plans and the flown trail.

The quadrotor itself is drawn by Drake's ``MeshcatVisualizer`` from the
SceneGraph geometry of :class:`~quadlab.simulation.quadrotor.QuadrotorGeometrySource`.
This module draws the rest:

* :func:`draw_environment`: boundary outline, regions as flat triangulated
  meshes, obstacles as prisms of their height (boxes for rectangles);
* :class:`RegionColorPainter`: colours each region by the property the
  projector currently shows;
* :class:`FlightPainter`: each commanded path as a line and the flown trail.

Each region is drawn once per property it may show, in that property's
colour, and only the copy of the property it currently shows is visible.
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

__all__ = ["FlightPainter", "RegionColorPainter", "draw_environment", "polygon_mesh"]

PREFIX = "/quadlab"
REGION_HEIGHT = 0.003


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


def draw_environment(meshcat, env, shown: dict[str, str] | None = None, prefix: str = PREFIX,
                     set_camera: bool = True) -> None:
    """Draw the static map: boundary, regions (coloured by ``shown``, default
    each region's first property), obstacles; hide the grid and look at the map."""
    shown = shown or {r.id: r.properties[0] for r in env.regions}
    meshcat.Delete(prefix)
    if set_camera:
        meshcat.SetProperty("/Grid", "visible", False)
        meshcat.SetProperty("/Axes", "visible", False)
        x0, y0, x1, y1 = env.boundary.bounds
        size = max(x1 - x0, y1 - y0)
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        # from the south and high enough that the obstacles hide no region, close
        # enough that the map fills the frame (meshcat's vertical field of view is 75 degrees)
        meshcat.SetCameraPose(np.array([cx, cy - 0.40 * size, 0.58 * size]), np.array([cx, cy, 0.0]))
    ring = np.asarray(env.boundary.exterior.coords)
    meshcat.SetLine(f"{prefix}/boundary", np.c_[ring, np.zeros(len(ring))].T, 3.0, Rgba(0.1, 0.1, 0.1, 1))
    V, F = polygon_mesh(env.boundary, -0.002)
    meshcat.SetTriangleMesh(f"{prefix}/floor", V, F, Rgba(0.95, 0.95, 0.95, 1.0))
    from quadlab.viz.plotting import property_colors

    colors = property_colors(env)             # the figures' colours, distinct for every property
    for r in env.regions:
        V, F = polygon_mesh(r.polygon, REGION_HEIGHT)
        for p in r.properties:
            path = region_path(r.id, p, prefix)
            meshcat.SetTriangleMesh(path, V, F, _rgba(colors[p]))
            meshcat.SetProperty(path, "visible", p == shown[r.id])
    for o in env.obstacles:
        V, F = prism_mesh(o.polygon, o.height)
        meshcat.SetTriangleMesh(f"{prefix}/obstacles/{o.id}", V, F, Rgba(0.35, 0.3, 0.25, 0.9))


class RegionColorPainter(LeafSystem):
    """Shows each region in meshcat in the colour of the property it shows.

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
    properties : n_regions-vector of indices into ``env.properties``.
    """

    def __init__(self, meshcat, env, *, recording: bool = False, rate: float = 32.0, prefix: str = PREFIX):
        super().__init__()
        self._meshcat, self._env, self._prefix = meshcat, env, prefix
        self._recording = recording
        self._props = env.properties
        self._painted: list[int] | None = None
        self._port = self.DeclareVectorInputPort("properties", len(env.regions))
        self.DeclarePeriodicPublishEvent(1.0 / rate, 0.0, self._publish)

    def _show(self, region, prop: str, visible: bool, t: float):
        path = region_path(region.id, prop, self._prefix)
        if self._recording:
            self._meshcat.SetProperty(path, "visible", visible, time_in_recording=t)
        else:
            self._meshcat.SetProperty(path, "visible", visible)

    def _publish(self, context):
        t = context.get_time()
        shown = [int(round(v)) for v in self._port.Eval(context)]
        if self._painted is None:
            for r, k in zip(self._env.regions, shown):
                for p in r.properties:
                    self._show(r, p, p == self._props[k], t)
        else:
            for r, old, new in zip(self._env.regions, self._painted, shown):
                if new != old:
                    self._show(r, self._props[old], False, t)
                    self._show(r, self._props[new], True, t)
        self._painted = shown


class FlightPainter(LeafSystem):
    """Draws each commanded path and the flown trail in meshcat.

    Input ports
    -----------
    plan : abstract FlightPlan (a new plan object is drawn once, as a line).
    state : 12-vector, the true plant state (its position is the trail).

    Call :meth:`flush` after the simulation to draw the end of the trail.
    """

    def __init__(self, meshcat, *, recording: bool = False, rate: float = 20.0, chunk: int = 20,
                 prefix: str = PREFIX, plan_rgba=Rgba(0.9, 0.4, 0.0, 1.0), trail_rgba=Rgba(0.1, 0.2, 0.9, 1.0)):
        super().__init__()
        self._meshcat, self._prefix, self._recording = meshcat, prefix, recording
        self._chunk = chunk
        self._plan_rgba, self._trail_rgba = plan_rgba, trail_rgba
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
        if len(self._trail) > self._chunk:
            self.flush(t)

    def flush(self, t: float):
        """Draw the trail points gathered since the last chunk."""
        if len(self._trail) < 2:
            return
        path = f"{self._prefix}/trail/{self._trails}"
        self._meshcat.SetLine(path, np.asarray(self._trail, dtype=float).T, 3.0, self._trail_rgba)
        self._appear(path, t)
        self._trails += 1
        self._trail = self._trail[-1:]
