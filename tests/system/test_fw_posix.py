"""The posix SIL firmware `lineloc-fw` as a black box (docs/sil.md): options and errors, the
lockstep protocol on stdin/stdout with bytes on real ptys, the flash file, python-can's slcan
interface against the firmware's slcan adapter end, and SocketCAN where the kernel has it.

The binary comes from $LINELOC_FW (make / tools/run_tests.sh set it to the ASan build).
"""

from __future__ import annotations

import concurrent.futures
import errno
import os
import re
import select
import socket
import subprocess
import time
import tty
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FW = os.environ.get("LINELOC_FW", str(ROOT / "build" / "fw" / "posix-asan" / "lineloc-fw"))
BANK_SIZE = 16384
LINE_TIMEOUT_S = 10.0  # generous: the ASan build is slow to start
TRACK_ID = 0x0101  # odom.track_m: range [0.05, 5] m, default 0.60 m (docs/config.md)
LLOC_ERR_RANGE = -2  # firmware/core/include/lineloc/types.h
CAN_GET, CAN_SET = 0, 1  # ParamOp (docs/protocol/can.md)

pytestmark = pytest.mark.skipif(
    not os.access(FW, os.X_OK),
    reason=f"lineloc-fw not built at {FW} (make fw-posix; or set LINELOC_FW)",
)


SLCAN_FRAME = re.compile(
    r"^(t[0-9A-F]{3}([0-8])|T[0-9A-F]{8}([0-8])|r[0-9A-F]{3}[0-8]|R[0-9A-F]{8}[0-8])")


# --- helpers ---------------------------------------------------------------------------------


def run_fw(*args: str, stdin: bytes = b"",
           timeout: float = 30.0) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run([FW, *args], input=stdin, capture_output=True, timeout=timeout,
                          check=False)


