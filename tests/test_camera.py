"""The onboard camera (``sensing: camera``, quadlab.simulation.camera): the colour
classifier, the floor tiles, and flights that sense with the camera."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("pydrake")

from conftest import SURVEILLANCE  # noqa: E402

from quadlab import ControlAutomaton, load_environment, synthesize  # noqa: E402
from quadlab.simulation import FlightConfig, FlightConfigError, ProjectorConfig, simulate  # noqa: E402

pytestmark = pytest.mark.drake


def _egl() -> bool:
    import ctypes.util
    import os

    found = ctypes.util.find_library("EGL") is not None
    if not found and os.environ.get("CI") == "true":
        pytest.fail("libEGL is missing: the camera tests need Debian's libegl1 and libgl1-mesa-dri (.ci/run)")
    return found


needs_egl = pytest.mark.skipif(not _egl(), reason="no libEGL (Debian's libegl1, libgl1-mesa-dri): Drake's VTK "
                                                   "renderer cannot render headless")

RUN1 = ("base", "rwd1", "base")
RUN2 = ("base", "rwd2", "dmg1", "rwd3", "base")


@pytest.fixture(scope="module")
def case():
    s = synthesize(load_environment(SURVEILLANCE))
    return s.environment, s.graph, s.policy


def _fly(case, observe, **kw):
    env, E, policy = case
    c = FlightConfig(projector=ProjectorConfig("observe", observe), sensing="camera", **kw)
    return simulate(env, E, ControlAutomaton(policy), c)


def test_lab_conversion_matches_reference_values():
    from quadlab.simulation.camera import srgb_to_lab

    np.testing.assert_allclose(srgb_to_lab([1.0, 1.0, 1.0]), [100.0, 0.0, 0.0], atol=0.01)
    np.testing.assert_allclose(srgb_to_lab([0.0, 0.0, 0.0]), [0.0, 0.0, 0.0], atol=1e-9)
    # sRGB red and blue (published CIELAB D65 values)
    np.testing.assert_allclose(srgb_to_lab([1.0, 0.0, 0.0]), [53.24, 80.09, 67.20], atol=0.02)
    np.testing.assert_allclose(srgb_to_lab([0.0, 0.0, 1.0]), [32.30, 79.19, -107.86], atol=0.02)


def test_classifier_reads_palette_colours_and_refuses_ambiguous_frames():
    from quadlab.simulation.camera import CONFIDENCE_THRESHOLD, ColorClassifier, palette

    env = load_environment(SURVEILLANCE)
    colors = palette(env)
    clf = ColorClassifier(colors)
    for p, rgb in colors.items():
        reading = clf.classify(np.broadcast_to(rgb, (8, 8, 3)))
        assert (reading.prop, reading.confidence, reading.refused) == (p, 1.0, False)
    # half red, half blue: a margin of zero, refused; restricted to blue it reads blue, still refused
    frame = np.zeros((8, 8, 3))
    frame[:4], frame[4:] = colors["dmg1"], colors["rwd3"]
    reading = clf.classify(frame)
    assert reading.confidence == 0.0 and reading.refused
    assert clf.classify(frame, ["rwd3", "rwd2"]).prop == "rwd3"
    # three quarters red: confidence 0.5, accepted
    frame[:6] = colors["dmg1"]
    reading = clf.classify(frame)
    assert reading.prop == "dmg1" and reading.confidence == pytest.approx(0.5) and 0.5 > CONFIDENCE_THRESHOLD
    # a frame of a colour the region cannot show: a negative margin
    assert clf.classify(np.broadcast_to(colors["dmg1"], (4, 4, 3)), ["rwd1"]).confidence == -1.0


def test_tiles_lie_inside_their_regions_and_the_camera_sees_only_the_tile():
    from shapely.geometry import Point, box

    from quadlab.simulation.camera import _tiles, field_of_view

    env = load_environment(SURVEILLANCE)
    tiles = _tiles(env)
    for r in env.regions:
        (x, y), h = tiles[r.id]
        assert r.polygon.contains(box(x - h, y - h, x + h, y + h))
        assert Point(x, y).distance(Point(r.center)) == 0
    half_view = np.tan(field_of_view(env, 1.0) / 2)
    assert half_view == pytest.approx(0.5 * min(h for _, h in tiles.values()))


@needs_egl
def test_camera_flight_reads_every_shown_property_at_zero_noise(case):
    r = _fly(case, RUN2, fidelity="fast")
    assert r.success and r.regions == ["r5", "r1", "r2", "r3", "r5"]
    assert [v["shown"] for v in r.readings] == list(RUN2) == [v["reading"] for v in r.readings]
    assert r.observations == list(RUN2) and r.misreads == 0
    assert all(v["confidence"] == 1.0 and v["frames"] == 1 for v in r.readings)
    assert r.camera_frames == len(r.camera_images) == 5 and r.camera_startup_s > 0
    for _t, _region, image, reading, shown in r.camera_images:  # the frames themselves: the tile's colour
        assert image.shape == (64, 64, 3) and reading.prop == shown
    d = json.loads(r.to_json())
    assert {"sensing", "camera_frames", "misreads", "camera_startup_s", "readings"} <= set(d)
    assert d["sensing"] == "camera" and d["readings"][1] == {"region": "r1", "shown": "rwd2", "reading": "rwd2",
                                                             "confidence": 1.0, "frames": 1}


@needs_egl
def test_noisy_camera_refuses_and_senses_again_within_the_bound(case):
    """At heavy pixel noise some frames are refused and sensed again (at most
    MAX_ATTEMPTS a visit); what is passed on is what the classifier says of the
    recorded noisy frame; misreads count the readings unlike the shown property."""
    from quadlab.simulation.camera import MAX_ATTEMPTS, ColorClassifier, palette

    env = case[0]
    r = _fly(case, RUN1, fidelity="fast", camera_noise=0.5, camera_resolution=16, seed=2)
    assert r.camera_frames == sum(v["frames"] for v in r.readings) == len(r.camera_images)
    assert all(1 <= v["frames"] <= MAX_ATTEMPTS for v in r.readings)
    assert r.camera_frames > len(r.readings)  # some frames were refused
    clf = ColorClassifier(palette(env))
    for _, region, image, reading, _ in r.camera_images:
        again = clf.classify(image / 255.0, env.region(region).properties)
        assert again.prop == reading.prop and again.confidence == pytest.approx(reading.confidence, abs=0.02)
    assert r.misreads == sum(v["reading"] != v["shown"] for v in r.readings)
    assert [e for e in r.events if e[1] == "refused"]


@needs_egl
def test_camera_on_the_exact_loop(case):
    r = _fly(case, RUN1, controller="lqr")
    assert r.success and r.misreads == 0 and [v["reading"] for v in r.readings] == list(RUN1)


@needs_egl
def test_camera_settings_and_output_compatibility(case, cli):
    with pytest.raises(FlightConfigError, match="camera_noise is only for sensing camera"):
        FlightConfig(camera_noise=0.1)
    with pytest.raises(FlightConfigError, match="camera_resolution must be >= 8"):
        FlightConfig(sensing="camera", camera_resolution=4)
    with pytest.raises(FlightConfigError, match="sensing must be one of projector, camera"):
        FlightConfig(sensing="lidar")
    c = FlightConfig(sensing="camera", camera_noise=0.1, camera_resolution=32)
    assert FlightConfig.from_dict(c.to_dict()) == c
    assert not {"sensing", "camera_noise", "camera_resolution"} & set(FlightConfig().to_dict())
    code, out, err = cli("simulate", SURVEILLANCE, "--camera-noise", "0.1")
    assert code == 2 and err.startswith("quadlab: --camera-noise: camera_noise is only for sensing camera")
    code, out, err = cli("simulate", SURVEILLANCE, "--sensing", "camera", "--fidelity", "fast",
                         "--observe", ",".join(RUN1), "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["sensing"] == "camera" and data["misreads"] == 0 and len(data["readings"]) == 3
    code, out, err = cli("simulate", SURVEILLANCE, "--fidelity", "fast", "--observe", ",".join(RUN1), "--json")
    assert not {"sensing", "camera_frames", "misreads", "camera_startup_s", "readings"} & set(json.loads(out))
