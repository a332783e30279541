"""The SIL's camera heading from images: the camera node (lineloc.camera) on omni images
rendered at each camera capture from the true pose, instead of the noise model of camera_node.

Per camera frame the simulator delivers (its capture time, its reception time; lost frames stay
lost and their Counter values are skipped, as in camera_node): the omni image of the true pose
and the simulator's people at the capture time (lineloc.sim.omni, lighting / noise / tilt / blur
drawn from a stream of the seed and the frame's number, so a frame's image does not depend on
which other frames were rendered; the ideal sensors give the ideal image: no noise, no tilt, no
lighting change, no blur), the paper's detector on it (`HeadingNode.detect`), and the frame the
node sends (`HeadingNode.publish`), put on the bus at the simulator's reception time, so the
SampleAge is the reception minus the capture time. The robot's position for the bearing ->
heading relation: the true one at the capture time ("true"), or the firmware's own from its
LocalizerPose / LocalizerPoseCov frames on the bus ("bus", lineloc.camera.buspose), fed as the
plant reads them.

Rendering is the cost (~45 ms per image here, the detector ~3.5 ms): `detect_frames` renders and
detects once per run and may spread the frames over processes; the detections depend on the
image alone, so runs of one simulation in several filter configurations share them
(lineloc.demo). docs/camera.md has the figures.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np
import numpy.typing as npt

from lineloc.camera.buspose import BusPose
from lineloc.camera.detect import Detection, DetectorConfig, Status, detect
from lineloc.camera.node import Geometry, HeadingNode, SimClock
from lineloc.links import can as lcan
from lineloc.sim.camera_node import slcan_line
from lineloc.sim.plant import Faults, PlantError
from lineloc.sim.scenario import SimResult

F64 = npt.NDArray[np.float64]
IMAGE_STREAM_KEY = 0x494D4147  # "IMAG": the images' own random streams (one per frame)
POSITIONS = ("true", "bus")


class CameraError(PlantError):
    """The image camera cannot keep to the plant's protocol (e.g. a pose it needs not read yet)."""


@dataclass(frozen=True)
class ImageCameraConfig:
    position: str = "bus"  # "true": the simulator's; "bus": the firmware's LocalizerPose
    extrapolate: bool = True  # bus: the newest pose extrapolated to the capture time
    var_mode: str = "estimated"  # the detector's variance ("paper": 0.0265 rad^2)
    render_cols: int = 1536  # the renderer's panorama (lineloc.sim.omni.OmniRenderer)
    render_rows: int = 160

    def __post_init__(self) -> None:
        if self.position not in POSITIONS:
            raise ValueError(f"camera position {self.position!r}: one of {', '.join(POSITIONS)}")
        if self.var_mode not in ("estimated", "paper"):
            raise ValueError(f"var_mode {self.var_mode!r}: estimated or paper")


@dataclass(frozen=True)
class FrameScene:
    """What one image shows: the true pose and the people at its capture, its random draws."""

    k: int  # the frame's number among all the camera's frames
    pose: tuple[float, float, float]
    omega_rad_s: float
    people_xyr: F64 | None
    seed: int
    ideal: bool


def delivered_frames(sim: SimResult) -> list[tuple[int, int, int]]:
    """(frame number k, capture_us, due_us) of every frame the simulator delivers."""
    h = sim.log.headings
    cap_all = np.asarray(sim.camera_capture_us, dtype=np.int64)
    cap = np.asarray(h.t_us, dtype=np.int64)
    ks = np.searchsorted(cap_all, cap)
    return [(int(k), int(c), int(a)) for k, c, a in
            zip(ks, cap, np.asarray(h.arrive_us, dtype=np.int64), strict=True)]


def scenes(sim: SimResult, frames: Sequence[int] | None = None) -> list[FrameScene]:
    """The scene of each frame k (default: every delivered frame)."""
    ks = [k for k, _, _ in delivered_frames(sim)] if frames is None else list(frames)
    cap_all = np.asarray(sim.camera_capture_us, dtype=np.int64)
    t = cap_all[np.asarray(ks, dtype=np.int64)] if ks else np.zeros(0, np.int64)
    tr = sim.truth
    t_hi = tr.t0_us + tr.dt_us * (tr.s_left_m.shape[0] - 1)
    poses = tr.pose_at(np.clip(t, tr.t0_us, t_hi))
    after = tr.pose_at(np.clip(t + 10_000, tr.t0_us, t_hi))
    ideal = not sim.cfg.camera_noise
    out: list[FrameScene] = []
    for i, k in enumerate(ks):
        x, y, th = (float(v) for v in poses[i])
        omega = 0.0 if ideal else (float(after[i][2]) - th) / 0.01
        circ = (np.asarray(sim.people.circles_at(t[i:i + 1])[0], dtype=np.float64)
                if sim.people.count else None)
        out.append(FrameScene(int(k), (x, y, math.remainder(th, 2 * math.pi)), omega, circ,
                              int(sim.cfg.seed), ideal))
    return out


