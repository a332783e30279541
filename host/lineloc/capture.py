"""Capture what a robot reports: the hostlink byte stream and/or a CAN bus into one MCAP file.

`Capture` reads a hostlink serial port (pyserial: a tty, a pty of `lineloc-fw`, a URL) and/or a
python-can bus in two reader threads and keeps everything that arrives:

- the hostlink bytes go through a `HostlinkCapture` (lineloc.logs.hostlink_capture) per
  connection ("session"): its RunLog is what `write_mcap` stores, so a capture holds the same
  channels as a simulated run (docs/logs.md) and replays through the shared library;
- the CAN frames are kept as received (python-can `Message`s with their host arrival time),
  optionally written live to a python-can log file (`.blf`/`.asc`/`.log`), and at the end
  decoded with the DBC into the `/can` channel (`lineloc.CanFrame`, docs/logs.md).

Counters (`stats()`, safe to call from another thread while capturing): bytes, valid frames,
frames lost (gaps in the robot's sequence numbers), CRC and other framing errors, cycles, CAN
frames, reconnects.

A device that goes away (a read error: a USB adapter unplugged, the pty of a stopped `lineloc-fw`
whose master is closed) ends its session. With `reconnect` the reader polls the path until it
exists and opens again, and a new session starts (the decoder's sequence tracking starts over, so
a restarted robot does not count as lost frames); without it the capture is `fatal` and the caller
stops. `stop()` drains what the devices have already delivered before the readers end. Docs:
docs/capture.md.
"""

from __future__ import annotations

import os
import signal
import struct
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import can
import numpy as np
import serial  # type: ignore[import-untyped]

from lineloc import __version__
from lineloc.links import can as lcan
from lineloc.links import hostlink as hl
from lineloc.links.serial_link import DEFAULT_BAUD, SerialLinkError, open_serial
from lineloc.logs.csv_io import write_csv
from lineloc.logs.hostlink_capture import HostlinkCapture
from lineloc.logs.mcap_io import write_mcap
from lineloc.logs.model import Headings, Poses, RunLog, Scans, Ticks

CAN_LOG_SUFFIXES = (".blf", ".asc", ".log")
READ_TIMEOUT_S = 0.05  # one blocking read; bounds how late a stop request is seen
REOPEN_PERIOD_S = 0.2  # how often a lost device's path is polled
DRAIN_MAX_S = 0.5  # stop(): how long the readers may keep taking what is already there
OFFSET_WINDOW_US = 5_000_000  # CAN -> robot clock: TICKS within +-5 s of a frame


class CaptureError(RuntimeError):
    """A capture that cannot start (bad options, a device or file that cannot be opened)."""


def is_local_path(port: str) -> bool:
    """A filesystem path (a tty, a pty symlink), not a pyserial URL such as socket://h:p."""
    return "://" not in port


def open_hostlink_port(port: str, baud: int = DEFAULT_BAUD) -> Any:
    """Open the hostlink port raw, keeping what the device already sent (serial_link.open_serial
    with keep_input: a SIL firmware's start-up LOG and parameter list come before we open)."""
    return open_serial(port, baud, READ_TIMEOUT_S, keep_input=True)


class _SessionDecoder(hl.Decoder):
    """hl.Decoder that also notes the first/last sequence number and, for the CAN clock
    mapping, the host arrival time of each TICKS (`rx_us` is set before each chunk is fed)."""

    def __init__(self) -> None:
        super().__init__()
        self.first_seq: int | None = None
        self.last_seq: int | None = None
        self.rx_us = 0
        self.tick_rx_us: list[int] = []
        self.tick_t_us: list[int] = []

    def _frame(self, enc: bytes) -> hl.Frame | None:
        f = super()._frame(enc)
        if f is not None:
            if self.first_seq is None:
                self.first_seq = f.seq
            self.last_seq = f.seq
            if f.type == hl.Ticks.TYPE and len(f.payload) >= 4:
                self.tick_rx_us.append(self.rx_us)
                self.tick_t_us.append(int(struct.unpack_from("<I", f.payload)[0]))
        return f


@dataclass
class _HlSession:
    opened_s: float
    cap: HostlinkCapture = field(default_factory=HostlinkCapture)
    dec: _SessionDecoder = field(default_factory=_SessionDecoder)
    closed_s: float | None = None
    end: str | None = None

    def __post_init__(self) -> None:
        self.cap.decoder = self.dec


