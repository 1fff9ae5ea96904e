"""The onboard camera (``sensing: camera``): floor tiles, a downward RgbdSensor and a colour classifier.

* :class:`FloorTiles` registers one thin tile per (region, property) with the
  SceneGraph, each on its own frame, coloured in the property's colour (a
  perception role only: meshcat does not draw them).  The tile of the property
  a region shows lies on the floor at the region's centre; the others are
  posed far below, out of the camera's clipping range (Drake refuses to change
  a geometry's perception properties during a simulation).  A tile is the
  square inscribed in the largest circle about the centre that fits in the
  region, so it never overlaps another region.
* :func:`add_camera` puts Drake's ``RgbdSensor`` (``RenderEngineVtk``, headless
  EGL with Mesa's software renderer) on the quadrotor's body frame, looking
  down; its field of view is chosen so that, over a region's centre at the
  flight altitude, it sees the middle half of the smallest tile.  Images are
  pulled: a frame is rendered only when the supervisor senses.
* :class:`CameraRig` is that camera in a diagram of its own (SceneGraph, the
  tiles, the vehicle's body frame), and :class:`OnboardCamera` the flight
  loop's block whose ``frame`` output renders it at the vehicle's state and the
  projector's properties when the supervisor pulls a frame.  Kept out of the
  flight's diagram, the scene costs nothing between frames: inside it, every
  integrator stage would notify the SceneGraph's and the sensor's caches of the
  state change (measured: about 25 % of a fast flight's time).
* :class:`ColorClassifier` names the property a frame shows: every pixel votes
  for the nearest palette colour in CIELAB; the reading is the region's
  property with the most votes; its confidence is its share of the votes
  minus the largest share of any other colour (in [-1, 1]).
* :class:`CameraReader` adds the configured pixel noise to a frame (seeded by
  the flight's seed, the visit and the attempt), classifies it and keeps the
  frames for the notebooks.  A reading below :data:`CONFIDENCE_THRESHOLD` is
  refused and the supervisor senses again, up to :data:`MAX_ATTEMPTS` frames
  per visit; a confident misreading is passed on, as a real camera would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, FramePoseVector, GeometryFrame, GeometryInstance, PerceptionProperties, RenderLabel, Rgba
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

__all__ = ["CONFIDENCE_THRESHOLD", "MAX_ATTEMPTS", "CameraReader", "CameraRig", "ColorClassifier", "FloorTiles",
           "OnboardCamera", "Reading", "add_camera", "palette", "srgb_to_lab"]

#: A reading whose confidence is below this is refused (the vehicle senses again).
CONFIDENCE_THRESHOLD = 0.2
#: Most frames taken at one visit; the last one's reading is passed on.
MAX_ATTEMPTS = 4
#: Random stream of the camera noise (see :mod:`quadlab.simulation.sensing`).
CAMERA_STREAM = 4
#: Where hidden tiles are posed (m below the floor; beyond the far clipping plane).
HIDDEN_DEPTH = 100.0
#: Fraction of the smallest tile's half side the camera sees at the flight altitude.
VIEW_FRACTION = 0.5


def palette(env) -> dict[str, np.ndarray]:
    """The sRGB colour (3 floats in [0, 1]) of every property: the figures' colours
    (``quadlab.viz.plotting.property_colors``: the file's, distinct for every property)."""
    from matplotlib.colors import to_rgb

    from quadlab.viz.plotting import property_colors

    return {p: np.array(to_rgb(c), dtype=float) for p, c in property_colors(env).items()}


def srgb_to_lab(rgb) -> np.ndarray:
    """CIELAB (D65) of sRGB colours in [0, 1], shape ``(..., 3)``."""
    c = np.asarray(rgb, dtype=float)
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    M = np.array([[0.4124564, 0.3575761, 0.1804375], [0.2126729, 0.7151522, 0.0721750],
                  [0.0193339, 0.1191920, 0.9503041]])
    xyz = linear @ M.T / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], axis=-1)


@dataclass(frozen=True)
class Reading:
    """What the camera made of one frame: the property read, its confidence and
    whether it was refused (below the threshold)."""

    prop: str
    confidence: float
    refused: bool