class Pty:
    """A pty pair owned by the test (the plant's side is the master)."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        tty.setraw(self.master)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)

    def write(self, data: bytes) -> None:
        off = 0
        while off < len(data):
            select.select([], [self.master], [], 1.0)
            try:
                off += os.write(self.master, data[off:])
            except BlockingIOError:
                pass

    def read_exact(self, n: int, timeout: float = 5.0) -> bytes:
        return read_exact(self.master, n, timeout)

    def pending(self, wait: float = 0.2) -> bytes:
        """Whatever arrives within `wait` seconds (must be nothing after an exact read)."""
        out = b""
        end = time.monotonic() + wait
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return out
            r, _, _ = select.select([self.master], [], [], left)
            if r:
                try:
                    out += os.read(self.master, 4096)
                except BlockingIOError:
                    pass

    def close(self) -> None:
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


def read_exact(fd: int, n: int, timeout: float = 5.0) -> bytes:
    out = b""
    end = time.monotonic() + timeout
    while len(out) < n:
        left = end - time.monotonic()
        if left <= 0:
            raise AssertionError(f"only {len(out)} of {n} bytes arrived: {out!r}")
        r, _, _ = select.select([fd], [], [], left)
        if r:
            try:
                out += os.read(fd, n - len(out))
            except BlockingIOError:
                pass
            except OSError as e:  # EIO: the other side closed
                if e.errno != errno.EIO:
                    raise
                time.sleep(0.01)
    return out


class Lockstep:
    """lineloc-fw --plant stdio as a child: one line out per line in."""

    def __init__(self, *args: str) -> None:
        self.p = subprocess.Popen([FW, "--plant", "stdio", *args], stdin=subprocess.PIPE,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        assert self.p.stdout is not None and self.p.stdin is not None
        self._out = self.p.stdout.fileno()
        self._buf = b""

    def line(self, timeout: float = LINE_TIMEOUT_S) -> str:
        end = time.monotonic() + timeout
        while b"\n" not in self._buf:
            left = end - time.monotonic()
            if left <= 0:
                raise AssertionError(
                    f"no line from lineloc-fw in {timeout} s; stderr: {self.stderr_now()}")
            r, _, _ = select.select([self._out], [], [], left)
            if r:
                chunk = os.read(self._out, 4096)
                if not chunk:
                    raise AssertionError(f"lineloc-fw closed stdout; stderr: {self.stderr_now()}")
                self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return line.decode()

    def send(self, text: str) -> None:
        assert self.p.stdin is not None
        self.p.stdin.write(text.encode())
        self.p.stdin.flush()

    def ready(self) -> str:
        line = self.line()
        assert re.fullmatch(r"ready lineloc-fw \S+", line), line
        return line

    def step(self, t_us: int, enc_l: int = 0, enc_r: int = 0, lrf_n: int = 0,
             can_n: int = 0) -> tuple[int, int, int]:
        self.send(f"step {t_us} {enc_l} {enc_r} {lrf_n} {can_n}\n")
        line = self.line()
        m = re.fullmatch(r"done (\d+) (\d+) (\d+) (\d+)", line)
        assert m, line
        assert int(m.group(1)) == t_us
        return int(m.group(2)), int(m.group(3)), int(m.group(4))

    def quit(self) -> None:
        self.send("quit\n")
        assert self.line() == "bye"
        assert self.wait() == 0, self.stderr_now()

    def wait(self, timeout: float = 10.0) -> int:
        return self.p.wait(timeout=timeout)

    def stderr_now(self) -> str:
        if self.p.poll() is None or self.p.stderr is None:
            return "(running)"
        return self.p.stderr.read().decode(errors="replace")

    def finish(self, timeout: float = 10.0) -> tuple[int, str]:
        rc = self.p.wait(timeout=timeout)
        assert self.p.stderr is not None
        return rc, self.p.stderr.read().decode(errors="replace")

    def kill(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait(timeout=10)
        for f in (self.p.stdin, self.p.stdout, self.p.stderr):
            if f is not None:
                f.close()


@pytest.fixture
def ptys() -> Iterator[list[Pty]]:
    made: list[Pty] = []
    yield made
    for p in made:
        p.close()


@pytest.fixture
def procs() -> Iterator[list[Lockstep]]:
    made: list[Lockstep] = []
    yield made
    for p in made:
        p.kill()


def start(procs: list[Lockstep], *args: str) -> Lockstep:
    fw = Lockstep(*args)
    procs.append(fw)
    fw.ready()
    return fw


def slcan_lines(data: bytes) -> list[str]:
    """Split the adapter's output into lines; every one must be a well-formed frame."""
    assert data.endswith(b"\r") or not data, data
    lines = [ln.decode("ascii") for ln in data.split(b"\r")[:-1]]
    for ln in lines:
        m = SLCAN_FRAME.match(ln)
        assert m, f"not an slcan frame line: {ln!r}"
        dlc = int(m.group(2) or m.group(3) or 0)
        head = 5 if ln[0] in "tr" else 10
        expect = head + (0 if ln[0] in "rR" else 2 * dlc)
        assert len(ln) in (expect, expect + 4), ln
    return lines


# --- options and errors ----------------------------------------------------------------------


def test_help_lists_every_option() -> None:
    r = run_fw("--help")
    assert r.returncode == 0
    out = r.stdout.decode()
    for opt in ("--lrf", "--can", "slcan:", "slcan-pty:", "socketcan:", "--hostlink ",
                "--hostlink-pty", "--flash", "--set", "--plant stdio", "--help"):
        assert opt in out, opt
    assert r.stderr == b""


@pytest.mark.parametrize("args, what", [
    (["--lrf", "/nonexistent/lrf"], "--lrf /nonexistent/lrf"),
    (["--hostlink", "/nonexistent/host"], "--hostlink /nonexistent/host"),
    (["--can", "slcan:/nonexistent/can"], "--can slcan:/nonexistent/can"),
    (["--flash", "/nonexistent/dir/flash.bin"], "--flash /nonexistent/dir/flash.bin"),
])
def test_device_that_cannot_be_opened(args: list[str], what: str) -> None:
    r = run_fw(*args, "--plant", "stdio")
    assert r.returncode == 2
    assert r.stdout == b""  # no 'ready' before the devices are open
    last = r.stderr.decode().splitlines()[-1]
    assert last == f"lineloc-fw: error: {what}: No such file or directory"


