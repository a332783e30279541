"""The firmware in the loop with the camera heading from images (lineloc.sim.camera_images)
against the noise model, per seed: position / heading RMSE, NEES, the mean NIS of the fused
headings, headings fused / rejected, "no heading" frames, and the camera's own frames against
the truth (error rms, mean NIS against the variance the node stated): with the true position
and with the firmware's own from the bus (the feedback). docs/camera.md quotes it.

    PYTHONPATH=host LINELOC_LIB_DIR=build/lib python tools/camera_sil_eval.py \\
        [--seeds 1 2 3] [--duration 70] [--map survey|first_scan] [--firmware PATH] [--jobs 2]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from lineloc.demo import DEMO_PARAMS
from lineloc.metrics import consistency, errors
from lineloc.pipeline import MODES
from lineloc.sim import SimConfig
from lineloc.sim.camera_images import ImageCameraConfig, detect_frames, image_camera
from lineloc.sim.plant import firmware_path
from lineloc.sim.scenario import simulate_detailed
from lineloc.sim.sil import run_sil_detailed

VARIANTS: dict[str, ImageCameraConfig | None] = {
    "model": None,
    "images, true position": ImageCameraConfig(position="true"),
    "images, bus position": ImageCameraConfig(position="bus"),
    "images, bus, no extrapolation": ImageCameraConfig(position="bus", extrapolate=False),
}


def camera_frames(sim: Any, published: list[tuple[int, int, float, float]]
                  ) -> tuple[float, float, int]:
    """The headings the node sent against the truth at their capture: (rms deg, NIS mean, n)."""
    ok = [p for p in published if math.isfinite(p[2])]
    if not ok:
        return math.nan, math.nan, 0
    cap = np.array([p[1] for p in ok], dtype=np.int64)
    th = np.array([p[2] for p in ok])
    var = np.array([p[3] for p in ok])
    e = np.angle(np.exp(1j * (th - sim.truth.pose_at(cap)[:, 2])))
    return math.degrees(float(np.sqrt(np.mean(e ** 2)))), float(np.mean(e ** 2 / var)), len(ok)


def heading_updates(diags: list[dict[str, Any]]) -> tuple[list[float], int]:
    """The firmware's own heading updates (its capture's layout): NIS of the fused, # rejected."""
    from lineloc.demo import MEAS_HEADING
    from lineloc.logs.hostlink_capture import CAPTURE_UPDATE_KEYS as K

    ki, ri, ni = K.index("kind"), K.index("result"), K.index("nis")
    fused = [float(u[ni]) for d in diags for u in d["updates"]
             if int(u[ki]) == MEAS_HEADING and int(u[ri]) == 0]
    rej = sum(1 for d in diags for u in d["updates"]
              if int(u[ki]) == MEAS_HEADING and int(u[ri]) != 0)
    return fused, rej


def one(world: str, seed: int, duration: float, map_: str, variant: str, fw: Path,
        dets: dict[int, Any]) -> dict[str, Any]:
    sc = SimConfig(seed=seed, duration_s=duration)
    ov = {"loc.mode": str(MODES["lrf_camera"])}
    ov.update({k: f"{v:.17g}" for k, v in DEMO_PARAMS.items()})
    icfg = VARIANTS[variant]
    cams: list[Any] = []

    def make(sim: Any, faults: Any) -> Any:
        c = image_camera(icfg, dets)(sim, faults)
        cams.append(c)
        return c

    r = run_sil_detailed(world, sc, overrides=ov, fw=fw, survey_map=map_ == "survey",
                         camera=make if icfg is not None else None)
    log = r.log
    assert log.estimate is not None and log.truth is not None
    s = errors(log.estimate, log.truth).summary()
    c = consistency(log.diagnostics, log.estimate, log.truth)  # its NEES (no update columns)
    hnis, hrej = heading_updates(log.diagnostics)
    st = log.meta["firmware"]["status"]
    rms, cnis, n_cam = camera_frames(r.sim, cams[0].published if cams else [])
    return {"pos_mm": 1000 * s["pos_rmse_m"], "head_deg": math.degrees(s["heading_rmse_rad"]),
            "nees": c.nees_mean, "hnis": float(np.mean(hnis)) if hnis else math.nan,
            "fused": len(hnis), "rejected": hrej, "not_avail": int(st.get("0x0305", 0)),
            "cam_rms_deg": rms, "cam_nis": cnis, "cam_n": n_cam, "wall_s": r.plant.wall_s}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--world", default="paper_room")
    ap.add_argument("--duration", type=float, default=70.0)
    ap.add_argument("--map", choices=("survey", "first_scan"), default="survey")
    ap.add_argument("--firmware", type=Path, default=None)
    ap.add_argument("--jobs", type=int, default=2, help="processes for the rendering")
    a = ap.parse_args()
    fw = a.firmware or firmware_path()
    if not fw.is_file():
        print(f"error: lineloc-fw not found at {fw}", file=sys.stderr)
        return 1
    print(f"{a.world}, {a.duration:g} s, map {a.map}, EKF + LRF + camera, {fw}")
    print("| seed | camera | position RMSE [mm] | heading RMSE [deg] | NEES | heading NIS "
          "(fused) | fused / rejected | 'no heading' | camera frames: rms [deg], NIS vs truth |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---|")
    for seed in a.seeds:
        t0 = time.perf_counter()
        sim = simulate_detailed(a.world, SimConfig(seed=seed, duration_s=a.duration))
        dets = detect_frames(sim, ImageCameraConfig(), jobs=a.jobs)
        print(f"<!-- seed {seed}: {len(dets)} images in {time.perf_counter() - t0:.1f} s -->")
        for v in VARIANTS:
            r = one(a.world, seed, a.duration, a.map, v, fw, dets)
            cam = ("-" if not r["cam_n"] else
                   f"{r['cam_rms_deg']:.3f}, {r['cam_nis']:.2f} (n {r['cam_n']})")
            print(f"| {seed} | {v} | {r['pos_mm']:.2f} | {r['head_deg']:.3f} | {r['nees']:.2f} "
                  f"| {r['hnis']:.3f} | {r['fused']} / {r['rejected']} | {r['not_avail']} "
                  f"| {cam} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