class ColorClassifier:
    """Nearest palette colour in CIELAB, pixel by pixel; the margin of the vote as confidence.

    Parameters
    ----------
    colors : dict property -> sRGB (3 floats in [0, 1]), e.g. :func:`palette`.
    threshold : float
        Readings with a lower confidence are refused.
    """

    def __init__(self, colors: dict[str, np.ndarray], threshold: float = CONFIDENCE_THRESHOLD):
        self.props = list(colors)
        self._lab = srgb_to_lab(np.array([colors[p] for p in self.props]))
        self.threshold = float(threshold)

    def votes(self, image) -> np.ndarray:
        """Share of the pixels (h, w, 3 floats in [0, 1]) nearest to each palette colour.

        A frame of 8-bit colours (every value ``k / 255``, as rendered without noise)
        has few distinct colours: each is classified once and counted."""
        px = np.asarray(image, dtype=float).reshape(-1, 3)
        q = np.rint(px * 255.0)
        if len(px) > 64 and np.array_equal(q / 255.0, px):
            keys = (q[:, 0] * 65536.0 + q[:, 1] * 256.0 + q[:, 2]).astype(np.int64)
            unique, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
            weights = np.bincount(inverse, minlength=len(unique))
            return np.bincount(self._nearest(px[first]), weights=weights,
                               minlength=len(self.props)) / len(px)
        nearest = self._nearest(px)
        return np.bincount(nearest, minlength=len(self.props)) / max(len(nearest), 1)

    def _nearest(self, px) -> np.ndarray:
        """Index of the nearest palette colour (CIELAB) of each sRGB row of ``px``."""
        lab = srgb_to_lab(px)
        return np.argmin(((lab[:, None, :] - self._lab[None]) ** 2).sum(axis=2), axis=1)

    def classify(self, image, allowed=None) -> Reading:
        """The property among ``allowed`` (default: every one) with the most votes."""
        share = self.votes(image)
        allowed = self.props if allowed is None else list(allowed)
        index = [self.props.index(p) for p in allowed]
        best = index[int(np.argmax(share[index]))]
        others = np.delete(share, best)
        confidence = float(share[best] - (others.max() if len(others) else 0.0))
        return Reading(self.props[best], confidence, confidence < self.threshold)


class CameraReader:
    """Noise, classification and the record of every frame of a flight.

    ``frames`` holds ``(time, region, noisy image (h, w, 3) uint8, Reading, shown)``
    for every frame taken.
    """

    def __init__(self, env, noise: float = 0.0, seed: int = 0, threshold: float = CONFIDENCE_THRESHOLD):
        self.env = env
        self.noise = float(noise)
        self.seed = int(seed)
        self.classifier = ColorClassifier(palette(env), threshold)
        self.frames: list = []

    def read(self, t: float, region: str, image, visit: int, attempt: int, shown: str) -> Reading:
        """Classify a frame (``ImageRgba8U`` or an (h, w, 3|4) uint8 array) taken over ``region``."""
        rgb = np.asarray(getattr(image, "data", image))[:, :, :3].astype(float) / 255.0
        if self.noise > 0:
            rng = np.random.default_rng([self.seed, CAMERA_STREAM, visit, attempt])
            rgb = np.clip(rgb + rng.normal(0.0, self.noise, rgb.shape), 0.0, 1.0)
        reading = self.classifier.classify(rgb, self.env.region(region).properties)
        self.frames.append((float(t), region, np.round(rgb * 255).astype(np.uint8), reading, shown))
        return reading


# --------------------------------------------------------------------------- geometry


def _tiles(env) -> dict[str, tuple[tuple[float, float], float]]:
    """Region -> (centre, half side) of its tile."""
    from shapely.geometry import Point

    out = {}
    for r in env.regions:
        c = Point(r.center)
        inradius = r.polygon.exterior.distance(c) if r.polygon.contains(c) else 0.0
        out[r.id] = (tuple(r.center), max(inradius, 1e-3) / math.sqrt(2))
    return out


def field_of_view(env, altitude: float) -> float:
    """The camera's vertical field of view (rad): the middle :data:`VIEW_FRACTION` of
    the smallest tile at ``altitude``."""
    half = VIEW_FRACTION * min(h for _, h in _tiles(env).values())
    return 2.0 * math.atan(half / altitude)


class FloorTiles(LeafSystem):
    """One tile per (region, property); the shown one on the floor, the others far below.

    Input ports
    -----------
    properties : n_regions-vector from the projector (index into ``env.properties``).

    Output ports
    ------------
    geometry_pose : FramePoseVector (to ``scene_graph.get_source_pose_port``).
    """

    def __init__(self, scene_graph, env):
        super().__init__()
        self._source_id = scene_graph.RegisterSource("floor_tiles")
        colors = palette(env)
        self._frames = []  # (region index, property index, frame id, centre)
        label = 1
        for k, r in enumerate(env.regions):
            centre, half = _tiles(env)[r.id]
            for p in r.properties:
                frame = scene_graph.RegisterFrame(self._source_id, GeometryFrame(f"tile_{r.id}_{p}"))
                inst = GeometryInstance(RigidTransform([0, 0, -0.001]), Box(2 * half, 2 * half, 0.002),
                                        f"tile_{r.id}_{p}")
                props = PerceptionProperties()
                props.AddProperty("phong", "diffuse", Rgba(*colors[p], 1.0))
                props.AddProperty("label", "id", RenderLabel(label))
                label += 1
                inst.set_perception_properties(props)
                scene_graph.RegisterGeometry(self._source_id, frame, inst)
                self._frames.append((k, env.properties.index(p), frame, centre))
        self._shown_port = self.DeclareVectorInputPort("properties", len(env.regions))
        self.DeclareAbstractOutputPort("geometry_pose", lambda: AbstractValue.Make(FramePoseVector()),
                                       self._calc_pose)

    @property
    def source_id(self):
        return self._source_id

    def _calc_pose(self, context, output):
        shown = self._shown_port.Eval(context)
        poses = output.get_mutable_value()
        poses.clear()
        for k, p, frame, (x, y) in self._frames:
            z = 0.0 if int(round(shown[k])) == p else -HIDDEN_DEPTH
            poses.set_value(frame, RigidTransform([x, y, z]))


