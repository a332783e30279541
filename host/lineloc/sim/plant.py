"""The lockstep driver: the real firmware (lineloc-fw, posix port) against the simulated plant.

One process, no threads. The plant owns the clock (docs/sil.md): it creates three ptys (LRF
UART, slcan CAN, hostlink), spawns `lineloc-fw --plant stdio ...` with their slave paths, and
steps at `SimConfig.substep_s` (1 ms) from power-on (t = 1 substep) to the simulator's last
cycle. Per step it

1. writes what the LMS emulator has sent by t (lms_emulator.py) and the camera frames due by t
   (slcan lines: the noise model of camera_node.py, or the camera node on rendered images,
   camera_images.py) on the LRF and CAN ptys,
2. sends `step <t_us> <enc_left> <enc_right> <lrf_n> <can_n>` and reads `done <t_us> <lrf_tx>
   <can_tx> <host_tx>`,
3. reads exactly lrf_tx / can_tx / host_tx bytes from the ptys and hands them to the emulator
   (it answers the firmware's handshake), the slcan parser and the hostlink capture.

While it waits for `done` it drains the ptys too, so a firmware that writes more than a pty
buffer holds in one step cannot deadlock the pair.

Encoders: the simulator's counters are `floor((travel + slip) / R_true)` at the cycle times. The
plant evaluates the same expression at every step: travel from the fine-grid truth, slip (the
simulator draws it per cycle) interpolated linearly between cycles and exact at the cycle nodes,
so the counts at each cycle time equal the simulator's tick log bit for bit (checked on every
run). Before the truth starts (the simulator integrates from 0.2 s before cycle 0) the robot
rests at its start pose.

LRF: the scans the simulator keeps (one per cycle) are streamed with exactly its ranges; the
scans it superseded (2.75 per cycle, never used by a firmware that picks the newest) and the ones
before its span get ranges computed here from the truth with the same device bias, noise and
dropout figures from a plant-only random stream (single centre ray per beam: no mixed pixels),
against the true walls and the simulator's people (SimResult.people) at each beam's time. The
map the firmware's user is given (log.map_segments) is the simulator's surveyed map.
Telegram timing follows docs/sim.md: the last byte of a kept scan arrives at the simulator's
arrive_us (its arrival jitter is the device's output delay).

Speed: steps are sent to the firmware in batches of up to reply_delay_us / substep (5) before
their `done` lines are read, with one write per pty per batch; the LMS cannot react sooner, so
the run is byte-for-byte the one of strict ping-pong (`pipeline=1`, tested). 70 s of robot
time take about 3 s in the loop (~25x real time) plus ~1.5 s of set-up (simulation, the
superseded scans) and writing: `lineloc sim OUT --firmware` prints these figures.
"""

from __future__ import annotations

import contextlib
import os
import select
import subprocess
import tempfile
import termios
import time
import tty
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from lineloc.sim import lrf
from lineloc.sim.camera_node import CameraNode, SlcanParser
from lineloc.sim.lms_emulator import LmsEmulator, words_from_scan
from lineloc.sim.robot import encoder_counts
from lineloc.sim.scenario import SimResult
from lineloc.sim.worlds import raycast

I64 = npt.NDArray[np.int64]
U32 = npt.NDArray[np.uint32]
U16 = npt.NDArray[np.uint16]

REPLY_TIMEOUT_S = 10.0
# what an slcan host sends first (python-can: C, S6, O); an adapter that is closed already
# answers the C with BEL, counted in stats["slcan"]["errors"]
SLCAN_OPEN = b"C\rS6\rO\r"
PLANT_STREAM_KEY = 0x504C414E  # "PLAN": the plant's own random stream (superseded scans)


class PlantError(RuntimeError):
    """The firmware misbehaved (exited, timed out, broke the lockstep protocol).
    `firmware_error`: the firmware's own `lineloc-fw: error: ...` line when it said why (e.g. a
    --set value it refused at start-up), else None."""

    def __init__(self, message: str, firmware_error: str | None = None) -> None:
        super().__init__(message)
        self.firmware_error = firmware_error