@dataclass
class _Link:
    """Connection history of one transport."""

    opened_s: list[float] = field(default_factory=list)
    closed_s: list[float] = field(default_factory=list)
    ends: list[str] = field(default_factory=list)

    @property
    def reconnects(self) -> int:
        return max(len(self.opened_s) - 1, 0)


@dataclass(frozen=True)
class CaptureStats:
    elapsed_s: float
    hl_bytes: int
    frames: int  # valid hostlink frames
    lost_frames: int  # gaps in the robot's sequence numbers
    crc_errors: int
    bad_frames: int  # COBS, oversize, format, version, unknown type
    cycles: int  # TICKS received
    can_frames: int
    hl_reconnects: int
    can_reconnects: int
    hl_connected: bool | None  # None: no hostlink in this capture
    can_connected: bool | None
    integ_state: int | None = None  # the robot's last integrity state (hostlink INTEG), if any
    peer_version: int | None = None  # a hostlink version the robot's refused frames carried


class Capture:
    """Hostlink and/or CAN reader with live counters. start(), then stop(), then runlog() /
    can_frames() / write(). `events` are human-readable lines (device lost, reconnected);
    `pop_events()` takes the new ones."""

    def __init__(
        self,
        *,
        port: str | None = None,
        baud: int = DEFAULT_BAUD,
        can_interface: str | None = None,
        can_channel: str | None = None,
        can_bitrate: int = lcan.BITRATE,
        reconnect: bool = False,
        can_log: Path | None = None,
        can_kwargs: dict[str, Any] | None = None,
    ) -> None:
        if port is None and can_interface is None:
            raise CaptureError("nothing to capture: give a hostlink port and/or a CAN bus")
        if can_log is not None and can_interface is None:
            raise CaptureError("a CAN log file needs a CAN bus")
        if can_log is not None and can_log.suffix.lower() not in CAN_LOG_SUFFIXES:
            raise CaptureError(
                f"CAN log {can_log}: unknown extension {can_log.suffix!r} "
                f"(one of {', '.join(CAN_LOG_SUFFIXES)})"
            )
        self.port = port
        self.baud = baud
        self.can_interface = can_interface
        self.can_channel = can_channel or ""
        self.can_bitrate = can_bitrate
        self.reconnect = reconnect
        self.can_log = can_log
        self.can_kwargs = dict(can_kwargs or {})
        self.fatal: str | None = None
        self.events: list[str] = []
        self._new_events: deque[str] = deque()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._t0 = time.monotonic()
        self._t0_utc = datetime.now(UTC)
        self._t_end: float | None = None
        self._sessions: list[_HlSession] = []
        self._hl_link = _Link()
        self._hl_bytes = 0
        self._version_warned: int | None = None  # the peer version already reported
        self._serial: Any = None
        self._bus: can.BusABC | None = None
        self._can_link = _Link()
        self._can: list[tuple[int, can.Message, int]] = []  # rx mono us, frame, hl session
        self._can_writer: Any = None
        self._stopped_by = "stop()"

    # ------------------------------------------------------------------ life cycle
    def start(self) -> None:
        """Open the devices (errors: SerialLinkError, lcan.CanBusError, CaptureError) and
        start the readers."""
        self._t0 = time.monotonic()
        self._t0_utc = datetime.now(UTC)
        if self.port is not None:
            if is_local_path(self.port) and not os.path.exists(self.port):
                raise SerialLinkError(f"hostlink port {self.port} does not exist")
            self._serial = open_hostlink_port(self.port, self.baud)
            self._new_hl_session()
        try:
            if self.can_interface is not None:
                self._bus = self._open_bus()
                self._can_link.opened_s.append(self._elapsed())
                if self.can_log is not None:
                    try:
                        self._can_writer = can.Logger(str(self.can_log))
                    except (OSError, ValueError) as exc:
                        raise CaptureError(f"cannot write CAN log {self.can_log}: {exc}") from exc
        except BaseException:
            self._close_all()
            raise
        if self._serial is not None:
            self._threads.append(threading.Thread(target=_no_signals, args=(self._hl_loop,),
                                                  name="hostlink", daemon=True))
        if self._bus is not None:
            self._threads.append(threading.Thread(target=_no_signals, args=(self._can_loop,),
                                                  name="can", daemon=True))
        for t in self._threads:
            t.start()

    def stop(self, reason: str = "stop()") -> None:
        """Ask the readers to take what has already arrived and end; wait for them."""
        if self._t_end is None:
            self._stopped_by = reason
        self._stop.set()
        for t in self._threads:
            t.join(timeout=DRAIN_MAX_S + 5.0)
        self._threads = []
        if self._t_end is None:
            self._t_end = self._elapsed()
        self._close_all()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def _close_all(self) -> None:
        if self._serial is not None:
            _close_quietly(self._serial)
            self._serial = None
        if self._bus is not None:
            _shutdown_quietly(self._bus)
            self._bus = None
        if self._can_writer is not None:
            w, self._can_writer = self._can_writer, None
            try:
                w.stop()
            except (OSError, ValueError) as exc:
                self._fail(f"cannot finish CAN log {self.can_log}: {exc}")

    def _elapsed(self) -> float:
        return time.monotonic() - self._t0

    def _event(self, text: str) -> None:
        line = f"{self._elapsed():7.1f} s  {text}"
        with self._lock:
            self.events.append(line)
            self._new_events.append(line)

    def pop_events(self) -> list[str]:
        with self._lock:
            out = list(self._new_events)
            self._new_events.clear()
        return out

    def _fail(self, msg: str) -> None:
        if self.fatal is None:
            self.fatal = msg
        self._stop.set()

    # ------------------------------------------------------------------ hostlink
    def _new_hl_session(self) -> None:
        with self._lock:
            self._sessions.append(_HlSession(opened_s=self._elapsed()))
        self._hl_link.opened_s.append(self._elapsed())

    def _read_loop(self, dev: Any, reopen: Callable[[], Any], read: Callable[[Any], Any],
                   drain: Callable[[Any], None], lost: Callable[[Any, BaseException], None],
                   take: Callable[[Any], None], errors: tuple[type[BaseException], ...]) -> None:
        """One reader: read and take until stop() (then drain), a lost device ends its
        connection (`lost`) and is polled with `reopen` until it is back or the capture stops.
        `read` returns None when nothing came."""
        while True:
            if dev is None:
                if self._stop.is_set():
                    return
                dev = reopen()
                if dev is None:
                    self._stop.wait(REOPEN_PERIOD_S)
                continue
            try:
                if self._stop.is_set():
                    drain(dev)
                    return
                item = read(dev)
            except errors as exc:
                lost(dev, exc)
                dev = None
                continue
            if item is not None:
                take(item)

    def _link_lost(self, link: _Link, what: str, exc: BaseException) -> None:
        link.closed_s.append(self._elapsed())
        link.ends.append(str(exc))
        msg = f"{what} went away: {exc}"
        if self.reconnect and not self._stop.is_set():
            self._event(f"{msg}; waiting for it to come back")
        else:
            self._event(msg)
            self._fail(msg)

    def _hl_loop(self) -> None:
        # TypeError/ValueError: pyserial on a descriptor closed under it
        self._read_loop(self._serial, self._hl_reopen,
                        lambda port: port.read(max(1, port.in_waiting)) or None,
                        self._hl_drain, self._hl_lost, self._hl_feed,
                        (serial.SerialException, OSError, TypeError, ValueError))

    def _hl_drain(self, port: Any) -> None:
        end = time.monotonic() + DRAIN_MAX_S
        try:
            while time.monotonic() < end:
                n = port.in_waiting
                if n <= 0:
                    break
                self._hl_feed(port.read(n))
        except (serial.SerialException, OSError, TypeError, ValueError):
            pass  # gone while draining: what was read is kept

    def _hl_feed(self, chunk: bytes) -> None:
        now_us = time.monotonic_ns() // 1000
        with self._lock:
            s = self._sessions[-1]
            s.dec.rx_us = now_us
            s.cap.feed(chunk)
            self._hl_bytes += len(chunk)
            peer = s.dec.peer_version
            warn = peer is not None and peer != self._version_warned
            if warn:
                self._version_warned = peer
        if warn and peer is not None:
            self._event(f"{hl.VersionError(peer)}; its frames are refused (counted as bad)")

    def _hl_lost(self, port: Any, exc: BaseException) -> None:
        _close_quietly(port)
        with self._lock:
            self._serial = None
            s = self._sessions[-1]
            s.closed_s = self._elapsed()
            s.end = f"{type(exc).__name__}: {exc}"
        self._link_lost(self._hl_link, f"hostlink port {self.port}", exc)

    def _hl_reopen(self) -> Any:
        assert self.port is not None
        if is_local_path(self.port) and not os.path.exists(self.port):
            return None
        try:
            port = open_hostlink_port(self.port, self.baud)
        except SerialLinkError:
            return None
        self._new_hl_session()
        with self._lock:
            self._serial = port
        self._event(f"hostlink port {self.port} is back (reconnect {self._hl_link.reconnects})")
        return port

    # ------------------------------------------------------------------ CAN
    def _open_bus(self) -> can.BusABC:
        assert self.can_interface is not None
        kw = dict(self.can_kwargs)
        if self.can_interface == "slcan" and "sleep_after_open" not in kw:
            # python-can waits 2 s after opening for adapters that reset on open; a pty (the
            # SIL firmware's slcan end) does not, and the wait would lose the start of a run
            real = os.path.realpath(self.can_channel)
            if real.startswith("/dev/pts/"):
                kw["sleep_after_open"] = 0.0
        return lcan.open_bus(self.can_interface, self.can_channel, self.can_bitrate, **kw)

    def _can_loop(self) -> None:
        self._read_loop(self._bus, self._can_reopen, lambda bus: bus.recv(READ_TIMEOUT_S),
                        self._can_drain, self._can_lost, self._can_take,
                        (can.CanError, OSError, serial.SerialException, ValueError))

    def _can_drain(self, bus: can.BusABC) -> None:
        end = time.monotonic() + DRAIN_MAX_S
        while time.monotonic() < end:
            m = bus.recv(0.0)
            if m is None:
                break
            self._can_take(m)

    def _can_take(self, m: can.Message) -> None:
        now_us = time.monotonic_ns() // 1000
        with self._lock:
            self._can.append((now_us, m, len(self._sessions) - 1))
            w = self._can_writer
        if w is not None:
            try:
                w.on_message_received(m)
            except (OSError, ValueError) as exc:
                self._fail(f"cannot write CAN log {self.can_log}: {exc}")

    def _can_lost(self, bus: can.BusABC, exc: BaseException) -> None:
        _shutdown_quietly(bus)
        with self._lock:
            self._bus = None
        self._link_lost(self._can_link, f"CAN bus {self.can_interface}:{self.can_channel}", exc)

    def _can_reopen(self) -> can.BusABC | None:
        if self.can_interface == "slcan" and is_local_path(self.can_channel):
            if not os.path.exists(self.can_channel):
                return None
        try:
            bus = self._open_bus()
        except lcan.CanBusError:
            return None
        with self._lock:
            self._bus = bus
        self._can_link.opened_s.append(self._elapsed())
        self._event(
            f"CAN bus {self.can_interface}:{self.can_channel} is back "
            f"(reconnect {self._can_link.reconnects})"
        )
        return bus

    # ------------------------------------------------------------------ counters
    def stats(self) -> CaptureStats:
        with self._lock:
            cs = [s.dec.counters for s in self._sessions]
            cycles = sum(len(s.cap.cycles) for s in self._sessions)
            n_can = len(self._can)
            hl_bytes = self._hl_bytes
            integ = next((st for s in reversed(self._sessions)
                          if (st := s.cap.integ_state()) is not None), None)
            peer = next((s.dec.peer_version for s in reversed(self._sessions)
                         if s.dec.peer_version is not None), None)
            done = self._t_end is not None  # closed by stop(), not lost
            hl_up = None if self.port is None else (self._serial is not None or done)
            can_up = None if self.can_interface is None else (self._bus is not None or done)
        t = self._t_end if self._t_end is not None else self._elapsed()
        return CaptureStats(
            elapsed_s=t,
            hl_bytes=hl_bytes,
            frames=sum(c.frames_ok for c in cs),
            lost_frames=sum(c.lost_frames for c in cs),
            crc_errors=sum(c.crc_errors for c in cs),
            bad_frames=sum(
                c.cobs_errors + c.oversize + c.format_errors + c.bad_version + c.unknown_type
                for c in cs
            ),
            cycles=cycles,
            can_frames=n_can,
            hl_reconnects=self._hl_link.reconnects,
            can_reconnects=self._can_link.reconnects,
            hl_connected=hl_up,
            can_connected=can_up,
            integ_state=integ,
            peer_version=peer,
        )

    # ------------------------------------------------------------------ results
    def runlog(self) -> RunLog:
        """The hostlink sessions as one RunLog (empty without a hostlink), with meta['capture']
        describing the capture. Call after stop()."""
        with self._lock:
            sessions = list(self._sessions)
        logs = [s.cap.runlog() for s in sessions]
        merged, warnings = _merge(logs)
        st = self.stats()
        totals: dict[str, int] = {}
        sess_meta = []
        first_cycle = 0
        for s, lg in zip(sessions, logs, strict=True):
            c = s.cap.counters()
            for k, v in c.items():
                totals[k] = totals.get(k, 0) + int(v)
            sess_meta.append({
                "opened_s": round(s.opened_s, 3),
                "closed_s": None if s.closed_s is None else round(s.closed_s, 3),
                "end": s.end,
                "first_seq": s.dec.first_seq,
                "last_seq": s.dec.last_seq,
                "first_cycle": first_cycle,
                "cycles": int(lg.ticks.t_us.shape[0]),
                "hostlink": c,
                "firmware": lg.meta.get("firmware", {}),
            })
            first_cycle += int(lg.ticks.t_us.shape[0])
        meta = dict(merged.meta)
        if "firmware" in meta:
            meta["firmware"] = dict(meta["firmware"], hostlink=totals)
        meta["generator"] = "lineloc.capture"
        meta["capture"] = {
            "tool": f"lineloc capture {__version__}",
            "started_utc": self._t0_utc.isoformat(timespec="milliseconds"),
            "duration_s": round(st.elapsed_s, 3),
            "stopped_by": self._stopped_by if self.fatal is None else self.fatal,
            "hostlink": None if self.port is None else {
                "port": self.port,
                "baud": self.baud,
                "bytes": st.hl_bytes,
                "reconnects": self._hl_link.reconnects,
                "counters": totals,
                "sessions": sess_meta,
            },
            "can": None if self.can_interface is None else {
                "interface": self.can_interface,
                "channel": self.can_channel,
                "bitrate": self.can_bitrate,
                "frames": st.can_frames,
                "reconnects": self._can_link.reconnects,
                "opened_s": [round(v, 3) for v in self._can_link.opened_s],
                "closed_s": [round(v, 3) for v in self._can_link.closed_s],
                "log_file": None if self.can_log is None else str(self.can_log),
            },
            "events": list(self.events),
            "warnings": warnings,
        }
        merged.meta = meta
        return merged

    def can_frames(self) -> list[dict[str, Any]]:
        """The CAN frames as /can records (lineloc.logs.mcap_io.can_frame_schema), decoded with
        the DBC, stamped on the robot clock where the hostlink gives one."""
        with self._lock:
            frames = list(self._can)
            sessions = list(self._sessions)
        ticks = [(np.asarray(s.dec.tick_rx_us, dtype=np.int64),
                  np.asarray(s.dec.tick_t_us, dtype=np.int64)) for s in sessions]
        t0_us = int(self._t0 * 1e6)
        out = []
        for rx_us, m, si in frames:
            off = _robot_offset(ticks, si, rx_us)
            name: str | None = None
            sig: dict[str, Any] | None = None
            err: str | None = None
            try:
                name, sig = lcan.from_message(m)
            except (lcan.CanCodecError, ValueError, KeyError) as exc:
                err = str(exc)
            out.append({
                "t_us": int(rx_us + off) if off is not None else int(rx_us - t0_us),
                "clock": "robot" if off is not None else "host",
                "host_time_s": float(m.timestamp),
                "id": int(m.arbitration_id),
                "extended": bool(m.is_extended_id),
                "remote": bool(m.is_remote_frame),
                "error_frame": bool(m.is_error_frame),
                "dlc": int(m.dlc),
                "data": list(bytes(m.data)),
                "name": name,
                "signals": None if sig is None else {k: float(v) for k, v in sig.items()},
                "decode_error": err,
            })
        return out

    def write(self, out: Path, csv_dir: Path | None = None) -> list[Path]:
        """Write the MCAP (to OUT.part, then renamed: a reader never sees half a file) and the
        CSV files; returns the paths written."""
        tmp = out.with_name(out.name + ".part")
        try:
            log = self.runlog()
            frames = self.can_frames()
            write_mcap(tmp, log, can_frames=frames)
        except ValueError as exc:
            # a stream the run log cannot hold: keep the bytes, so nothing is lost
            tmp.unlink(missing_ok=True)
            raw = self.save_raw(out)
            names = ", ".join(str(p) for p in raw) or "nothing"
            raise ValueError(f"{exc} (raw hostlink bytes saved: {names})") from exc
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, out)
        paths = [out]
        if csv_dir is not None:
            paths += write_csv(csv_dir, log)
        return paths


    def save_raw(self, out: Path) -> list[Path]:
        """The raw hostlink bytes of each session next to OUT (OUT.hostlink<i>.bin); they can
        be fed to HostlinkCapture again."""
        with self._lock:
            sessions = list(self._sessions)
        paths = []
        for i, s in enumerate(sessions):
            if s.cap.raw:
                p = out.with_name(f"{out.name}.hostlink{i}.bin")
                p.write_bytes(bytes(s.cap.raw))
                paths.append(p)
        return paths