def add_camera(builder, scene_graph, body_frame_id, env, projector_properties, altitude: float, resolution: int):
    """Floor tiles following ``projector_properties`` and a downward ``RgbdSensor`` on
    ``body_frame_id``; returns the sensor (its ``color_image_output_port()`` renders)."""
    from pydrake.geometry import (ClippingRange, ColorRenderCamera, DepthRange, DepthRenderCamera,
                                  MakeRenderEngineVtk, RenderCameraCore, RenderEngineVtkParams)
    from pydrake.math import RollPitchYaw
    from pydrake.systems.sensors import CameraInfo, RgbdSensor

    scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    tiles = builder.AddNamedSystem("floor_tiles", FloorTiles(scene_graph, env))
    builder.Connect(projector_properties, tiles.get_input_port())
    builder.Connect(tiles.get_output_port(), scene_graph.get_source_pose_port(tiles.source_id))
    far = 2.0 * altitude + 1.0
    core = RenderCameraCore("vtk", CameraInfo(resolution, resolution, field_of_view(env, altitude)),
                            ClippingRange(0.05, far), RigidTransform())
    sensor = RgbdSensor(body_frame_id, RigidTransform(RollPitchYaw(math.pi, 0.0, 0.0), [0.0, 0.0, -0.03]),
                        ColorRenderCamera(core, False), DepthRenderCamera(core, DepthRange(0.05, far)))
    sensor = builder.AddNamedSystem("camera", sensor)
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    return sensor


class CameraRig:
    """The onboard camera in a diagram of its own, rendered on demand.

    A SceneGraph with the floor tiles (:class:`FloorTiles`), the quadrotor's body
    frame (:class:`~quadlab.simulation.quadrotor.QuadrotorGeometrySource`) and the
    downward sensor of :func:`add_camera`; :meth:`render` poses the body and the
    tiles and renders one colour frame.

    Parameters
    ----------
    env : Environment
    params : QuadrotorParameters
    altitude : float
        The flight altitude (the field of view is chosen for it).
    resolution : int
        Image side (pixels).
    """

    def __init__(self, env, params, altitude: float, resolution: int):
        from pydrake.geometry import SceneGraph
        from pydrake.systems.framework import DiagramBuilder
        from pydrake.systems.primitives import PassThrough

        from quadlab.simulation.quadrotor import QuadrotorGeometrySource

        builder = DiagramBuilder()
        scene_graph = builder.AddSystem(SceneGraph())
        geometry = builder.AddNamedSystem("quadrotor_geometry", QuadrotorGeometrySource(scene_graph, params))
        builder.Connect(geometry.get_output_port(), scene_graph.get_source_pose_port(geometry.source_id))
        shown = builder.AddNamedSystem("properties", PassThrough(len(env.regions)))
        self.sensor = add_camera(builder, scene_graph, geometry.frame_id, env, shown.get_output_port(), altitude,
                                 resolution)
        self._state_in = builder.ExportInput(geometry.get_input_port(), "state")
        self._shown_in = builder.ExportInput(shown.get_input_port(), "properties")
        self._frame_out = builder.ExportOutput(self.sensor.color_image_output_port(), "frame")
        self.diagram = builder.Build()
        self.diagram.set_name("camera_rig")
        self.context = self.diagram.CreateDefaultContext()

    def render(self, state, shown):
        """The colour frame (``ImageRgba8U``) with the vehicle at ``state`` (12-vector) over
        the tiles of ``shown`` (the projector's properties)."""
        d, c = self.diagram, self.context
        d.get_input_port(self._state_in).FixValue(c, np.asarray(state, dtype=float))
        d.get_input_port(self._shown_in).FixValue(c, np.asarray(shown, dtype=float))
        return d.get_output_port(self._frame_out).Eval(c)


class OnboardCamera(LeafSystem):
    """The flight loop's camera block: a :class:`CameraRig` behind an output port.

    Input ports
    -----------
    state : 12-vector, the vehicle's true state (the camera's pose).
    properties : n_regions-vector from the projector.

    Output ports
    ------------
    frame : ImageRgba8U, rendered when evaluated (the supervisor pulls it when it senses).
    """

    def __init__(self, env, params, altitude: float, resolution: int):
        super().__init__()
        from pydrake.systems.sensors import ImageRgba8U

        self.rig = CameraRig(env, params, altitude, resolution)
        self._state_port = self.DeclareVectorInputPort("state", 12)
        self._shown_port = self.DeclareVectorInputPort("properties", len(env.regions))
        self._frame = self.DeclareAbstractOutputPort(
            "frame", lambda: AbstractValue.Make(ImageRgba8U(resolution, resolution)), self._render,
            {self._state_port.ticket(), self._shown_port.ticket()})

    def color_image_output_port(self):
        """The ``frame`` port (named as ``RgbdSensor``'s: evaluating it renders)."""
        return self._frame

    def _render(self, context, output):
        output.set_value(self.rig.render(self._state_port.Eval(context), self._shown_port.Eval(context)))