FW_ERROR_PREFIX = "lineloc-fw: error: "


def firmware_error(stderr_text: str) -> str | None:
    """The first `lineloc-fw: error: ...` line of the firmware's stderr, without its prefix."""
    for line in stderr_text.splitlines():
        if line.startswith(FW_ERROR_PREFIX):
            return line[len(FW_ERROR_PREFIX):].strip()
    return None


def firmware_path(repo: Path | None = None) -> Path:
    """$LINELOC_FW, else <repo>/build/fw/posix/lineloc-fw."""
    env = os.environ.get("LINELOC_FW")
    if env:
        return Path(env)
    root = repo if repo is not None else Path(__file__).resolve().parents[3]
    return root / "build" / "fw" / "posix" / "lineloc-fw"


@dataclass
class Faults:
    """Fault windows on the robot clock, seconds."""

    lrf_unplug: list[tuple[float, float]] = field(default_factory=list)
    lrf_corrupt: list[tuple[float, float]] = field(default_factory=list)
    lrf_corrupt_p_flip: float = 0.01
    lrf_corrupt_p_insert: float = 0.002
    camera_drop: list[tuple[float, float]] = field(default_factory=list)
    camera_stale: list[tuple[float, float]] = field(default_factory=list)
    # the UART's device itself vanishes (a USB-serial adapter pulled: its pty is closed and its
    # path removed) and comes back at the end of the window (a new pty at the same path); the
    # LMS keeps its power, rate and stream meanwhile, and what it sends is lost
    lrf_gone: list[tuple[float, float]] = field(default_factory=list)
    host_gone: list[tuple[float, float]] = field(default_factory=list)
    seed: int = 0  # corruption draws


@dataclass
class PlantResult:
    hostlink: bytes  # everything the firmware sent on the hostlink
    lrf_tx: bytes  # everything the firmware sent to the LMS
    lrf_rx: bytes  # everything the LMS sent to the firmware
    can_tx: bytes  # the firmware's slcan output
    can_rx: bytes  # what the plant wrote on the slcan pty
    can_messages: list[Any]
    steps: int
    sim_s: float
    wall_s: float
    version: str
    stats: dict[str, Any]
    stderr: str
    lms_sent_scans: list[int] = field(default_factory=list)  # scan n of every B0 streamed

    @property
    def realtime_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")


# ------------------------------------------------------------------------------- schedules
def step_times(sim: SimResult) -> I64:
    c = sim.cfg
    dt = int(round(c.substep_s * 1e6))
    t_end = int(sim.log.ticks.t_us[-1])
    return np.arange(dt, t_end + 1, dt, dtype=np.int64)