_RENDERERS: dict[tuple[str, int, int], Any] = {}


def _renderer(world: str, cols: int, rows: int) -> Any:
    from lineloc.sim.omni import OmniRenderer

    key = (world, cols, rows)
    if key not in _RENDERERS:
        _RENDERERS[key] = OmniRenderer.for_world(world, cols=cols, rows=rows)
    return _RENDERERS[key]


def render_scene(world: str, sc: FrameScene, cfg: ImageCameraConfig) -> npt.NDArray[np.uint8]:
    """The omni image of one frame."""
    from lineloc.sim.omni import Conditions, random_conditions

    rend = _renderer(world, cfg.render_cols, cfg.render_rows)
    rng = np.random.default_rng(np.random.SeedSequence([sc.seed, IMAGE_STREAM_KEY, sc.k]))
    ppl = np.zeros((0, 3)) if sc.people_xyr is None else sc.people_xyr
    cond = (Conditions(noise_sigma=0.0, people_xyr=ppl) if sc.ideal
            else random_conditions(rng, omega_rad_s=sc.omega_rad_s, people_xyr=ppl))
    return np.asarray(rend.render(sc.pose, cond, rng), dtype=np.uint8)


def _detect_chunk(args: tuple[str, list[FrameScene], ImageCameraConfig]) -> list[Detection]:
    world, scs, cfg = args
    dc = DetectorConfig(var_mode=cfg.var_mode)
    return [detect(render_scene(world, sc, cfg), dc) for sc in scs]


def detect_frames(sim: SimResult, cfg: ImageCameraConfig | None = None, jobs: int = 1
                  ) -> dict[int, Detection]:
    """Render and detect every delivered frame: frame number k -> the detector's result.
    jobs > 1: over that many processes (the same detections: each image has its own stream)."""
    c = cfg or ImageCameraConfig()
    scs = scenes(sim)
    world = sim.world.name
    if jobs <= 1 or len(scs) < 8:
        dets = _detect_chunk((world, scs, c))
    else:
        n = max(1, math.ceil(len(scs) / (4 * jobs)))
        chunks = [(world, scs[i:i + n], c) for i in range(0, len(scs), n)]
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            dets = [d for part in pool.map(_detect_chunk, chunks) for d in part]
    return {sc.k: d for sc, d in zip(scs, dets, strict=True)}


def image_camera(cfg: ImageCameraConfig | None = None,
                 detections: dict[int, Detection] | None = None
                 ) -> Callable[[SimResult, Faults | None], ImageCamera]:
    """A camera factory for lineloc.sim.sil.run_sil_detailed(camera=...): the image camera of
    the run's simulation with the faults' camera windows."""

    def make(sim: SimResult, faults: Faults | None) -> ImageCamera:
        f = faults or Faults()
        us = [(int(round(a * 1e6)), int(round(b * 1e6))) for a, b in f.camera_drop]
        st = [(int(round(a * 1e6)), int(round(b * 1e6))) for a, b in f.camera_stale]
        return ImageCamera(sim, cfg or ImageCameraConfig(), detections, us, st)

    return make


@dataclass
class _Due:
    k: int
    capture_us: int
    due_us: int


