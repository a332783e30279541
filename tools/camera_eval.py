"""Heading error of the camera node on N synthetic omni images of the paper room (random poses,
lighting, noise, tilt, turn rate up to 1 rad/s): rms and max error, the mean NIS against the
stated variance and its 95 % band, and the outcomes. docs/camera.md quotes it.

    PYTHONPATH=host python tools/camera_eval.py [--images 300] [--people 0]
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from lineloc.camera.detect import detect
from lineloc.camera.heading import heading_from_bearing
from lineloc.sim.omni import OmniRenderer, random_conditions


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", type=int, default=300)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    room = OmniRenderer.for_world("paper_room")
    rng = np.random.default_rng(a.seed)
    errs, var, outcomes = [], [], {}
    for _ in range(a.images):
        p = (rng.uniform(0.3, 4.5), rng.uniform(0.3, 3.3), rng.uniform(-math.pi, math.pi))
        im = room.render(p, random_conditions(rng, omega_rad_s=float(rng.uniform(-1, 1))), rng)
        d = detect(im)
        outcomes[d.status.name] = outcomes.get(d.status.name, 0) + 1
        if d.status == 0:
            th, _ = heading_from_bearing(d.bearing_rad, room.landmark_xy, p[:2])
            errs.append(math.remainder(th - p[2], 2 * math.pi))
            var.append(d.var_rad2)
    e, v = np.array(errs), np.array(var)
    nis = e ** 2 / v
    band = 1.96 * math.sqrt(2.0 / len(e))
    print(f"images {a.images}  outcomes {outcomes}")
    print(f"error rms {math.degrees(math.sqrt(float(np.mean(e ** 2)))):.3f} deg  max "
          f"{math.degrees(float(np.abs(e).max())):.3f} deg  stated sigma median "
          f"{math.degrees(math.sqrt(float(np.median(v)))):.3f} deg")
    print(f"NIS mean {float(nis.mean()):.3f}  95 % band [{1 - band:.3f}, {1 + band:.3f}]  "
          f"max {float(nis.max()):.1f}  (paper variance 0.0265: NIS mean "
          f"{float(np.mean(e ** 2 / 0.0265)):.5f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