# ---------------------------------------------------------------------- helpers
_STOP_SIGNALS = {getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)}


def _no_signals(fn: Callable[[], None]) -> None:
    """Run a reader with the stop signals blocked, so the kernel delivers them to the main
    thread, which wakes at once (a signal taken by a reader thread would wait for the main
    thread's next bytecode, and two quick Ctrl-Cs could merge into one)."""
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    fn()


def _close_quietly(port: Any) -> None:
    try:
        port.close()
    except (serial.SerialException, OSError, TypeError, ValueError):
        pass


def _shutdown_quietly(bus: can.BusABC) -> None:
    try:
        bus.shutdown()
    except Exception:  # noqa: BLE001 - python-can raises many types on a vanished device
        pass


def _robot_offset(ticks: list[tuple[np.ndarray, np.ndarray]], si: int,
                  rx_us: int) -> int | None:
    """robot clock - host monotonic clock near rx_us: the largest (t_us - arrival) of the TICKS
    within OFFSET_WINDOW_US (the one that travelled fastest). The frame's own hostlink session
    first, then the next one (a frame that came while the hostlink was reconnecting)."""
    for k in (si, si + 1):
        if not 0 <= k < len(ticks):
            continue
        rx, t = ticks[k]
        if rx.size == 0:
            continue
        i0, i1 = np.searchsorted(rx, [rx_us - OFFSET_WINDOW_US, rx_us + OFFSET_WINDOW_US])
        if i1 > i0:
            return int(np.max(t[i0:i1] - rx[i0:i1]))
    return None


