"""The onboard camera (quadlab.simulation.camera): frame cost and the classifier's confusion matrix.

The camera hovers over each region's centre of the paper's map at the flight
altitude (1 m), with the hover's position error (Gaussian, 1 cm per axis) and
the region showing each of its properties in turn; every rendered frame gets
``--draws`` pixel-noise draws and is classified among all the file's
properties (the global table an environment's ``perception`` field holds).

Printed per palette, resolution and noise:

* the single-frame confusion matrix: rows the shown property, columns the read
  one, plus the share refused (confidence below the threshold);
* the table of readings passed on after the supervisor's re-sensing (up to
  ``MAX_ATTEMPTS`` frames, the last one passed on whatever its confidence),
  from the same samples.

The frame cost is the median time of rendering one colour frame (the pose
changed between renders, so nothing is cached), per resolution.

Usage::

    .venv/bin/python benchmarks/bench_camera.py [--noise 0.3 0.6] [--resolution 16 64] [--frames 4] [--draws 25]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import yaml

from quadlab.environment.definition import environment_from_dict

ROOT = Path(__file__).resolve().parents[1]
#: A second palette with close pairs of colours (greens, blue-greens, reds).
CLOSE = {"rwd1": "limegreen", "rwd2": "mediumseagreen", "rwd3": "teal", "dmg1": "orangered", "dmg2": "tomato",
         "base": "gray"}


def environments():
    data = yaml.safe_load((ROOT / "data" / "surveillance.yaml").read_text())
    close = dict(data, colors=CLOSE)
    return {"paper": environment_from_dict(data), "close": environment_from_dict(close)}


class Rig:
    """A camera on a quadrotor frame posed by hand over the floor tiles of ``env``
    (quadlab's :class:`~quadlab.simulation.camera.CameraRig`)."""

    def __init__(self, env, resolution: int, altitude: float = 1.0):
        from pydrake.examples import QuadrotorPlant

        from quadlab.simulation.camera import CameraRig
        from quadlab.simulation.quadrotor import quadrotor_parameters

        self.env, self.altitude = env, altitude
        self.rig = CameraRig(env, quadrotor_parameters(QuadrotorPlant()), altitude, resolution)

    def frame(self, region: str, prop: str, offset) -> np.ndarray:
        """The colour frame (h, w, 3 floats) over ``region`` showing ``prop``."""
        env = self.env
        shown = np.array([env.properties.index(r.properties[0]) for r in env.regions], dtype=float)
        shown[env.region_ids.index(region)] = env.properties.index(prop)
        x = np.zeros(12)
        x[:2] = np.asarray(env.region(region).center) + offset[:2]
        x[2] = self.altitude + offset[2]
        image = self.rig.render(x, shown)
        return np.asarray(image.data)[:, :, :3].astype(float) / 255.0


def frame_cost(env, resolution: int, n: int = 30) -> float:
    rig = Rig(env, resolution)
    rng = np.random.default_rng(0)
    rig.frame("r1", "rwd1", np.zeros(3))  # the renderer's start-up
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        rig.frame("r1", "rwd1", rng.normal(0, 0.01, 3))
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def confusion(env, resolution: int, noise: float, frames: int, draws: int, seed: int = 0):
    """Per shown property: the single-frame reads (share per property + refused) and the
    passed-on reads after re-sensing."""
    from quadlab.simulation.camera import MAX_ATTEMPTS, ColorClassifier, palette

    rig = Rig(env, resolution)
    clf = ColorClassifier(palette(env))
    rng = np.random.default_rng(seed)
    props = env.properties
    single = {p: np.zeros(len(props) + 1) for p in props}
    passed = {p: np.zeros(len(props)) for p in props}
    for region in env.regions:
        for p in region.properties:
            readings = []
            for _ in range(frames):
                clean = rig.frame(region.id, p, rng.normal(0, 0.01, 3))
                for _ in range(draws):
                    noisy = np.clip(clean + rng.normal(0, noise, clean.shape), 0, 1) if noise else clean
                    readings.append(clf.classify(noisy))
            for r in readings:
                single[p][len(props) if r.refused else props.index(r.prop)] += 1
            order = rng.permutation(len(readings))  # visits: up to MAX_ATTEMPTS frames each
            for start in range(0, len(order) - MAX_ATTEMPTS + 1, MAX_ATTEMPTS):
                visit = [readings[k] for k in order[start:start + MAX_ATTEMPTS]]
                final = next((r for r in visit if not r.refused), visit[-1])
                passed[p][props.index(final.prop)] += 1
    norm = {p: v / v.sum() for p, v in single.items() if v.sum()}
    return norm, {p: v / v.sum() for p, v in passed.items() if v.sum()}


def show(table, props, refused: bool) -> str:
    head = f"{'shown/read':>12s} " + " ".join(f"{p:>6s}" for p in props) + (f" {'refused':>7s}" if refused else "")
    lines = [head]
    for p, row in table.items():
        lines.append(f"{p:>12s} " + " ".join(f"{x:6.3f}" for x in row[:len(props)])
                     + (f" {row[-1]:7.3f}" if refused else ""))
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--noise", type=float, nargs="+", default=[0.3, 0.6])
    parser.add_argument("--resolution", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--frames", type=int, default=4, help="rendered frames per (region, property)")
    parser.add_argument("--draws", type=int, default=25, help="noise draws per rendered frame")
    args = parser.parse_args(argv)
    envs = environments()
    print("frame cost (median of 30 renders, colour only):")
    for res in sorted({*args.resolution, 64}):
        print(f"  {res:4d} x {res:<4d}: {1000 * frame_cost(envs['paper'], res):.2f} ms")
    for name, env in envs.items():
        for res in args.resolution:
            for noise in args.noise:
                single, passed = confusion(env, res, noise, args.frames, args.draws)
                print(f"\npalette {name} ({', '.join(f'{p}={c}' for p, c in env.colors.items())}), "
                      f"{res}x{res}, noise {noise:g}: one frame")
                print(show(single, env.properties, True))
                print("passed on after re-sensing:")
                print(show(passed, env.properties, False))
    print("\nreproduce: .venv/bin/python benchmarks/bench_camera.py --noise "
          + " ".join(f"{n:g}" for n in args.noise) + " --resolution " + " ".join(map(str, args.resolution))
          + f" --frames {args.frames} --draws {args.draws}")


if __name__ == "__main__":
    main()