@pytest.mark.parametrize("args, needle", [
    (["--bogus"], "unknown option '--bogus'"),
    (["-x"], "unknown option '-x'"),
    (["--lrf"], "--lrf needs an argument"),
    (["--plant", "tcp"], "--plant tcp"),
    (["--can", "kvaser:0"], "--can kvaser:0: expected slcan:PATH"),
    (["--can", "slcan:"], "expected slcan:PATH"),
    (["--encoder-bits", "24"], "--encoder-bits 24"),
    (["--set", "novalue"], "--set novalue: expected NAME=VALUE"),
    (["stray"], "unexpected argument 'stray'"),
])
def test_bad_options(args: list[str], needle: str) -> None:
    r = run_fw(*args)
    assert r.returncode == 2
    last = r.stderr.decode().splitlines()[-1]
    assert last.startswith("lineloc-fw: error: ") and needle in last, last
    assert r.stdout == b""


def test_pty_link_refuses_to_replace_a_regular_file(tmp_path: Path) -> None:
    victim = tmp_path / "keep.txt"
    victim.write_text("precious")
    r = run_fw("--hostlink-pty", str(victim), "--plant", "stdio")
    assert r.returncode == 2
    assert "not a symlink" in r.stderr.decode()
    assert victim.read_text() == "precious"


# --- lockstep --------------------------------------------------------------------------------


def test_ready_quit_bye(procs: list[Lockstep]) -> None:
    fw = start(procs)
    assert fw.step(1000) == (0, 0, 0)  # nothing attached: nothing written
    fw.quit()


def test_step_accounting_on_lrf_and_can_ptys(procs: list[Lockstep], ptys: list[Pty]) -> None:
    lrf, can = Pty(), Pty()
    ptys += [lrf, can]
    fw = start(procs, "--lrf", lrf.path, "--can", f"slcan:{can.path}")
    t = 0
    tx_lrf = b""
    for _ in range(5):  # the first steps: whatever the app sends at start-up, counted exactly
        t += 1000
        n_lrf, n_can, n_host = fw.step(t)
        tx_lrf += lrf.read_exact(n_lrf)
        assert can.read_exact(n_can) == b""  # channel closed: no frames, no replies
        assert n_can == 0 and n_host == 0
    assert lrf.pending() == b"" and can.pending() == b""

    # exactly lrf_n bytes are taken per step: 30 written, announced as 10 then 20
    lrf.write(bytes(range(30)))
    for n in (10, 20, 0):
        t += 1000
        n_lrf, n_can, _ = fw.step(t, lrf_n=n)
        lrf.read_exact(n_lrf)
        can.read_exact(n_can)

    # the slcan host opens the channel and sends a frame: replies CR and z, in order, first
    host = b"O\rt1002AABB\r"
    can.write(host)
    t += 1000
    n_lrf, n_can, _ = fw.step(t, can_n=len(host))
    lrf.read_exact(n_lrf)
    out = can.read_exact(n_can)
    assert out.startswith(b"\rz\r"), out
    slcan_lines(out[3:])
    # a command and a malformed line: V answers its version, garbage answers BEL
    host = b"V\r\x01\x02junk\r"
    can.write(host)
    t += 1000
    n_lrf, n_can, _ = fw.step(t, can_n=len(host))
    lrf.read_exact(n_lrf)
    out = can.read_exact(n_can)
    assert re.match(rb"V\d{4}\r\x07", out), out
    slcan_lines(out[out.index(b"\x07") + 1:])
    # run on for a second of plant time: every byte the firmware writes is announced
    for _ in range(100):
        t += 10000
        n_lrf, n_can, n_host = fw.step(t)
        lrf.read_exact(n_lrf)
        slcan_lines(can.read_exact(n_can))
        assert n_host == 0
    assert lrf.pending() == b"" and can.pending() == b""
    fw.quit()


def test_announced_bytes_that_never_come_time_out(procs: list[Lockstep], ptys: list[Pty]) -> None:
    lrf = Pty()
    ptys.append(lrf)
    fw = start(procs, "--lrf", lrf.path)
    lrf.write(b"ab")
    t0 = time.monotonic()
    fw.send("step 1000 0 0 5 0\n")
    rc, err = fw.finish(timeout=15)
    assert rc == 3
    assert "timeout" in err and "2 of 5" in err, err
    assert time.monotonic() - t0 >= 1.9  # it did wait the 2 s