def _merge(logs: list[RunLog]) -> tuple[RunLog, list[str]]:
    """One RunLog from the sessions' (in order). Scans of a session whose geometry differs from
    the first session with scans are left out (a RunLog has one geometry), with a warning."""
    warnings: list[str] = []
    if not logs:
        return HostlinkCapture().runlog(), warnings
    if len(logs) == 1:
        return logs[0], warnings
    with_cycles = [lg for lg in logs if lg.ticks.t_us.size]
    fw_src = [lg for lg in with_cycles if lg.meta["firmware"].get("param_list_complete")]
    base = (fw_src or with_cycles or logs)[-1]
    geo = next(((lg.scans.start_angle_rad, lg.scans.increment_rad, lg.scans.n_beams)
                for lg in logs if lg.scans.t_us.size), None)
    sc_logs = []
    for i, lg in enumerate(logs):
        if not lg.scans.t_us.size:
            continue
        if (lg.scans.start_angle_rad, lg.scans.increment_rad, lg.scans.n_beams) != geo:
            warnings.append(f"session {i}: scan geometry differs from the first; scans left out")
            continue
        sc_logs.append(lg)
    nb = geo[2] if geo else 0
    scans = Scans(
        t_us=_cat([lg.scans.t_us for lg in sc_logs], np.int64),
        arrive_us=_cat([lg.scans.arrive_us for lg in sc_logs], np.int64),
        start_angle_rad=float(geo[0]) if geo else 0.0,
        increment_rad=float(geo[1]) if geo else 0.0,
        range_mm=np.concatenate([lg.scans.range_mm for lg in sc_logs]).astype(np.uint16)
        if sc_logs else np.zeros((0, nb), dtype=np.uint16),
        status=np.concatenate([lg.scans.status for lg in sc_logs]).astype(np.uint8)
        if sc_logs else np.zeros((0, nb), dtype=np.uint8),
    )
    ticks = Ticks(_cat([lg.ticks.t_us for lg in logs], np.int64),
                  _cat([lg.ticks.left for lg in logs], np.uint32),
                  _cat([lg.ticks.right for lg in logs], np.uint32))
    heads = Headings(_cat([lg.headings.t_us for lg in logs], np.int64),
                     _cat([lg.headings.arrive_us for lg in logs], np.int64),
                     _cat([lg.headings.rad for lg in logs], np.float64),
                     _cat([lg.headings.var_rad2 for lg in logs], np.float64))
    ests = [lg.estimate for lg in logs if lg.estimate is not None]
    est = Poses(_cat([e.t_us for e in ests], np.int64), _cat([e.x_m for e in ests], np.float64),
                _cat([e.y_m for e in ests], np.float64),
                _cat([e.theta_rad for e in ests], np.float64),
                np.concatenate([np.asarray(e.cov, dtype=np.float64).reshape(-1, 3, 3)
                                for e in ests]) if ests else np.zeros((0, 3, 3)))
    diags = [d for lg in logs for d in lg.diagnostics]
    return RunLog(meta=dict(base.meta), ticks=ticks, scans=scans, headings=heads, estimate=est,
                  diagnostics=diags), warnings


