"""The camera node's detector speed on 640x480 synthetic omni images, beside its goal (a speed is
a benchmark, never a test verdict). `make bench` runs this; it writes docs/results/bench_camera.md.

    python tools/bench/camera_speed.py --out docs/results/bench_camera.md [--images N]

Images are rendered first (lineloc.sim.omni, random poses, lighting, noise, tilt, blur); only
`lineloc.camera.detect.detect` is timed (noise filter, red area, grey, unwrap, Hough, refine).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "host"))

GOAL_MS = 20.0  # per 640x480 image: a 5 Hz camera leaves the node's CPU mostly free


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path)
    ap.add_argument("--images", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    from lineloc.camera.detect import detect
    from lineloc.sim.omni import OmniRenderer, random_conditions

    room = OmniRenderer.for_world("paper_room")
    small = OmniRenderer.for_world("paper_room", cols=768, rows=80)
    rng = np.random.default_rng(0)
    imgs = []
    render_ms: dict[str, list[float]] = {"1536x160": [], "768x80": []}
    for _ in range(a.images):
        pose = (rng.uniform(0.3, 4.5), rng.uniform(0.3, 3.3), rng.uniform(-math.pi, math.pi))
        cond = random_conditions(rng, float(rng.uniform(-1, 1)))
        t0 = time.perf_counter()
        imgs.append(room.render(pose, cond, rng))
        render_ms["1536x160"].append((time.perf_counter() - t0) * 1e3)
        t0 = time.perf_counter()
        small.render(pose, cond, rng)
        render_ms["768x80"].append((time.perf_counter() - t0) * 1e3)
    detect(imgs[0])  # the unwrap maps are built once
    ms = []
    for _ in range(a.repeat):
        for im in imgs:
            t0 = time.perf_counter()
            detect(im)
            ms.append((time.perf_counter() - t0) * 1e3)
    med, p90 = float(np.median(ms)), float(np.percentile(ms, 90))
    verdict = "meets" if p90 <= GOAL_MS else "misses"
    line = (f"| detect, 640x480 omni image | {med:.2f} ms | {p90:.2f} ms | <= {GOAL_MS:.0f} ms "
            f"| {verdict} |")
    rows = [line]
    for size, t in render_ms.items():  # the simulator's cost (the SIL's camera from images)
        rows.append(f"| render (simulator, panorama {size}) | {np.median(t):.2f} ms "
                    f"| {np.percentile(t, 90):.2f} ms | - | |")
    text = "\n".join([
        "# Camera node speed (make bench: tools/bench/camera_speed.py)", "",
        f"{len(ms)} timings ({a.images} synthetic images x {a.repeat}), OpenCV "
        f"{cv2.__version__} with {cv2.getNumThreads()} threads, "
        f"{platform.machine()} {platform.processor() or ''}, Python {platform.python_version()}.",
        "The renderer is the simulator's, not the node's: what a SIL run with the camera from "
        "images (`lineloc demo --camera images`) costs per frame.",
        "", "| what | median | p90 | goal | |", "|---|---|---|---|---|", *rows, ""])
    print("\n".join(rows))
    if a.out:
        a.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
