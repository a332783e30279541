"""Where the camera node's images come from: a folder of image files, a video device (OpenCV),
or the simulator (lineloc.sim.omni rendering a simulated run's true poses and people).

Every source yields lineloc.camera.node.Image with its capture time on the node's clock:
- folder: files sorted by name, one every 1 / rate_hz s (a folder has no capture clock);
- video: from a device, the time the frame was grabbed (the node's clock, so SampleAge
  includes the processing); from a file, its own frame times (after the time it was opened);
- sim: the simulator's camera capture times (SimConfig.camera_rate_hz, its own phase).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from lineloc.camera.node import Clock, Image

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".ppm", ".tif", ".tiff")


class SourceError(RuntimeError):
    """An image source that cannot be read."""


def folder_files(folder: Path) -> list[Path]:
    if not folder.is_dir():
        raise SourceError(f"{folder}: not a directory")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise SourceError(f"{folder}: no images ({', '.join(IMAGE_SUFFIXES)})")
    return files


def folder_images(folder: Path, rate_hz: float, t0_s: float = 0.0) -> Iterator[Image]:
    for k, p in enumerate(folder_files(folder)):
        img = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if img is None:
            raise SourceError(f"{p}: not an image OpenCV can read")
        yield Image(t0_s + k / rate_hz, np.asarray(img, np.uint8), None, p.name)


def is_video_file(device: str) -> bool:
    """A video file (its frames carry their own times), not a device (0, /dev/video0)."""
    p = Path(device)
    return not device.isdigit() and p.is_file() and not str(p).startswith("/dev/")


def video_images(device: str, clock: Clock, count: int | None) -> Iterator[Image]:
    """A device's frames stamped when grabbed (the node's clock); a file's at the clock's time
    when it was opened plus the frame's own timestamp in the file (CAP_PROP_POS_MSEC)."""
    cap = cv2.VideoCapture(int(device) if device.isdigit() else device)
    if not cap.isOpened():
        raise SourceError(f"cannot open video device {device}")
    from_file = is_video_file(device)
    t0 = clock.now_s()
    try:
        k = 0
        while count is None or k < count:
            ok, img = cap.read()
            t = t0 + cap.get(cv2.CAP_PROP_POS_MSEC) * 1e-3 if from_file else clock.now_s()
            if not ok:
                return
            yield Image(t, np.asarray(img, np.uint8), None, f"frame{k}")
            k += 1
    finally:
        cap.release()


def sim_images(world: str, duration_s: float, seed: int, people: int,
               rate_hz: float) -> Iterator[Image]:
    """Render the simulated run's camera frames (capture times of SimConfig, true poses)."""
    from lineloc.sim.omni import OmniRenderer, random_conditions
    from lineloc.sim.scenario import SimConfig, simulate_detailed

    cfg = SimConfig(seed=seed, duration_s=duration_s, people=people, camera_rate_hz=rate_hz)
    sim = simulate_detailed(world, cfg)
    rend = OmniRenderer(sim.world, _landmark(sim.world))
    rng = np.random.default_rng(seed)
    cap_us = np.asarray(sim.camera_capture_us, np.int64)
    poses = sim.truth.pose_at(cap_us)
    after = sim.truth.pose_at(cap_us + 10_000)
    for k, t_us in enumerate(cap_us):
        x, y, th = (float(v) for v in poses[k])
        omega = (float(after[k][2]) - th) / 0.01
        circles = sim.people.circles_at(np.array([t_us]))[0] if sim.people.count else None
        cond = random_conditions(rng, omega_rad_s=omega, people_xyr=circles)
        yield Image(float(t_us) * 1e-6, rend.render((x, y, math.remainder(th, 2 * math.pi)),
                                                     cond, rng), (x, y), f"sim{k}")


def _landmark(world: object) -> tuple[float, float]:
    from lineloc.sim.omni import default_landmark

    return default_landmark(world)  # type: ignore[arg-type]
