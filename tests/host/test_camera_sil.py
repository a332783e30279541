"""The firmware in the loop fusing the camera node's headings from rendered omni images
(lineloc.sim.camera_images, `lineloc demo --camera images`): given one short simulated run of
the paper room (seed 1, two people walking about), run the SIL firmware (EKF + LRF + camera) with
the noise model's headings, and with the node's headings from images, its position once the
simulator's and once the firmware's own from the bus (LocalizerPose / LocalizerPoseCov); then

- the firmware received the node's frames (its receiver's counters: accepted = the headings
  sent, not_available = the "no heading" frames of an occluded landmark), fused them (its own
  update records and its LocalizerStatus), stamped them at the image's capture (SampleAge);
- the pose error stays within the noise model's on the same seed;
- the node read the firmware's poses, and what it sent does not depend on how far the plant
  pipelines its steps (bytes equal under strict ping-pong).

The binary is $LINELOC_FW, else <repo>/build/fw/posix/lineloc-fw; without it these tests skip.
docs/camera.md ("The demo and the SIL from images")."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from lineloc.demo import DEMO_PARAMS, MEAS_HEADING
from lineloc.links import can as lcan
from lineloc.logs.hostlink_capture import CAPTURE_UPDATE_KEYS
from lineloc.metrics import errors
from lineloc.pipeline import MODES
from lineloc.sim import SimConfig
from lineloc.sim.camera_images import ImageCamera, ImageCameraConfig, detect_frames
from lineloc.sim.plant import Faults, firmware_path, run_plant
from lineloc.sim.scenario import SimResult, simulate_detailed
from lineloc.sim.sil import SilRun, run_sil_detailed

FW = firmware_path()
pytestmark = pytest.mark.skipif(
    not FW.is_file(), reason=f"lineloc-fw not built ({FW}): run `make fw-posix` or set LINELOC_FW")

SC = SimConfig(seed=1, duration_s=8.0)
OVERRIDES = {"loc.mode": str(MODES["lrf_camera"]),
             **{k: f"{v:.17g}" for k, v in DEMO_PARAMS.items()}}
# the image runs against the noise model's on the same seed: no worse than these
# (the LRF's walls hold the heading to ~0.06 deg here, the node's frames err by ~0.34 deg rms,
# slowly varying with the pose: over 8 s they cost ~0.02 deg of heading RMSE; over the demo's
# 70 s they gain 0.012 deg, docs/camera.md)
POS_RMSE_RATIO = 1.15
POS_RMSE_SLACK_M = 0.0005
HEADING_RMSE_SLACK_RAD = math.radians(0.05)
HEADING_MAX_SLACK_RAD = math.radians(0.2)
CAMERA_NIS_BAND = (0.3, 1.8)  # the node's frames against the truth (~30 frames; 99 %: 0.3..1.7)
# lloc_can_heading_stats_t over hostlink (LLOC_HL_CNT_CAN_BASE + field)
CNT_ACCEPTED, CNT_NOT_AVAILABLE, CNT_LOST = "0x0300", "0x0305", "0x0308"


class Runs:
    def __init__(self) -> None:
        self.sim: SimResult = simulate_detailed("paper_room", SC)
        self.dets = detect_frames(self.sim)
        self.cams: dict[str, ImageCamera] = {}
        self.sil: dict[str, SilRun] = {"model": run_sil_detailed("paper_room", SC, OVERRIDES,
                                                                  fw=FW)}
        for pos in ("true", "bus"):
            self.sil[pos] = run_sil_detailed("paper_room", SC, OVERRIDES, fw=FW,
                                             camera=self._camera(pos))

    def _camera(self, pos: str) -> Any:
        def make(sim: SimResult, faults: Faults | None) -> ImageCamera:
            cam = ImageCamera(sim, ImageCameraConfig(position=pos), self.dets)
            self.cams[pos] = cam
            return cam

        return make


@pytest.fixture(scope="module")
def runs() -> Runs:
    return Runs()


def _heading_updates(run: SilRun) -> tuple[int, int]:
    """(fused, rejected) heading updates in the firmware's own records (its capture's layout)."""
    k = CAPTURE_UPDATE_KEYS
    ki, ri = k.index("kind"), k.index("result")
    res = [int(u[ri]) for d in run.log.diagnostics for u in d["updates"]
           if int(u[ki]) == MEAS_HEADING]
    return sum(r == 0 for r in res), sum(r != 0 for r in res)


@pytest.mark.parametrize("pos", ["true", "bus"])
def test_the_firmware_received_and_fused_the_headings_from_images(runs: Runs, pos: str) -> None:
    run, cam = runs.sil[pos], runs.cams[pos]
    st = run.plant.stats["camera"]
    assert st["source"] == "images" and st["position"] == pos
    sent = st["sent_by_status"]
    blind = sum(sent.values()) - sent["ok"]
    assert st["sent"] == len(cam.frames) == sent["ok"] + blind
    assert sent["ok"] >= 0.6 * st["sent"]
    assert blind >= 3, "the people hide the landmark now and then (seed 1): 'no heading' frames"
    # the receiver's counters of the firmware's last status report: every frame due by then
    # lands in exactly one (a step's slack at the report's edge)
    fw = run.log.meta["firmware"]
    rx, t_rep = fw["status"], int(fw["status_t_us"])
    by_k = {p[0]: math.isfinite(p[2]) for p in cam.published}
    due = [f for f in cam.frames if f.due_us < t_rep]
    ok_rep = sum(by_k[f.k] for f in due)
    blind_rep = len(due) - ok_rep
    counted = sum(v for k, v in rx.items() if k.startswith("0x030") and k != CNT_LOST)
    assert len(due) - 1 <= counted <= len(due) + 1
    assert ok_rep - 2 <= rx[CNT_ACCEPTED] <= ok_rep  # the first frame may count as a resync
    assert blind_rep - 1 <= rx[CNT_NOT_AVAILABLE] <= blind_rep and rx[CNT_NOT_AVAILABLE] >= 1
    fused, rejected = _heading_updates(run)  # over the whole run
    assert fused >= 0.9 * sent["ok"] and rejected <= 0.1 * sent["ok"]
    status = [lcan.from_message(m)[1] for m in run.plant.can_messages
              if m.arbitration_id == lcan.ID_STATUS]
    assert status and status[-1]["HeadingFused"] >= fused - 1


@pytest.mark.parametrize("pos", ["true", "bus"])
def test_the_firmware_used_what_the_node_sent_stamped_at_capture(runs: Runs, pos: str) -> None:
    run, cam = runs.sil[pos], runs.cams[pos]
    pub = [p for p in cam.published if math.isfinite(p[2])]
    cap = np.array([p[1] for p in pub], dtype=np.int64)
    h = run.log.headings
    assert len(h.t_us) >= len(pub) - 2
    for t, rad in zip(h.t_us, h.rad, strict=True):
        j = np.flatnonzero(np.abs(cap - int(t)) <= 500)  # SampleAge in ms: within 0.5 ms
        assert j.size == 1, f"heading stamped {t} us: no image captured then"
        assert abs(math.remainder(float(rad) - pub[int(j[0])][2], 2 * math.pi)) <= 0.6e-4


@pytest.mark.parametrize("pos", ["true", "bus"])
def test_pose_error_within_the_noise_models(runs: Runs, pos: str) -> None:
    def rmse(run: SilRun) -> dict[str, float]:
        assert run.log.estimate is not None and run.log.truth is not None
        return errors(run.log.estimate, run.log.truth).summary()

    m, im = rmse(runs.sil["model"]), rmse(runs.sil[pos])
    print(f"\n{pos}: position RMSE {1000 * im['pos_rmse_m']:.2f} mm (model "
          f"{1000 * m['pos_rmse_m']:.2f}), heading RMSE {math.degrees(im['heading_rmse_rad']):.3f}"
          f" deg (model {math.degrees(m['heading_rmse_rad']):.3f})")
    assert im["pos_rmse_m"] <= POS_RMSE_RATIO * m["pos_rmse_m"] + POS_RMSE_SLACK_M
    assert im["heading_rmse_rad"] <= m["heading_rmse_rad"] + HEADING_RMSE_SLACK_RAD
    assert im["heading_max_rad"] <= m["heading_max_rad"] + HEADING_MAX_SLACK_RAD


@pytest.mark.parametrize("pos", ["true", "bus"])
def test_the_nodes_frames_are_honest_against_the_truth(runs: Runs, pos: str) -> None:
    pub = [p for p in runs.cams[pos].published if math.isfinite(p[2])]
    cap = np.array([p[1] for p in pub], dtype=np.int64)
    e = np.angle(np.exp(1j * (np.array([p[2] for p in pub])
                              - runs.sim.truth.pose_at(cap)[:, 2])))
    nis = e ** 2 / np.array([p[3] for p in pub])
    rms_deg = math.degrees(float(np.sqrt(np.mean(e ** 2))))
    print(f"\n{pos}: {len(pub)} headings, error rms {rms_deg:.3f} deg, NIS mean "
          f"{nis.mean():.2f}, max {nis.max():.1f}")
    lo, hi = CAMERA_NIS_BAND
    assert lo <= nis.mean() <= hi and nis.max() < 25.0


def test_the_node_took_the_firmwares_pose_from_the_bus(runs: Runs) -> None:
    bus, true = runs.cams["bus"], runs.cams["true"]
    bp = bus.stats()["bus_pose"]
    cycles = len(runs.sil["bus"].log.ticks.t_us)
    assert bp["poses"] >= cycles - 1 and bp["covs"] == bp["poses"]
    assert bp["covs_unpaired"] == 0 and bp["bad_frames"] == 0
    hb = {p[0]: p[2] for p in bus.published if math.isfinite(p[2])}
    ht = {p[0]: p[2] for p in true.published if math.isfinite(p[2])}
    d = np.array([math.remainder(hb[k] - ht[k], 2 * math.pi) for k in hb.keys() & ht.keys()])
    assert d.size >= 10
    assert np.any(d != 0.0), "the same headings: the bus position was not used"
    assert np.max(np.abs(d)) < math.radians(1.0), "the firmware's position is cm-accurate"


def test_the_bus_feedback_does_not_depend_on_the_pipeline(runs: Runs) -> None:
    run = runs.sil["bus"]
    ov = run.log.meta["sil"]["overrides"]
    again = run_plant(runs.sim, FW, ov, pipeline=1,
                      camera=ImageCamera(runs.sim, ImageCameraConfig(position="bus"), runs.dets))
    assert again.can_rx == run.plant.can_rx
    assert again.hostlink == run.plant.hostlink