def encoder_schedule(sim: SimResult, t_us: I64) -> tuple[U32, U32]:
    """Counters at every step time; equal to the simulator's ticks at its cycle times."""
    c = sim.cfg
    tr = sim.truth
    t_cyc = np.asarray(sim.log.ticks.t_us, dtype=np.int64)
    travel_c = sim.wheel_travel_m
    slip_c = sim.wheel_slip_m  # the simulator's own slip at the cycle times
    r_true = np.asarray(sim.log.meta["robot"]["wheel_radius_true_m"], dtype=np.float64)
    node = np.clip((t_us - tr.t0_us) // tr.dt_us, 0, tr.s_left_m.shape[0] - 1)
    travel = np.stack([tr.s_left_m[node], tr.s_right_m[node]], axis=1)
    slip = np.stack([np.interp(t_us, t_cyc, slip_c[:, j]) for j in range(2)], axis=1)
    on = np.searchsorted(t_us, t_cyc)
    ok = (on < t_us.shape[0])
    ok[ok] = t_us[on[ok]] == t_cyc[ok]
    slip[on[ok]] = slip_c[ok]  # exact at the cycle nodes
    travel[on[ok]] = travel_c[ok]
    angle = (travel + slip) / r_true
    left = encoder_counts(angle[:, 0], c.ticks_per_rev, c.enc_offset_left, c.left_sign,
                          c.counter_bits)
    right = encoder_counts(angle[:, 1], c.ticks_per_rev, c.enc_offset_right, c.right_sign,
                           c.counter_bits)
    if not (np.array_equal(left[on[ok]], sim.log.ticks.left[ok])
            and np.array_equal(right[on[ok]], sim.log.ticks.right[ok])):
        raise PlantError("plant encoder counts differ from the simulator's tick log")
    return left, right


@dataclass
class ScanSource:
    """Value words of every scan n the LMS may stream in a run."""

    words: dict[int, U16]
    kept: dict[int, int]  # n -> row of sim.log.scans
    first_end_us: float
    period_us: float
    jitter_us: dict[int, float]

    def __call__(self, n: int) -> U16:
        w = self.words.get(n)
        if w is None:  # outside the run: the robot at rest far from everything -> not needed
            return np.full(lrf.N_BEAMS, 0x1FF7, dtype=np.uint16)
        return w


def scan_source(sim: SimResult, t_end_us: int) -> ScanSource:
    c = sim.cfg
    t0_us = int(sim.log.ticks.t_us[0])
    period_us = lrf.SCAN_PERIOD_S * 1e6
    first_end_us = t0_us + (c.lrf_phase_s + lrf.SCAN_PERIOD_S) * 1e6  # scan 0's sweeps end
    n_lo = int(np.floor((0.0 - first_end_us) / period_us)) - 1
    n_hi = int(np.ceil((t_end_us - first_end_us) / period_us)) + 1
    ns = np.arange(n_lo, n_hi + 1)
    kept = {int(n): j for j, n in enumerate(sim.scan_index)}
    tx_us = lrf.telegram_s(c.lrf_baud) * 1e6
    # the simulator's jitter draws over the scans it timed; the plant's stream elsewhere
    sim_u = sim.lrf_timing_u
    s_lo = int(sim.lrf_stream_n[0])
    s_hi = int(sim.lrf_stream_n[-1])
    prng = np.random.default_rng(np.random.SeedSequence([c.seed, PLANT_STREAM_KEY]))
    own_u = prng.uniform(size=ns.shape[0])
    jit: dict[int, float] = {}
    for i, n in enumerate(ns.tolist()):
        u = sim_u[n - s_lo] if s_lo <= n <= s_hi else own_u[i]
        jit[n] = c.lrf_arrive_jitter_s * 1e6 * float(u) if c.lrf_arrive_jitter else 0.0
        if n in kept:  # land the last byte exactly on the simulator's arrival time
            arr = float(sim.log.scans.arrive_us[kept[n]])
            jit[n] = arr - tx_us - (first_end_us + n * period_us)
    words: dict[int, U16] = {}
    for nk, j in kept.items():
        words[nk] = words_from_scan(sim.log.scans.range_mm[j], sim.log.scans.status[j])
    extra = [int(n) for n in ns if int(n) not in kept]
    if extra:
        words.update(_extra_scans(sim, np.asarray(extra), first_end_us, period_us, prng))
    return ScanSource(words, kept, first_end_us, period_us, jit)


def _extra_scans(sim: SimResult, ns: I64, first_end_us: float, period_us: float,
                 rng: np.random.Generator) -> dict[int, U16]:
    """Scans the simulator did not keep, from the truth at each beam's time (vectorised)."""
    c = sim.cfg
    tr = sim.truth
    off_us = lrf.beam_offsets_s() * 1e6
    start_us = first_end_us - period_us + ns * period_us  # first sweep start
    bt = np.round(start_us[:, None] + off_us[None, :]).astype(np.int64)
    t_hi = tr.t0_us + tr.dt_us * (tr.s_left_m.shape[0] - 1)
    bt = np.clip(bt, tr.t0_us, t_hi)
    if not c.lrf_motion:
        bt = np.repeat(bt[:, 180:181], lrf.N_BEAMS, axis=1)
    poses = lrf.sensor_poses(tr.pose_at(bt), c.lrf_mount_x_m, c.lrf_mount_y_m,
                             c.lrf_mount_yaw_rad)
    ang = np.tile(lrf.beam_angles(), ns.shape[0])
    flat = poses.reshape(-1, 3)
    bt_flat = bt.reshape(-1)
    ppl = sim.people  # the same people as in the kept scans, each at the beam's own time

    def circles(k: int, n: int) -> npt.NDArray[np.float64] | None:
        return ppl.circles_at(bt_flat[k:k + n]) if ppl.count else None

    chunk = 361 * 16  # cache-sized pieces: one 700k-ray call is 10x slower
    r = np.concatenate([raycast(sim.world, flat[k:k + chunk], ang[k:k + chunk], np.inf,
                                circles(k, chunk))
                        for k in range(0, flat.shape[0], chunk)]).reshape(ns.shape[0], lrf.N_BEAMS)
    noise = rng.standard_normal(r.shape)
    drop = rng.uniform(size=r.shape)
    sigma = c.lrf_sigma_m if c.lrf_noise else 0.0
    fin = np.isfinite(r)
    a = np.broadcast_to(lrf.beam_angles(), r.shape)
    meas = np.where(fin, r + sim.lrf_sys.error_m(np.where(fin, r, 0.0), a) + sigma * noise,
                    np.inf)
    mm = np.round(np.where(np.isfinite(meas), np.maximum(meas, 0.0), 0.0) * 1000.0)
    max_mm = int(round(c.lrf_max_range_m * 1000.0))
    st = np.where(np.isfinite(meas) & (mm < min(max_mm, lrf.MAX_VALID_MM + 1)), lrf.BEAM_OK,
                  lrf.BEAM_NO_RETURN)
    p_nr = c.lrf_p_no_return if c.lrf_dropouts else 0.0
    p_dz = c.lrf_p_dazzle if c.lrf_dropouts else 0.0
    st = np.where(drop < p_nr, lrf.BEAM_NO_RETURN, st)
    st = np.where((drop >= p_nr) & (drop < p_nr + p_dz), lrf.BEAM_DAZZLE, st)
    rmm = np.where(st == lrf.BEAM_OK, mm, 0)
    return {int(n): words_from_scan(rmm[i], st[i]) for i, n in enumerate(ns)}


def make_emulator(sim: SimResult, t_end_us: int, faults: Faults | None = None) -> LmsEmulator:
    src = scan_source(sim, t_end_us)
    emu = LmsEmulator(src, first_end_us=src.first_end_us, period_us=src.period_us,
                      jitter_us=lambda n: src.jitter_us.get(n, 0.0))
    f = faults or Faults()
    rng = np.random.default_rng(np.random.SeedSequence([f.seed, 0x434F5252]))
    for a, b in f.lrf_unplug:
        emu.unplug(int(round(a * 1e6)), int(round(b * 1e6)))
    for a, b in f.lrf_corrupt:
        emu.corrupt(int(round(a * 1e6)), int(round(b * 1e6)), rng, f.lrf_corrupt_p_flip,
                    f.lrf_corrupt_p_insert)
    return emu


class PlantCamera(Protocol):
    """What puts the camera's frames on the firmware's CAN: the noise model (ScheduledCamera,
    the default) or the camera node on rendered images (lineloc.sim.camera_images)."""

    def due(self, step: int, t_us: int) -> bytes:
        """slcan bytes to write before the step at t_us. Called in step order, for a batch of
        steps before the firmware's output of any of them is read (see run_plant)."""
        ...

    def seen(self, t_us: int, msgs: Sequence[Any]) -> None:
        """The frames the firmware sent in the step at t_us (called for every step, in order)."""
        ...

    def stats(self) -> dict[str, Any]: ...


class ScheduledCamera:
    """The noise model's frames (camera_node.CameraNode), scheduled before the run."""

    def __init__(self, node: CameraNode, step_us: I64) -> None:
        self.node = node
        self.sched = node.schedule(step_us)

    def due(self, step: int, t_us: int) -> bytes:
        return self.sched.get(step, b"")

    def seen(self, t_us: int, msgs: Sequence[Any]) -> None:
        pass

    def stats(self) -> dict[str, Any]:
        n = self.node
        return {"source": "model", "frames": len(n.frames), "sent": n.sent,
                "dropped": n.dropped, "stale": n.stale_sent}


def make_camera(sim: SimResult, faults: Faults | None = None) -> CameraNode:
    node = CameraNode.from_sim(sim.log.headings, sim.camera_capture_us)
    f = faults or Faults()
    for a, b in f.camera_drop:
        node.drop(int(round(a * 1e6)), int(round(b * 1e6)))
    for a, b in f.camera_stale:
        node.stale(int(round(a * 1e6)), int(round(b * 1e6)))
    return node


# ------------------------------------------------------------------------------- the driver
def _open_pty() -> tuple[int, int, str]:
    m, s = os.openpty()
    tty.setraw(s, termios.TCSANOW)
    tty.setraw(m, termios.TCSANOW)
    return m, s, os.ttyname(s)


class _Device:
    """A pty the firmware opens by a stable path (a symlink, as udev's /dev/serial/by-id/...),
    that can vanish and come back as a new pty at the same path (Faults.lrf_gone/host_gone).
    The plant keeps no slave fd of its own, so the master's POLLHUP tells whether the firmware
    has the device open."""

    def __init__(self, link: Path) -> None:
        self.link = link
        self.fd: int | None = None
        self.attached = False  # the firmware has the slave open (bytes may be written)
        self.plug()

    def plug(self) -> None:
        m, s = os.openpty()
        tty.setraw(m, termios.TCSANOW)
        tty.setraw(s, termios.TCSANOW)
        path = os.ttyname(s)
        os.close(s)
        os.set_blocking(m, False)  # a master without its slave would block a read
        with contextlib.suppress(FileNotFoundError):
            self.link.unlink()
        self.link.symlink_to(path)
        self.fd = m
        self.attached = False

    def unplug(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            self.link.unlink()
        if self.fd is not None:
            os.close(self.fd)
        self.fd = None
        self.attached = False

    def check(self) -> bool:
        """Whether the firmware has the slave open now (no POLLHUP on the master)."""
        if self.fd is not None and not self.attached:
            p = select.poll()
            p.register(self.fd, select.POLLIN)
            self.attached = not any(ev & select.POLLHUP for _, ev in p.poll(0))
        return self.attached


class _Reader:
    """Buffered non-blocking reads of the firmware's stdout and the three pty masters."""

    def __init__(self, fds: list[int]) -> None:
        self.fds = fds
        self.buf = {fd: bytearray() for fd in fds}

    def replace(self, old: int | None, new: int | None) -> None:
        """A pty master closed (old) or a new one (new) to read from."""
        if old is not None and old in self.fds:
            self.fds.remove(old)
            self.buf.pop(old, None)
        if new is not None:
            self.fds.append(new)
            self.buf[new] = bytearray()

    def pump(self, timeout_s: float) -> bool:
        r, _, _ = select.select(self.fds, [], [], timeout_s)
        for fd in r:
            try:
                data = os.read(fd, 1 << 16)
            except OSError:
                data = b""
            if not data and fd == self.fds[0]:
                raise PlantError("lineloc-fw closed its stdout")
            self.buf[fd] += data
        return bool(r)

    def line(self, deadline: float) -> str:
        b = self.buf[self.fds[0]]
        while True:
            i = b.find(b"\n")
            if i >= 0:
                s = bytes(b[:i]).decode("ascii", errors="replace")
                del b[:i + 1]
                return s
            left = deadline - time.monotonic()
            if left <= 0:
                raise PlantError("lineloc-fw did not answer in time")
            self.pump(left)

    def take(self, fd: int, n: int, deadline: float) -> bytes:
        b = self.buf[fd]
        while len(b) < n:
            left = deadline - time.monotonic()
            if left <= 0:
                raise PlantError(f"lineloc-fw announced {n} bytes, only {len(b)} came")
            self.pump(left)
        out = bytes(b[:n])
        del b[:n]
        return out


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        k = os.write(fd, view)
        view = view[k:]


def run_plant(sim: SimResult, fw: Path | None = None, overrides: Mapping[str, Any] | None = None,
              faults: Faults | None = None, *, extra_args: list[str] | None = None,
              progress: Callable[[int, int], None] | None = None,
              workdir: Path | None = None, pipeline: int | None = None,
              camera: PlantCamera | None = None) -> PlantResult:
    """Run the firmware against the plant of one simulated run; returns all the bytes.

    pipeline: steps sent ahead before their `done` is read (None: as many as the LMS's reply
    latency allows, see below; 1: strict ping-pong). The firmware buffers its stdin and reads
    exactly lrf_n/can_n bytes per step, so sending k steps at once is the same protocol. It is
    also the same run, byte for byte: nothing the plant sends depends on the firmware's output
    sooner than the LMS answers (reply_delay_us, 5 ms), so up to that many steps the bytes of
    step i+1.. cannot depend on what the firmware wrote at step i (tested). A camera that reads
    the firmware's frames (camera_images with the position from the bus) uses only those sent
    before an image's capture, 40 ms before its frame is due.

    camera: what sends the camera's frames (default: the noise model of the simulator's
    headings, with the faults' camera windows)."""
    c = sim.cfg
    fw = fw if fw is not None else firmware_path()
    if not fw.is_file():
        raise PlantError(f"firmware not found: {fw} (build it: make fw-posix, or set LINELOC_FW)")
    ts_us = int(round(c.ts_s * 1e6))
    if int(sim.log.ticks.t_us[0]) % ts_us:
        raise PlantError("the firmware's cycles run at k*Ts: SimConfig.t0_s must be a multiple")
    t_us = step_times(sim)
    enc_l, enc_r = encoder_schedule(sim, t_us)
    emu = make_emulator(sim, int(t_us[-1]), faults)
    cam: PlantCamera = camera if camera is not None else ScheduledCamera(
        make_camera(sim, faults), t_us)
    slcan = SlcanParser()
    from lineloc.logs.hostlink_capture import HostlinkCapture

    cap = HostlinkCapture()
    f = faults or Faults()
    lrf_m, lrf_s, lrf_path = _open_pty()
    can_m, can_s, can_path = _open_pty()
    host_m, host_s, host_path = _open_pty()
    tmp = tempfile.TemporaryDirectory(prefix="lineloc-plant-") if workdir is None else None
    wd = Path(tmp.name) if tmp is not None else Path(workdir or ".")
    devs: dict[str, _Device] = {}
    if f.lrf_gone:  # the firmware opens the LRF by a path that the fault can take away
        os.close(lrf_m)
        os.close(lrf_s)
        devs["lrf"] = _Device(wd / "lrf.tty")
        lrf_m, lrf_s, lrf_path = devs["lrf"].fd or -1, -1, str(wd / "lrf.tty")
    if f.host_gone:
        os.close(host_m)
        os.close(host_s)
        devs["host"] = _Device(wd / "host.tty")
        host_m, host_s, host_path = devs["host"].fd or -1, -1, str(wd / "host.tty")
    t_us_all = step_times(sim)
    # (step index, device, plug?) at the step boundaries the windows fall on
    events: list[tuple[int, str, bool]] = []
    for name, wins in (("lrf", f.lrf_gone), ("host", f.host_gone)):
        for a, b in wins:
            ia = int(np.searchsorted(t_us_all, int(round(a * 1e6))))
            ib = int(np.searchsorted(t_us_all, int(round(b * 1e6))))
            events += [(ia, name, False), (ib, name, True)]
    events.sort()
    gone_counts = {"lrf_bytes_lost": 0, "lrf_unplugs": 0, "host_unplugs": 0}
    gone_steps: dict[str, list[int]] = {"lrf_attached_step": [], "host_attached_step": []}
    args = [str(fw), "--plant", "stdio", "--lrf", lrf_path, "--can", f"slcan:{can_path}",
            "--hostlink", host_path, "--flash", str(wd / "flash.bin")]
    for k, v in (overrides or {}).items():
        args += ["--set", f"{k}={v}"]
    args += list(extra_args or [])
    err_path = wd / "fw.stderr"
    lrf_tx = bytearray()
    lrf_rx = bytearray()
    can_tx = bytearray()
    can_rx = bytearray()
    proc: subprocess.Popen[bytes] | None = None
    stderr_text = ""
    try:
        with open(err_path, "wb") as err:
            proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                    stderr=err, bufsize=0)
        assert proc.stdin is not None and proc.stdout is not None
        in_fd, out_fd = proc.stdin.fileno(), proc.stdout.fileno()
        rd = _Reader([out_fd, lrf_m, can_m, host_m])
        ready = rd.line(time.monotonic() + REPLY_TIMEOUT_S).split()
        if len(ready) < 2 or ready[0] != "ready" or ready[1] != "lineloc-fw":
            raise PlantError(f"expected 'ready lineloc-fw <version>', got {' '.join(ready)!r}")
        version = ready[2] if len(ready) > 2 else "?"
        n = t_us.shape[0]
        t_list = t_us.tolist()
        l_list = enc_l.tolist()
        r_list = enc_r.tolist()
        dt_us = int(t_list[1] - t_list[0]) if n > 1 else 1
        k_max = max(1, int(emu.reply_delay_us // dt_us))
        depth = k_max if pipeline is None else max(1, min(int(pipeline), k_max))
        wall0 = time.perf_counter()
        i = 0
        next_progress = 0
        ev_i = 0
        while i < n:
            # device faults act between steps; a batch never crosses one, and from a pull until
            # the firmware has the new device open the plant steps one by one (so the run is
            # the same whatever the pipeline depth)
            while ev_i < len(events) and events[ev_i][0] <= i:
                _, name, plug = events[ev_i]
                dev = devs[name]
                old_fd = dev.fd
                if plug:
                    dev.plug()
                else:
                    dev.unplug()
                    gone_counts[f"{name}_unplugs"] += 1
                rd.replace(old_fd, dev.fd)
                if name == "lrf":
                    lrf_m = dev.fd if dev.fd is not None else -1
                else:
                    host_m = dev.fd if dev.fd is not None else -1
                ev_i += 1
            waiting = False
            for name, dev in devs.items():
                if dev.fd is not None and not dev.attached and dev.check():
                    gone_steps[f"{name}_attached_step"].append(i)
                waiting = waiting or not dev.attached
            j = min(n, i + (1 if waiting else depth))
            if ev_i < len(events):
                j = min(j, max(i + 1, events[ev_i][0]))
            lrf_ok = "lrf" not in devs or devs["lrf"].attached
            lines: list[bytes] = []
            lrf_out = bytearray()
            can_out = bytearray()
            for s_ in range(i, j):
                t = t_list[s_]
                lb = emu.output_until(t)
                if not lrf_ok:  # the LMS talks to a device that is not there (or not open)
                    gone_counts["lrf_bytes_lost"] += len(lb)
                    lb = b""
                cb = cam.due(s_, t)
                if s_ == 0:
                    cb = SLCAN_OPEN + cb
                lrf_out += lb
                can_out += cb
                lines.append(f"step {t} {l_list[s_]} {r_list[s_]} {len(lb)} {len(cb)}\n"
                             .encode())
            if lrf_out:
                _write_all(lrf_m, bytes(lrf_out))
                lrf_rx += lrf_out
            if can_out:
                _write_all(can_m, bytes(can_out))
                can_rx += can_out
            _write_all(in_fd, b"".join(lines))
            for s_ in range(i, j):
                t = t_list[s_]
                deadline = time.monotonic() + REPLY_TIMEOUT_S
                parts = rd.line(deadline).split()
                if len(parts) != 5 or parts[0] != "done" or int(parts[1]) != t:
                    raise PlantError(f"step {t}: expected 'done {t} ...', got "
                                     f"{' '.join(parts)!r}")
                n_lrf, n_can, n_host = int(parts[2]), int(parts[3]), int(parts[4])
                if n_lrf:
                    d = rd.take(lrf_m, n_lrf, deadline)
                    lrf_tx += d
                    emu.feed(d, t)
                msgs: list[Any] = []
                if n_can:
                    d = rd.take(can_m, n_can, deadline)
                    can_tx += d
                    msgs = slcan.feed(d, t)
                cam.seen(t, msgs)
                if n_host:
                    cap.feed(rd.take(host_m, n_host, deadline))
            i = j
            if progress is not None and (i >= next_progress or i == n):
                progress(i, n)
                next_progress = i + 2000
        wall = time.perf_counter() - wall0
        os.write(in_fd, b"quit\n")
        with contextlib.suppress(PlantError):
            rd.line(time.monotonic() + REPLY_TIMEOUT_S)
        proc.stdin.close()
        rc = proc.wait(timeout=REPLY_TIMEOUT_S)
        stderr_text = err_path.read_text(errors="replace")
        if rc != 0:
            raise PlantError(f"lineloc-fw exited with {rc} after quit: {stderr_text[-500:]}")
    except (PlantError, OSError, subprocess.TimeoutExpired) as exc:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        full = err_path.read_text(errors="replace") if err_path.exists() else ""
        tail = full[-2000:]
        raise PlantError(f"{exc}\n--- lineloc-fw stderr ---\n{tail}",
                         firmware_error(full)) from exc
    finally:
        for fd in (lrf_m, lrf_s, can_m, can_s, host_m, host_s):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        if tmp is not None:
            tmp.cleanup()
    st = emu.stats
    stats: dict[str, Any] = {
        "lms": {k: v for k, v in vars(st).items() if k != "sent_scans"},
        "lms_scans_sent": len(st.sent_scans),
        "lms_first_scan_n": st.sent_scans[0] if st.sent_scans else None,
        "lms_final_baud": emu.baud, "lms_streaming": emu.streaming,
        "camera": cam.stats(),
        "slcan": {"frames": len(slcan.messages), "oks": slcan.oks, "errors": slcan.errors,
                  "tx_acks": slcan.tx_acks, "bad_lines": slcan.bad_lines,
                  "other_lines": [b.decode("ascii", "replace") for b in slcan.other_lines[:20]]},
        "hostlink": cap.counters(),
        "devices": {**gone_counts, **gone_steps},
    }
    res = PlantResult(bytes(cap.raw), bytes(lrf_tx), bytes(lrf_rx), bytes(can_tx), bytes(can_rx),
                      slcan.messages, int(t_us.shape[0]), float(t_us[-1]) * 1e-6, wall, version,
                      stats, stderr_text, list(st.sent_scans))
    res.stats["capture"] = cap
    return res


__all__ = ["Faults", "PlantCamera", "PlantError", "PlantResult", "ScheduledCamera",
           "encoder_schedule", "firmware_path", "make_camera", "make_emulator", "run_plant",
           "scan_source", "step_times"]
