"""The posix SIL firmware built on the fixed-point core (`make fw-posix-fixed`: LLOC_CFG_FIXED 1,
no relocalization; docs/app.md "The core: float or fixed point") in the loop with the simulated
plant, checked against things it does not compute itself:

- the simulator's truth, within the float SIL tests' bounds (tests/host/test_plant_sil.py);
- the hostlink decoder of the host tool (every frame, every cycle's POSE, the parameter list) and
  the CAN decoder (the pose frames);
- the float firmware on the same run (issue 16's bounds: 2 mm RMS, 0.05 deg RMS; the same fused
  and gated updates in every cycle but a tenth of a percent);
- the host library's fixed core replaying the capture (another build of the same core, fed by
  lineloc.pipeline from what the firmware reported, converting it with the firmware's integer
  conversions: the same decisions, poses, covariances and segments in every cycle, bit for bit);
- the wire: a bad parameter SET is refused with the old value kept, a start pose the fixed world
  cannot hold (|x| > 131 m) is refused there while the float firmware takes it, RELOCALIZE is
  refused with "no global localization", a map upload is stored and used, one bigger than the
  fixed core holds is refused with its capacity.

The binaries: $LINELOC_FW_FIXED (else <repo>/build/fw/posix-fixed/lineloc-fw) and, for the
comparison, $LINELOC_FW (the float one, as the other SIL tests). Without the fixed one these
tests skip."""

from __future__ import annotations

import os
import re
import select
import subprocess
import time
import tty
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from lineloc.links import can as lcan
from lineloc.links import hostlink as hl
from lineloc.logs.hostlink_capture import CAPTURE_UPDATE_KEYS
from lineloc.sim import SimConfig
from lineloc.sim.plant import firmware_path
from lineloc.sim.sil import SilRun, run_sil_detailed

ROOT = Path(__file__).resolve().parents[2]
FW_FIXED = Path(os.environ.get("LINELOC_FW_FIXED",
                               str(ROOT / "build" / "fw" / "posix-fixed" / "lineloc-fw")))
FW_FLOAT = firmware_path()
pytestmark = pytest.mark.skipif(
    not os.access(FW_FIXED, os.X_OK),
    reason=f"fixed-core lineloc-fw not built at {FW_FIXED} (make fw-posix-fixed; LINELOC_FW_FIXED)")
needs_float = pytest.mark.skipif(not os.access(FW_FLOAT, os.X_OK),
                                 reason=f"float lineloc-fw not built at {FW_FLOAT} (make fw-posix)")

DURATION_S = 15.0
POS_TOL_M = 0.05                # tests/host/test_plant_sil.py
HEADING_TOL_RAD = np.deg2rad(2.0)
AGREE_RMS_M = 0.002             # issue 16: fixed against float, over a run
AGREE_RMS_RAD = np.deg2rad(0.05)
SAME_DECISIONS = 0.999          # issue 16: cycles with the same discrete decisions
TRACK_ID = 0x0101               # odom.track_m, [0.05, 5] m, default 0.60
X0_ID = 0x0701                  # app.x0_m (docs/config.md)
LLOC_ERR_RANGE, LLOC_ERR_STATE = -2, -11
CNT_EKF_OVERFLOW, CNT_FX_SATURATIONS = "0x0108", "0x0520"  # docs/app.md, "Flags and counters"
LINE_TIMEOUT_S = 60.0  # a hang guard only (never a speed check): generous for loaded machines
MEAS_LINE = 1                   # lloc_ekf_rec_t.kind (ekf.h)
CNT_MAP_LINES = "0x0191"        # lloc_loc_counters_t.map_lines
MAP_LINES_FIXED = 64            # LLOC_CFG_MAP_STORE_LINES at the host's capacities (map.h)


def _errors(run: SilRun) -> tuple[np.ndarray, np.ndarray]:
    est, tr = run.log.estimate, run.log.truth
    assert est is not None and tr is not None
    i = np.searchsorted(tr.t_us, est.t_us)
    pos = np.hypot(est.x_m - tr.x_m[i], est.y_m - tr.y_m[i])
    th = np.angle(np.exp(1j * (est.theta_rad - tr.theta_rad[i])))
    return pos, th


@pytest.fixture(scope="module")
def fixed_run() -> SilRun:
    return run_sil_detailed("paper_room", SimConfig(seed=1, duration_s=DURATION_S), fw=FW_FIXED)