def test_bytes_announced_without_a_device(procs: list[Lockstep]) -> None:
    fw = start(procs)
    fw.send("step 1000 0 0 0 4\n")
    rc, err = fw.finish()
    assert rc == 3 and "can_n 4" in err, err


@pytest.mark.parametrize("t2", [1000, 999, 0])
def test_time_must_increase(procs: list[Lockstep], t2: int) -> None:
    fw = start(procs)
    fw.step(1000)
    fw.send(f"step {t2} 0 0 0 0\n")
    rc, err = fw.finish()
    assert rc == 3
    assert "time does not increase" in err, err


@pytest.mark.parametrize("line", [
    "", "stp 1 0 0 0 0", "step", "step 1 0 0 0", "step 1 0 0 0 0 0", "step -1 0 0 0 0",
    "step 1 0 0 x 0", "step 1 4294967296 0 0 0", "step 18446744073709551616 0 0 0 0",
    "step 1\t0 0 0 0", "STEP 1 0 0 0 0", "step 1 0 0 0 0\r", "step 1 0 0 0 9999999", "x" * 400,
])
def test_malformed_line(procs: list[Lockstep], line: str) -> None:
    fw = start(procs)
    fw.send(line + "\n")
    rc, err = fw.finish()
    assert rc == 3
    assert "error: stdin" in err, err


def test_encoder_values_beyond_16_bits_refused_in_16_bit_mode(procs: list[Lockstep]) -> None:
    fw = start(procs, "--encoder-bits", "16")
    fw.step(1000, 65535, 0)
    fw.send("step 2000 65536 0 0 0\n")
    rc, err = fw.finish()
    assert rc == 3 and "malformed" in err, err


def test_eof_before_quit(procs: list[Lockstep]) -> None:
    fw = start(procs)
    fw.step(1000)
    assert fw.p.stdin is not None
    fw.p.stdin.close()
    rc, err = fw.finish()
    assert rc == 3
    assert "end of file" in err, err


def test_sigterm_exits_cleanly_and_removes_the_link(procs: list[Lockstep], tmp_path: Path) -> None:
    link = tmp_path / "host.pty"
    fw = start(procs, "--hostlink-pty", str(link))
    assert link.is_symlink() and os.path.exists(os.readlink(link))
    fw.p.terminate()
    rc, err = fw.finish()
    assert rc == 128 + 15
    assert "terminated by signal 15" in err
    assert not link.exists() and not link.is_symlink()


