"""Heading error of the camera node on N synthetic omni images of the paper room (random poses,
lighting, noise, tilt, turn rate up to 1 rad/s): rms and max error, the mean NIS against the
stated variance and its 95 % band, and the outcomes. docs/camera.md quotes it.

    PYTHONPATH=host python tools/camera_eval.py [--images 300] [--seed 1] [--occlusions]
        [--render-cols 1536 --render-rows 160]

--occlusions: a person's edge across the pole in every image (lineloc.sim.omni.edge_occluder).
The heading and its variance are what the node sends (lineloc.camera.node.HeadingNode, the true
position), the occlusion term included.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from lineloc.camera.detect import Status
from lineloc.camera.node import Geometry, HeadingNode, Image
from lineloc.sim.omni import OmniRenderer, edge_occluder, random_conditions


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", type=int, default=300)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--occlusions", action="store_true")
    ap.add_argument("--render-cols", type=int, default=1536)
    ap.add_argument("--render-rows", type=int, default=160)
    a = ap.parse_args()
    room = OmniRenderer.for_world("paper_room", cols=a.render_cols, rows=a.render_rows)
    node = HeadingNode(None, Geometry(landmark_xy=room.landmark_xy))
    rng = np.random.default_rng(a.seed)
    errs: list[float] = []
    var: list[float] = []
    outcomes: dict[str, int] = {}
    t_render: list[float] = []
    for _ in range(a.images):
        p = (rng.uniform(0.3, 4.5), rng.uniform(0.3, 3.3), rng.uniform(-math.pi, math.pi))
        ppl = edge_occluder(rng, p[:2], room.landmark_xy) if a.occlusions else None
        cond = random_conditions(rng, omega_rad_s=float(rng.uniform(-1, 1)), people_xyr=ppl)
        t0 = time.perf_counter()
        im = room.render(p, cond, rng)
        t_render.append(time.perf_counter() - t0)
        pub = node.publish(node.detect(Image(0.0, im)), 0.0, (float(p[0]), float(p[1])))
        outcomes[pub.status.name] = outcomes.get(pub.status.name, 0) + 1
        if pub.status == Status.OK:
            errs.append(math.remainder(pub.heading_rad - p[2], 2 * math.pi))
            var.append(pub.var_rad2)
    e, v = np.array(errs), np.array(var)
    nis = e ** 2 / v
    band = 1.96 * math.sqrt(2.0 / len(e))
    print(f"images {a.images}  outcomes {outcomes}  render {a.render_cols}x{a.render_rows}: "
          f"median {1000 * float(np.median(t_render)):.1f} ms, min "
          f"{1000 * float(np.min(t_render)):.1f} ms")
    print(f"error rms {math.degrees(math.sqrt(float(np.mean(e ** 2)))):.3f} deg  max "
          f"{math.degrees(float(np.abs(e).max())):.3f} deg  stated sigma median "
          f"{math.degrees(math.sqrt(float(np.median(v)))):.3f} deg")
    print(f"NIS mean {float(nis.mean()):.3f}  95 % band [{1 - band:.3f}, {1 + band:.3f}]  "
          f"max {float(nis.max()):.1f}  (paper variance 0.0265: NIS mean "
          f"{float(np.mean(e ** 2 / 0.0265)):.5f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