@pytest.fixture(scope="module")
def float_run() -> SilRun:
    if not os.access(FW_FLOAT, os.X_OK):
        pytest.skip(f"float lineloc-fw not built at {FW_FLOAT}")
    return run_sil_detailed("paper_room", SimConfig(seed=1, duration_s=DURATION_S), fw=FW_FLOAT)


# --- the run ---------------------------------------------------------------------------------


def test_fixed_firmware_follows_the_truth(fixed_run: SilRun) -> None:
    pos, th = _errors(fixed_run)
    assert pos.max() < POS_TOL_M and np.abs(th).max() < HEADING_TOL_RAD
    # and it is not standing still on odometry: the robot moved and walls were fused
    est = fixed_run.log.estimate
    assert est is not None and np.ptp(est.x_m) > 0.3
    k, res = CAPTURE_UPDATE_KEYS.index("kind"), CAPTURE_UPDATE_KEYS.index("result")
    fused = sum(1 for d in fixed_run.log.diagnostics for u in d["updates"]
                if u[k] == MEAS_LINE and u[res] == 0)
    assert fused > 100


def test_telemetry_decodes_whole(fixed_run: SilRun) -> None:
    log, fw = fixed_run.log, fixed_run.log.meta["firmware"]
    t_last = int(fixed_run.sim.log.ticks.t_us[-1])
    assert log.ticks.t_us.tolist() == list(range(100_000, t_last + 1, 100_000))
    assert log.estimate is not None and len(log.estimate.t_us) == len(log.ticks.t_us)
    h = fw["hostlink"]
    for k in ("lost_frames", "crc_errors", "cobs_errors", "format_errors", "orphans",
              "order_errors", "undecodable", "scans_incomplete"):
        assert h[k] == 0, (k, h)
    assert fw["param_list_complete"] and "loc.mode" in fw["params"]
    assert not any(k.startswith("reloc.") for k in fw["params"])  # no search in this build
    st = fw["status"]
    # the fixed core's own counters are reported, and no saturation happened
    assert st[CNT_EKF_OVERFLOW] == 0 and st[CNT_FX_SATURATIONS] == 0
    assert st["0x0101"] > 100  # ekf line_fused
    # CAN: a pose frame pair per cycle, the last one the last POSE
    names = [lcan.from_message(m)[0] for m in fixed_run.plant.can_messages]
    assert names.count("LocalizerPose") >= len(log.ticks.t_us) - 1
    poses = [lcan.from_message(m)[1] for m in fixed_run.plant.can_messages
             if m.arbitration_id == lcan.ID_POSE]
    assert poses[-1]["PoseX"] == pytest.approx(log.estimate.x_m[-1], abs=1e-3)
    assert poses[-1]["PoseY"] == pytest.approx(log.estimate.y_m[-1], abs=1e-3)


def _decisions(run: SilRun) -> list[tuple[object, ...]]:
    out: list[tuple[object, ...]] = []
    for d in run.log.diagnostics:
        pairs = tuple((p[0], p[1], p[2]) for p in d["pairs"])  # local, map, flags (with ACCEPTED)
        upd = tuple((u[0], u[2]) for u in d["updates"])  # kind, result
        out.append((d.get("flags"), len(d["segments"]), pairs, upd))
    return out


@needs_float
def test_fixed_agrees_with_the_float_firmware(fixed_run: SilRun, float_run: SilRun) -> None:
    a, b = float_run.log.estimate, fixed_run.log.estimate
    assert a is not None and b is not None
    assert np.array_equal(a.t_us, b.t_us)
    d = np.hypot(a.x_m - b.x_m, a.y_m - b.y_m)
    dth = np.angle(np.exp(1j * (a.theta_rad - b.theta_rad)))
    rms_m, rms_rad = float(np.sqrt(np.mean(d**2))), float(np.sqrt(np.mean(dth**2)))
    print(f"\nfixed vs float firmware: {1e3 * rms_m:.4f} mm RMS (max {1e3 * d.max():.4f} mm), "
          f"{np.rad2deg(rms_rad):.2e} deg RMS over {len(d)} cycles")
    assert rms_m <= AGREE_RMS_M and rms_rad <= AGREE_RMS_RAD
    da, db = _decisions(float_run), _decisions(fixed_run)
    assert len(da) == len(db)
    same = sum(x == y for x, y in zip(da, db, strict=True))
    assert same >= SAME_DECISIONS * len(da), f"{same} / {len(da)} cycles decide alike"
    # the same inputs reached both (the plant is open loop: this is what makes them comparable)
    assert np.array_equal(float_run.log.scans.range_mm, fixed_run.log.scans.range_mm)