def _cat(arrs: list[Any], dtype: Any) -> Any:
    if not arrs:
        return np.zeros(0, dtype=dtype)
    return np.concatenate([np.asarray(a).reshape(-1) for a in arrs]).astype(dtype)


# ---------------------------------------------------------------------- status line
class RateMeter:
    """frames/s and kB/s over the last `window_s` seconds of samples."""

    def __init__(self, window_s: float = 2.0) -> None:
        self.window_s = window_s
        self._samples: deque[tuple[float, int, int]] = deque()

    def add(self, st: CaptureStats) -> tuple[float, float]:
        t = st.elapsed_s
        self._samples.append((t, st.frames, st.hl_bytes))
        while len(self._samples) > 2 and t - self._samples[0][0] > self.window_s:
            self._samples.popleft()
        t0, f0, b0 = self._samples[0]
        dt = t - t0
        if dt <= 0.0:
            return 0.0, 0.0
        return (st.frames - f0) / dt, (st.hl_bytes - b0) / dt / 1000.0


def format_status(st: CaptureStats, frames_per_s: float, kb_per_s: float) -> str:
    """One status line: elapsed, rate, frames, lost frames, CRC errors, CAN frames, ..."""
    parts = [f"{st.elapsed_s:7.1f} s"]
    if st.hl_connected is not None:
        parts += [
            f"{frames_per_s:6.1f} frames/s {kb_per_s:6.1f} kB/s",
            f"frames {st.frames}",
            f"lost {st.lost_frames}",
            f"crc {st.crc_errors}",
        ]
        if st.bad_frames:
            parts.append(f"bad {st.bad_frames}")
        parts.append(f"cycles {st.cycles}")
        if st.integ_state is not None:
            parts.append(hl.INTEG_STATE_NAMES.get(st.integ_state, f"state {st.integ_state}"))
        if st.peer_version is not None and st.frames == 0:
            parts.append(f"[robot speaks hostlink v{st.peer_version}, this tool v{hl.VERSION}]")
    if st.can_connected is not None:
        parts.append(f"can {st.can_frames}")
    rec = st.hl_reconnects + st.can_reconnects
    if rec:
        parts.append(f"reconnects {rec}")
    down = [n for n, up in (("hostlink", st.hl_connected), ("CAN", st.can_connected))
            if up is False]
    if down:
        parts.append(f"[{' and '.join(down)} down, waiting]")
    return "  ".join(parts)