@dataclass
class ImageCamera:
    """The plant's camera (lineloc.sim.plant.PlantCamera) from images. Detections: computed
    on demand, or given (detect_frames) for the frames they cover."""

    sim: SimResult
    cfg: ImageCameraConfig = field(default_factory=ImageCameraConfig)
    detections: dict[int, Detection] | None = None
    drop_windows_us: list[tuple[int, int]] = field(default_factory=list)
    stale_windows_us: list[tuple[int, int]] = field(default_factory=list)

    def __post_init__(self) -> None:
        from lineloc.sim.omni import LANDMARK_RADIUS_M, default_landmark

        self.landmark_xy = default_landmark(self.sim.world)
        self.bus_pose = (BusPose(extrapolate=self.cfg.extrapolate)
                         if self.cfg.position == "bus" else None)
        self.clock = SimClock()
        self.node = HeadingNode(None, Geometry(landmark_xy=self.landmark_xy,
                                               landmark_radius_m=LANDMARK_RADIUS_M),
                                DetectorConfig(var_mode=self.cfg.var_mode), self.clock,
                                bus_pose=self.bus_pose)
        self.frames = [_Due(k, c, a) for k, c, a in delivered_frames(self.sim)]
        self._next = 0
        self._dets = dict(self.detections or {})
        self._scenes: dict[int, FrameScene] = {}
        self.seen_until_us = -1
        self.sent = self.dropped = self.stale_sent = self.rendered = 0
        self.by_status = {s.name.lower(): 0 for s in Status}
        self.published: list[tuple[int, int, float, float]] = []  # k, capture, heading, var
        self._last: tuple[int, float, float] | None = None  # capture_us, heading, var

    @staticmethod
    def _in(t: int, wins: list[tuple[int, int]]) -> bool:
        return any(a <= t < b for a, b in wins)

    def _detection(self, k: int) -> Detection:
        d = self._dets.get(k)
        if d is None:
            if not self._scenes:
                self._scenes = {sc.k: sc for sc in scenes(self.sim)}
            img = render_scene(self.sim.world.name, self._scenes[k], self.cfg)
            d = detect(img, self.node.det_cfg)
            self._dets[k] = d
            self.rendered += 1
        return d

    def _true_xy(self, capture_us: int) -> tuple[float, float]:
        p = self.sim.truth.pose_at(np.array([capture_us], dtype=np.int64))[0]
        return float(p[0]), float(p[1])

    def _frame(self, fr: _Due, t_us: int) -> bytes:
        if self._in(fr.due_us, self.stale_windows_us) and self._last is not None:
            cap, th, var = self._last  # a stalled detector: the last heading again, older
            age = max(0, min(65535, int(round((t_us - cap) / 1000.0))))
            self.stale_sent += 1
            return lcan.encode_heading(th, var, fr.k, age, 0 if math.isnan(th) else 100)
        if self.bus_pose is not None and self.seen_until_us < fr.capture_us:
            raise CameraError(f"frame {fr.k}: the firmware's output up to its capture at "
                              f"{fr.capture_us} us is not read yet (at {self.seen_until_us} us)")
        d = self._detection(fr.k)
        self.node.stats.count(d)
        self.clock.t_s = t_us * 1e-6
        xy = self._true_xy(fr.capture_us) if self.cfg.position == "true" else None
        pub = self.node.publish(d, fr.capture_us * 1e-6, xy, f"frame{fr.k}", counter=fr.k)
        self.by_status[pub.status.name.lower()] += 1
        self.published.append((fr.k, fr.capture_us, pub.heading_rad, pub.var_rad2))
        self._last = (fr.capture_us, pub.heading_rad, pub.var_rad2)
        return bytes(pub.message.data)

    # --- the plant's camera protocol (lineloc.sim.plant.PlantCamera) -----------------------
    def due(self, step: int, t_us: int) -> bytes:
        """slcan bytes to write before step `step` (at t_us): every frame due by then."""
        out = bytearray()
        while self._next < len(self.frames) and self.frames[self._next].due_us <= t_us:
            fr = self.frames[self._next]
            self._next += 1
            if self._in(fr.due_us, self.drop_windows_us):
                self.dropped += 1
                continue
            out += slcan_line(lcan.ID_CAMERA_HEADING, self._frame(fr, t_us))
            self.sent += 1
        return bytes(out)

    def seen(self, t_us: int, msgs: Sequence[can.Message]) -> None:
        """What the firmware sent in the step at t_us (the plant's slcan parser)."""
        if self.bus_pose is not None:
            for m in msgs:
                self.bus_pose.feed(m, t_us * 1e-6)
        self.seen_until_us = t_us

    def stats(self) -> dict[str, Any]:
        st = self.node.stats
        out: dict[str, Any] = {
            "source": "images", "position": self.cfg.position, "frames": len(self.frames),
            "sent": self.sent, "dropped": self.dropped, "stale": self.stale_sent,
            "rendered": self.rendered, "detected": st.images, "sent_by_status": self.by_status,
        }
        if self.bus_pose is not None:
            bp = self.bus_pose
            out["bus_pose"] = {"poses": bp.poses, "covs": bp.covs,
                               "covs_unpaired": bp.covs_unpaired, "bad_frames": bp.bad_frames}
        return out