def test_replay_through_the_host_librarys_fixed_core(fixed_run: SilRun) -> None:
    """The host library's fixed core on the capture computes what the firmware computed, bit for
    bit: the same decisions in every cycle and the same binary32 poses, covariances and segments.

    It converts its inputs with the firmware's integer conversions (lloc_loc_fx_cfg_from_f32,
    lloc_map_fx_from_map_as, wire_fx.h for the start pose and the heading, the LMS variant's exact
    geometry as lloc_sick_geometry_fx gives it) and rounds its results once to binary32 as the
    firmware's telemetry does (docs/app.md, "Replaying a fixed capture"). Any one of these done the
    host's float way instead moves poses by a few binary32 spacings (the measured difference before
    they were shared: 2 spacings in x and y, 31 BAM32 units in theta from the scan step alone) and
    fails the equalities below."""
    from lineloc.core import load_core
    from lineloc.pipeline import MODES, run_localizer

    log = fixed_run.log
    core = load_core()  # the float library: the mode (LLOC_CFG_FX_AS_F32) of the posix firmware
    names = set(core.param_names())
    params = {k: float(v) for k, v in log.meta["firmware"]["params"].items() if k in names}
    mode = {float(v): k for k, v in MODES.items()}[params.pop("loc.mode")]
    x0, y0, th0 = (float(v) for v in log.meta["pose0"])
    rr = run_localizer(log, mode, params, core=core, pose0=(x0, y0, th0), keep_diagnostics=True,
                       fixed=True)
    rp, est = rr.estimate, log.estimate
    assert est is not None
    assert np.array_equal(rp.t_us, est.t_us)

    def decisions(diags: list[dict]) -> list[tuple[object, ...]]:
        return [(d.get("flags"), len(d["segments"]),
                 tuple((int(p[0]), int(p[1])) for p in d["pairs"]),
                 tuple(int(u[0]) for u in d["updates"])) for d in diags]

    fw, host = decisions(log.diagnostics), decisions(rr.diagnostics)
    assert len(fw) == len(est.t_us)
    assert fw == host  # flags, segment counts, pairs, updates: every cycle
    # one LMS variant (180 deg, 0.5 deg): the geometry the host library recognizes
    assert len(np.unique(np.asarray(log.scans.increment_rad, np.float32))) == 1
    for k in ("x_m", "y_m", "theta_rad"):
        a = np.asarray(getattr(rp, k), np.float64)
        b = np.asarray(getattr(est, k), np.float64)
        print(f"\nreplay vs firmware {k}: {int(np.count_nonzero(a != b))} / {len(a)} cycles differ")
        assert np.array_equal(a, b), k
    assert rp.cov is not None and est.cov is not None
    assert np.array_equal(np.asarray(rp.cov, np.float64), np.asarray(est.cov, np.float64))
    # the robot-frame walls too (the capture's binary32 fields against the library's row)
    n_seg = 0
    for d_fw, d_host in zip(log.diagnostics, rr.diagnostics, strict=True):
        for s_fw, s_host in zip(d_fw["segments"], d_host["segments"], strict=True):
            a, b = np.asarray(s_fw[:9], np.float64), np.asarray(s_host[:9], np.float64)
            assert np.array_equal(a, b)
            n_seg += 1
    assert n_seg > 100


def test_given_map_file_tracks() -> None:
    """The surveyed walls as --map FILE (lloc_app_set_map: converted to the fixed map)."""
    r = run_sil_detailed("paper_room", SimConfig(seed=2, duration_s=6.0), fw=FW_FIXED,
                         survey_map=True)
    pos, th = _errors(r)
    assert pos[5:].max() < POS_TOL_M and np.abs(th).max() < HEADING_TOL_RAD
    assert sum(len(d["updates"]) for d in r.log.diagnostics) > 50
    assert r.log.meta["firmware"]["status"][CNT_MAP_LINES] > 0  # lloc_loc_counters_t.map_lines


# --- the wire: parameters, commands ----------------------------------------------------------