def test_hostlink_pty_input_is_taken_without_counting(procs: list[Lockstep],
                                                      tmp_path: Path) -> None:
    link = tmp_path / "host.pty"
    fw = start(procs, "--hostlink-pty", str(link))
    fd = os.open(link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        tty.setraw(fd)
        os.write(fd, b"\x00\x01garbage\x00")  # not a valid hostlink frame: counted by the app
        t = 0
        for _ in range(20):
            t += 5000
            _, _, n_host = fw.step(t)
            read_exact(fd, n_host)
        fw.quit()
    finally:
        os.close(fd)


# --- flash -----------------------------------------------------------------------------------


def test_flash_file_created_erased_and_kept(procs: list[Lockstep], tmp_path: Path) -> None:
    flash = tmp_path / "flash.bin"
    fw = start(procs, "--flash", str(flash))
    fw.step(1000)
    fw.quit()
    data = flash.read_bytes()
    assert len(data) == 2 * BANK_SIZE
    # a NOR image only ever has bits cleared by programming: mark the end of bank 1 as programmed
    # (the config store never reaches it) and check a second run keeps the file, not re-creates it
    marked = data[:-8] + b"\x00" * 8
    flash.write_bytes(marked)
    fw = start(procs, "--flash", str(flash))
    fw.step(1000)
    fw.quit()
    assert flash.read_bytes()[-8:] == b"\x00" * 8


def test_flash_file_of_the_wrong_size_is_refused(tmp_path: Path) -> None:
    flash = tmp_path / "flash.bin"
    flash.write_bytes(b"\xff" * 1000)
    r = run_fw("--flash", str(flash), "--plant", "stdio")
    assert r.returncode == 2
    assert "size 1000 bytes, expected 32768" in r.stderr.decode()
    assert flash.read_bytes() == b"\xff" * 1000


def test_flash_file_in_use_is_refused(procs: list[Lockstep], tmp_path: Path) -> None:
    flash = tmp_path / "flash.bin"
    fw = start(procs, "--flash", str(flash))
    r = run_fw("--flash", str(flash), "--plant", "stdio")
    assert r.returncode == 2 and "in use" in r.stderr.decode()
    fw.quit()


# the config flash and the map store are one bank-file module (bank_file.c): the same rules, each
# message with its own option
BANK_FILES = [("--flash", 2 * BANK_SIZE, "flash image"),
              ("--map-store", 2 * 3 * 131072, "map store")]


@pytest.mark.parametrize("opt, size, noun", BANK_FILES)
def test_bank_file_of_the_wrong_size_is_refused_with_its_option(tmp_path: Path, opt: str, size: int,
                                                                noun: str) -> None:
    f = tmp_path / "bank.bin"
    f.write_bytes(b"\xff" * 1000)
    r = run_fw(opt, str(f), "--plant", "stdio")
    assert r.returncode == 2
    assert r.stderr.decode().splitlines()[-1] == (
        f"lineloc-fw: error: {opt} {f}: size 1000 bytes, expected {size} (2 banks of {size // 2}); "
        f"not a lineloc-fw {noun}?")
    assert f.read_bytes() == b"\xff" * 1000


@pytest.mark.parametrize("opt, size, noun", BANK_FILES)
def test_bank_file_created_erased_then_in_use(procs: list[Lockstep], tmp_path: Path, opt: str,
                                              size: int, noun: str) -> None:
    f = tmp_path / "bank.bin"
    fw = start(procs, opt, str(f))
    assert f.read_bytes() == b"\xff" * size
    r = run_fw(opt, str(f), "--plant", "stdio")
    assert r.returncode == 2
    assert r.stderr.decode().splitlines()[-1].startswith(
        f"lineloc-fw: error: {opt} {f}: in use by another process (")
    fw.quit()


def test_set_refusals_name_the_parameter() -> None:
    r = run_fw("--set", "odom.track_m=99", "--plant", "stdio")
    assert r.returncode == 2
    err = r.stderr.decode()
    assert "odom.track_m" in err and "ERR_RANGE" in err, err
    r = run_fw("--set", "no.such_param=1", "--plant", "stdio")
    assert r.returncode == 2
    assert "no.such_param" in r.stderr.decode() and "ERR_NOT_FOUND" in r.stderr.decode()
    r = run_fw("--set", "odom.track_m=abc", "--plant", "stdio")
    assert r.returncode == 2 and "ERR_FORMAT" in r.stderr.decode()


def _param_exchange(fw: Lockstep, fd: int, t: int, req: object, seq: int) -> tuple[int, object]:
    """Send one hostlink ParamReq (frame seq `seq`), step until the ParamResp that answers it
    (same op, req_seq == seq) arrives; other traffic is skipped."""
    from lineloc.links import hostlink as hl

    enc = hl.Encoder(first_seq=seq)
    dec = hl.Decoder()
    assert isinstance(req, hl.ParamReq)
    os.write(fd, enc.encode(req))
    for _ in range(200):
        t += 10000
        _, _, n_host = fw.step(t)
        for fr in dec.feed(read_exact(fd, n_host)):
            msg = hl.decode_message(fr)
            if isinstance(msg, hl.ParamResp) and msg.req_seq == seq and msg.op == req.op:
                return t, msg
    raise AssertionError("no ParamResp in 2 s of plant time")


def test_parameter_set_and_save_survive_a_restart(procs: list[Lockstep], tmp_path: Path) -> None:
    from lineloc.links import hostlink as hl

    flash = tmp_path / "flash.bin"
    link = tmp_path / "host.pty"
    fw = start(procs, "--flash", str(flash), "--hostlink-pty", str(link))
    fd = os.open(link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        tty.setraw(fd)
        t, resp = _param_exchange(fw, fd, 0, hl.ParamReq(hl.PARAM_SET, hl.VT_F32, TRACK_ID, 0.5),
                                  11)
        assert isinstance(resp, hl.ParamResp) and resp.result == 0
        t, resp = _param_exchange(fw, fd, t, hl.ParamReq(hl.PARAM_SAVE, hl.VT_NONE, 0, 0), 12)
        assert isinstance(resp, hl.ParamResp) and resp.result == 0
        fw.quit()
    finally:
        os.close(fd)
    fw = start(procs, "--flash", str(flash), "--hostlink-pty", str(link))
    fd = os.open(link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        tty.setraw(fd)
        _, resp = _param_exchange(fw, fd, 0, hl.ParamReq(hl.PARAM_GET, hl.VT_NONE, TRACK_ID, 0), 13)
        assert isinstance(resp, hl.ParamResp) and resp.result == 0
        assert resp.value == pytest.approx(0.5, abs=1e-6)
        fw.quit()
    finally:
        os.close(fd)


@pytest.mark.parametrize(("payload", "op", "pid", "result"), [
    (bytes([9, 0, 0x34, 0x12, 0, 0, 0, 0]), 9, 0x1234, -12),     # unknown op: ERR_NOT_FOUND
    (bytes([2, 7, 0x34, 0x12, 0, 0, 0x80, 0x3F]), 2, 0x1234, -1),  # unknown vtype: ERR_ARG
    (bytes([1, 0, 0x34, 0x12]), 1, 0x1234, -9),                   # short: ERR_FORMAT
    (b"", 0xFF, 0, -9),                                           # empty: no op byte
    (bytes([1, 0, 0, 0, 0, 0, 0, 0, 0]), 1, 0, -9),               # long
])
def test_malformed_parameter_requests_are_answered(procs: list[Lockstep], tmp_path: Path,
                                                   payload: bytes, op: int, pid: int,
                                                   result: int) -> None:
    """Issue 15: a PARAM_REQ the robot cannot parse gets a PARAM_RESP with its seq, its op byte
    and the error (it used to get nothing, and the host saw only a timeout)."""
    from lineloc.links import hostlink as hl

    link = tmp_path / "host.pty"
    fw = start(procs, "--hostlink-pty", str(link))
    fd = os.open(link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        tty.setraw(fd)
        os.write(fd, hl.encode_frame(hl.ParamReq.TYPE, 41, payload))
        dec = hl.Decoder()
        got = None
        t = 0
        for _ in range(50):
            t += 10000
            _, _, n_host = fw.step(t)
            for fr in dec.feed(read_exact(fd, n_host)):
                msg = hl.decode_message(fr)
                if isinstance(msg, hl.ParamResp) and msg.req_seq == 41:
                    got = msg
            if got is not None:
                break
        assert got is not None, "no answer"
        # 0x1234 is no parameter: no value in force
        assert (got.op, got.param_id, got.vtype, got.result) == (op, pid, hl.VT_NONE, result)
        fw.quit()
    finally:
        os.close(fd)


# --- python-can's slcan interface against the adapter end -----------------------------------


def test_python_can_slcan_attaches_and_exchanges_frames(procs: list[Lockstep],
                                                        tmp_path: Path) -> None:
    can = pytest.importorskip("can")
    from lineloc.links import can as lcan

    link = tmp_path / "can.pty"
    fw = start(procs, "--can", f"slcan-pty:{link}")
    bus = can.Bus(interface="slcan", channel=str(link), bitrate=500000, sleep_after_open=0)
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=1)
    try:
        # python-can wrote C S6 <empty> O O: 10 bytes; the adapter answers BEL CR CR CR BEL
        t = 100_000
        fw.step(t, can_n=10)
        fut = pool.submit(bus.get_version, 5.0)
        t += 1000
        fw.step(t, can_n=2)  # "V\r"
        assert fut.result(timeout=10) == (10, 6)
        fut2 = pool.submit(bus.get_serial_number, 5.0)
        t += 1000
        fw.step(t, can_n=2)
        assert fut2.result(timeout=10) == "LL01"
        # host -> firmware: a parameter request GET of odom.track_m (0x610, 8 bytes); the
        # firmware answers on 0x611 (ParamResponse), which python-can reads as a frame
        req = lcan.param_request(CAN_GET, 1, TRACK_ID)
        bus.send(req)
        line_len = 1 + 3 + 1 + 2 * len(req.data) + 1
        ext = can.Message(arbitration_id=0x1ABCDEF, is_extended_id=True, data=b"\x01\x02")
        bus.send(ext)
        line_len += 1 + 8 + 1 + 4 + 1
        t += 1000
        fw.step(t, can_n=line_len)
        got = []
        for _ in range(30):  # 3 s of plant time
            t += 100_000
            fw.step(t)
            while (m := bus.recv(timeout=0.05)) is not None:
                got.append(m)
        ids = [m.arbitration_id for m in got]
        assert 0x611 in ids, ids
        resp = next(m for m in got if m.arbitration_id == 0x611)
        sig = lcan.decode_raw(0x611, bytes(resp.data))
        assert sig["ParamId"] == TRACK_ID
        bus.shutdown()  # writes C\r while the pty is still there
        fw.quit()
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
        try:
            bus.shutdown()
        except can.CanError:
            pass  # the firmware (and with it the pty) is already gone


def _wait_for(path: Path, timeout: float = LINE_TIMEOUT_S) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        assert time.monotonic() < end, f"{path} never appeared"
        time.sleep(0.02)


def test_free_running_python_can_and_sigint(tmp_path: Path) -> None:
    """Without --plant: the firmware runs on its own clock and answers python-can at once."""
    can = pytest.importorskip("can")
    from lineloc.links import can as lcan

    link = tmp_path / "can.pty"
    p = subprocess.Popen([FW, "--can", f"slcan-pty:{link}"], stdin=subprocess.DEVNULL,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _wait_for(link)
        bus = can.Bus(interface="slcan", channel=str(link), bitrate=500000, sleep_after_open=0)
        try:
            assert bus.get_version(5.0) == (10, 6)
            # the direction host -> firmware: a parameter request is answered on 0x611
            data = bytes(lcan.param_request(CAN_SET, 1, TRACK_ID).data)
            bus.send(can.Message(arbitration_id=0x610, is_extended_id=False, data=data))
            end = time.monotonic() + 5.0
            ids = []
            while 0x611 not in ids and time.monotonic() < end:
                m = bus.recv(timeout=0.1)
                if m is not None:
                    ids.append(m.arbitration_id)
            assert 0x611 in ids, ids
        finally:
            bus.shutdown()
        p.send_signal(2)
        out, err = p.communicate(timeout=10)
        assert p.returncode == 128 + 2, err
        assert out == b""  # stdout carries only protocol lines, and there is no protocol here
        assert b"terminated by signal 2" in err
        assert not link.is_symlink()
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate(timeout=10)


# --- SocketCAN -------------------------------------------------------------------------------


def _af_can_error() -> str | None:
    """None when this kernel has AF_CAN, else the error text."""
    if not hasattr(socket, "AF_CAN"):
        return "python has no AF_CAN"
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError as e:
        return f"this kernel has no AF_CAN (errno {e.errno}: {e.strerror})"
    s.close()
    return None


def test_socketcan_without_af_can_fails_clearly() -> None:
    if _af_can_error() is None:
        pytest.skip("this kernel has AF_CAN: the failure path cannot be shown here")
    r = run_fw("--can", "socketcan:vcan0", "--plant", "stdio")
    assert r.returncode == 2
    err = r.stderr.decode()
    assert "lineloc-fw: error: --can socketcan:vcan0: this kernel has no SocketCAN" in err, err
    assert "slcan-pty" in err
    assert r.stdout == b""


@pytest.mark.skipif(_af_can_error() is not None or not Path("/sys/class/net/vcan0").exists(),
                    reason="needs SocketCAN and a vcan0 interface: "
                    f"{_af_can_error() or 'no vcan0'}")
def test_socketcan_exchanges_frames(procs: list[Lockstep]) -> None:
    can = pytest.importorskip("can")
    fw = start(procs, "--can", "socketcan:vcan0")
    with can.Bus(interface="socketcan", channel="vcan0") as bus:
        bus.send(can.Message(arbitration_id=0x610, is_extended_id=False, data=bytes(8)))
        t = 100_000
        fw.step(t, can_n=1)  # with SocketCAN, can_n and can_tx count frames
        sent = 0
        for _ in range(10):
            t += 100_000
            sent += fw.step(t)[1]
        got = 0
        while bus.recv(timeout=0.1) is not None:
            got += 1
        assert got == sent
    fw.quit()


# --- invalid parameter sets over the wire: refused with the result code, old value kept -------

def test_invalid_parameter_over_hostlink_refused_old_value_kept(procs: list[Lockstep],
                                                                 tmp_path: Path) -> None:
    from lineloc.links import hostlink as hl

    link = tmp_path / "host.pty"
    fw = start(procs, "--hostlink-pty", str(link))
    fd = os.open(link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        tty.setraw(fd)
        t, resp = _param_exchange(fw, fd, 0, hl.ParamReq(hl.PARAM_SET, hl.VT_F32, TRACK_ID, 99.0),
                                  21)
        assert isinstance(resp, hl.ParamResp)
        assert resp.result == LLOC_ERR_RANGE
        assert resp.value == pytest.approx(0.60, abs=1e-6)  # the answer carries the old value
        t, resp = _param_exchange(fw, fd, t, hl.ParamReq(hl.PARAM_SET, hl.VT_F32, TRACK_ID,
                                                         float("nan")), 22)
        assert isinstance(resp, hl.ParamResp) and resp.result != 0
        _, resp = _param_exchange(fw, fd, t, hl.ParamReq(hl.PARAM_GET, hl.VT_NONE, TRACK_ID, 0),
                                  23)
        assert isinstance(resp, hl.ParamResp) and resp.result == 0
        assert resp.value == pytest.approx(0.60, abs=1e-6)
        fw.quit()
    finally:
        os.close(fd)


def _can_param(fw: Lockstep, fd: int, t: int, op: int, seq: int, value: float) -> tuple[int, dict]:
    """Write one ParamRequest for odom.track_m as an slcan line (the plant side of the adapter),
    step until the ParamResponse with the same sequence number comes back, decode it."""
    from lineloc.links import can as lcan

    req = lcan.param_request(op, seq, TRACK_ID, value)
    line = f"t{req.arbitration_id:03X}{len(req.data)}{bytes(req.data).hex().upper()}\r".encode()
    os.write(fd, line)
    t += 1000
    _, can_tx, _ = fw.step(t, can_n=len(line))
    out = read_exact(fd, can_tx) if can_tx else b""
    for _ in range(50):
        for ln in out.split(b"\r"):
            if ln.startswith(b"t611"):
                sig = lcan.decode_raw(0x611, bytes.fromhex(ln[5:].decode()))
                if sig["ParamSeq"] == seq:
                    return t, sig
        t += 100_000
        _, can_tx, _ = fw.step(t)
        out = read_exact(fd, can_tx) if can_tx else b""
    raise AssertionError("no ParamResponse in 5 s of plant time")


def test_invalid_parameter_over_can_refused_old_value_kept(procs: list[Lockstep],
                                                            tmp_path: Path) -> None:
    link = tmp_path / "can.pty"
    fw = start(procs, "--can", f"slcan-pty:{link}")
    fd = os.open(link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        tty.setraw(fd)
        os.write(fd, b"O\r")  # open the adapter, as a host does
        _, can_tx, _ = fw.step(1000, can_n=2)  # before the first cycle: only the reply
        assert read_exact(fd, can_tx) == b"\r"
        t, sig = _can_param(fw, fd, 1000, CAN_SET, 5, 99.0)  # SET odom.track_m = 99 m
        assert sig["ParamResult"] == LLOC_ERR_RANGE and sig["ParamId"] == TRACK_ID, repr(sig)
        assert sig["ParamValue"] == pytest.approx(0.60, abs=1e-6)
        t, sig = _can_param(fw, fd, t, CAN_GET, 6, 0.0)
        assert sig["ParamResult"] == 0 and sig["ParamValue"] == pytest.approx(0.60, abs=1e-6)
        t, sig = _can_param(fw, fd, t, CAN_SET, 7, 0.75)  # a valid SET still works afterwards
        assert sig["ParamResult"] == 0 and sig["ParamValue"] == pytest.approx(0.75, abs=1e-6)
        fw.quit()
    finally:
        os.close(fd)