class Lockstep:
    """lineloc-fw --plant stdio with a hostlink pty (docs/sil.md, "Lockstep protocol")."""

    def __init__(self, fw: Path, link: Path, *args: str) -> None:
        self.p = subprocess.Popen([str(fw), "--plant", "stdio", "--hostlink-pty", str(link), *args],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE)
        self._buf = b""
        assert re.fullmatch(r"ready lineloc-fw \S+", self.line())
        self.fd = os.open(link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.fd)
        self.t = 0
        self.enc = hl.Encoder(first_seq=1)
        self.dec = hl.Decoder()

    def line(self) -> str:
        assert self.p.stdout is not None
        end = time.monotonic() + LINE_TIMEOUT_S
        while b"\n" not in self._buf:
            r, _, _ = select.select([self.p.stdout], [], [], max(0.0, end - time.monotonic()))
            assert r, "no line from lineloc-fw"
            chunk = os.read(self.p.stdout.fileno(), 4096)
            assert chunk, "lineloc-fw closed stdout"
            self._buf += chunk
        ln, self._buf = self._buf.split(b"\n", 1)
        return ln.decode()

    def step(self) -> list[hl.Message]:
        """One 10 ms step; the hostlink messages the firmware sent in it."""
        assert self.p.stdin is not None
        self.t += 10_000
        self.p.stdin.write(f"step {self.t} 0 0 0 0\n".encode())
        self.p.stdin.flush()
        m = re.fullmatch(r"done (\d+) (\d+) (\d+) (\d+)", self.line())
        assert m and int(m.group(1)) == self.t
        n, data = int(m.group(4)), b""
        end = time.monotonic() + LINE_TIMEOUT_S
        while len(data) < n and time.monotonic() < end:
            select.select([self.fd], [], [], 0.1)
            try:
                data += os.read(self.fd, n - len(data))
            except BlockingIOError:
                pass
        assert len(data) == n
        return [hl.decode_message(fr) for fr in self.dec.feed(data)]

    def ask(self, msg: hl.Message, answer: type, steps: int = 200) -> hl.Message:
        """Send msg, step until the answer of its type to its seq arrives."""
        seq = self.enc.seq
        os.write(self.fd, self.enc.encode(msg))
        for _ in range(steps):
            for m in self.step():
                if isinstance(m, answer) and getattr(m, "req_seq", None) == seq:
                    return m
        raise AssertionError(f"no {answer.__name__} in {steps} steps")

    def quit(self) -> str:
        assert self.p.stdin is not None
        self.p.stdin.write(b"quit\n")
        self.p.stdin.flush()
        assert self.line() == "bye"
        _, err = self.p.communicate(timeout=10)
        os.close(self.fd)
        assert self.p.returncode == 0, err
        return err.decode(errors="replace")

    def kill(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
            self.p.communicate(timeout=10)


@pytest.fixture
def fixed_fw(tmp_path: Path) -> Iterator[Lockstep]:
    fw = Lockstep(FW_FIXED, tmp_path / "host.pty")
    yield fw
    fw.kill()


def test_bad_parameter_set_refused_old_value_kept(fixed_fw: Lockstep) -> None:
    r = fixed_fw.ask(hl.ParamReq(hl.PARAM_SET, hl.VT_F32, TRACK_ID, 99.0), hl.ParamResp)
    assert isinstance(r, hl.ParamResp) and r.result == LLOC_ERR_RANGE
    assert r.value == pytest.approx(0.60, abs=1e-6)  # the answer carries the old value
    r = fixed_fw.ask(hl.ParamReq(hl.PARAM_SET, hl.VT_F32, TRACK_ID, float("nan")), hl.ParamResp)
    assert isinstance(r, hl.ParamResp) and r.result != 0
    r = fixed_fw.ask(hl.ParamReq(hl.PARAM_SET, hl.VT_F32, TRACK_ID, 0.75), hl.ParamResp)
    assert isinstance(r, hl.ParamResp) and r.result == 0 and r.value == pytest.approx(0.75)
    fixed_fw.quit()


def _x0_answer(fw_path: Path, link: Path) -> hl.ParamResp:
    fw = Lockstep(fw_path, link)
    try:
        r = fw.ask(hl.ParamReq(hl.PARAM_SET, hl.VT_F32, X0_ID, 200.0), hl.ParamResp)
        assert isinstance(r, hl.ParamResp)
        fw.quit()
        return r
    finally:
        fw.kill()


def test_a_start_pose_beyond_the_fixed_world_is_refused(tmp_path: Path) -> None:
    """app.x0_m = 200 m: valid for the float build (|x| <= 500 m), beyond the fixed one's
    Q18.14 mm world (131 m): refused there as out of range, the old value kept."""
    r = _x0_answer(FW_FIXED, tmp_path / "fx.pty")
    assert r.result == LLOC_ERR_RANGE and r.value == 0.0
    if os.access(FW_FLOAT, os.X_OK):  # the refusal is the fixed build's own
        r = _x0_answer(FW_FLOAT, tmp_path / "fl.pty")
        assert r.result == 0 and r.value == 200.0
    res = subprocess.run([str(FW_FIXED), "--set", "app.x0_m=200", "--plant", "stdio"],
                         input=b"quit\n", capture_output=True, timeout=30, check=False)
    assert res.returncode == 2 and b"app.x0_m" in res.stderr and b"ERR_RANGE" in res.stderr


def test_relocalize_refused_and_set_pose_taken(fixed_fw: Lockstep) -> None:
    r = fixed_fw.ask(hl.Cmd(hl.CMD_RELOCALIZE), hl.CmdResp)
    assert isinstance(r, hl.CmdResp)
    assert r.result == LLOC_ERR_STATE and r.detail == 1  # LLOC_HL_CMD_WHY_NO_SEARCH
    assert "no global localization" in hl.CMD_WHY_NAMES[r.detail]
    r = fixed_fw.ask(hl.Cmd(hl.CMD_SET_POSE, [0.5, -0.25, 0.1, 0.2, 0.05]), hl.CmdResp)
    assert isinstance(r, hl.CmdResp) and r.result == 0
    r = fixed_fw.ask(hl.Cmd(hl.CMD_SET_POSE, [140.0, 0.0, 0.0, 0.2, 0.05]), hl.CmdResp)
    assert isinstance(r, hl.CmdResp) and r.result == LLOC_ERR_RANGE and r.detail == 1  # x
    # the pose taken shows in the next cycles' POSE
    poses = [m for _ in range(20) for m in fixed_fw.step() if isinstance(m, hl.Pose)]
    assert poses and poses[-1].x_m == pytest.approx(0.5, abs=0.05)
    assert poses[-1].y_m == pytest.approx(-0.25, abs=0.05)
    fixed_fw.quit()


# --- map upload into the store, then a run on it ----------------------------------------------


def test_map_upload_is_stored_and_tracked_with(tmp_path: Path) -> None:
    import contextlib
    import io

    from lineloc.cli.main import main
    from lineloc.mapfile import write_map
    from lineloc.sim.scenario import simulate_detailed
    from lineloc.sim.sil import stated_map_rows

    sim = simulate_detailed("paper_room", SimConfig(seed=1, duration_s=1.0))
    rows = stated_map_rows(sim.log)
    mapf = write_map(tmp_path / "room.map", rows)
    store = tmp_path / "maps.bin"
    link = tmp_path / "hl.pty"
    p = subprocess.Popen([str(FW_FIXED), "--hostlink-pty", str(link), "--map-store", str(store),
                          "--set", "loc.map_source=1"],
                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE)
    try:
        end = time.monotonic() + 120  # hang guard only
        while not link.exists():
            assert p.poll() is None and time.monotonic() < end, p.communicate()[1]
            time.sleep(0.01)
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main(["map", "upload", str(mapf), "-p", str(link), "--timeout", "30"])
        assert rc == 0, err.getvalue()
        assert f"stored: {len(rows)} lines" in out.getvalue() and "in use" in out.getvalue()
        # a map the fixed core cannot hold (more lines than its own store, with an index) is
        # refused at BEGIN, before the erase: the stored map stays, in use
        big = np.tile(rows, (9, 1))
        bigf = write_map(tmp_path / "big.map", big)
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main(["map", "upload", str(bigf), "-p", str(link), "--timeout", "30"])
        assert rc == 1 and "ERR_RANGE" in err.getvalue(), err.getvalue()
        assert f"at most {MAP_LINES_FIXED} lines (this map has {len(big)})" in err.getvalue()
        out = io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main(["map", "info", "-p", str(link), "--timeout", "30"])
        assert rc == 0 and f"map in use: {len(rows)} lines, from the map store" in out.getvalue()
        assert "map 1 in bank 0" in out.getvalue()
    finally:
        p.terminate()
        _, e = p.communicate(timeout=10)
        assert b"AddressSanitizer" not in e and b"runtime error" not in e, e
    r = run_sil_detailed("paper_room", SimConfig(seed=1, duration_s=6.0), fw=FW_FIXED,
                         overrides={"loc.map_source": "1"}, fw_args=["--map-store", str(store)])
    pos, _ = _errors(r)
    assert pos[5:].max() < POS_TOL_M
    assert r.log.meta["firmware"]["status"][CNT_MAP_LINES] == len(rows)  # map_lines in use
    assert sum(len(d["updates"]) for d in r.log.diagnostics) > 50
