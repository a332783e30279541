"""The CLI's errors (issue 15, item 3; docs/cli.md): every output path checked before any work,
never a traceback, a zero-cycle log refused, an option nothing reads refused, the firmware's own
refusal shown, exit status 2 for a bad command line and 1 for a runtime error.

The path and traceback cases run `python -m lineloc.cli.main` in a subprocess: what matters is
what a user sees on the terminal, and that nothing escapes as a Python traceback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lineloc.cli.errors import EXIT_RUNTIME, EXIT_USAGE, UsageError, UserError, classify
from lineloc.cli.main import main

HOST = Path(__file__).resolve().parents[2] / "host"
TUNE = ["--param", "lines.dist_thresh_m=0.02:0.08", "--grid", "2", "--jobs", "1"]


def cli(*argv: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HOST), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return subprocess.run([sys.executable, "-m", "lineloc.cli.main", *map(str, argv)],
                          capture_output=True, text=True, timeout=300, check=False, env=env,
                          cwd=cwd)


def assert_error(r: subprocess.CompletedProcess[str], status: int, *words: str) -> None:
    """One clean `error:` line with these words, this exit status, and no traceback."""
    assert "Traceback" not in r.stderr, r.stderr
    assert "internal error" not in r.stderr, r.stderr
    assert r.returncode == status, (r.returncode, r.stdout, r.stderr)
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("error: "), r.stderr
    for w in words:
        assert w in last, (w, last)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A short simulated log, the same log with zero cycles, a floor plan and its map file, a
    folder and a plain file (to stand where the other is meant)."""
    from lineloc.logs.mcap_io import read_mcap, write_mcap
    from lineloc.logs.model import Ticks

    d = tmp_path_factory.mktemp("cli_errors")
    log_path = d / "run.mcap"
    assert main(["sim", str(log_path), "--duration", "3", "--people", "0"]) == 0
    log = read_mcap(log_path)
    none = np.zeros(0, np.int64)
    log.ticks = Ticks(none, np.zeros(0, np.uint32), np.zeros(0, np.uint32))
    empty = d / "empty.mcap"
    write_mcap(empty, log)
    plan = d / "plan.csv"
    plan.write_text("0,0,4,0\n4,0,4,3\n4,3,0,3\n0,3,0,0\n")
    map_path = d / "room.map"
    assert main(["map", "import", str(plan), "--out", str(map_path)]) == 0
    folder = d / "folder"
    folder.mkdir()
    plain = d / "plain.txt"
    plain.write_text("not a folder\n")
    return {"log": log_path, "empty": empty, "plan": plan, "map": map_path, "dir": folder,
            "file": plain, "tmp": d}


# --- an output path that cannot be written: found before the work, exit 1 ----------------------

FILE_OUTPUTS = [  # (argv with OUT where the file goes, what would otherwise run first)
    ["sim", "OUT", "--duration", "2"],
    ["replay", "LOG", "--out", "OUT"],
    ["tune", "LOG", *TUNE, "--out", "OUT"],
    ["tune", "LOG", *TUNE, "--table", "OUT"],
    ["tune", "LOG", *TUNE, "--replay-out", "OUT"],
    ["calibrate", "LOG", "--out", "OUT"],
    ["map", "import", "PLAN", "--out", "OUT"],
    ["map", "build", "LOG", "--out", "OUT"],
    ["map", "index", "MAP", "--out", "OUT"],
    ["map", "show", "MAP", "--out", "OUT"],
    ["import", "LOG", "--format", "carmen", "--out", "OUT"],
    ["config", "dump", "OUT", "--port", "NOPORT"],  # checked before the robot is asked
    ["capture", "OUT.mcap", "--port", "NOPORT"],
    ["capture", "X.mcap", "-i", "virtual", "-c", "cli-errors", "--can-log", "OUT.asc"],
]
DIR_OUTPUTS = [
    ["sim", "X.mcap", "--duration", "2", "--csv", "OUT"],
    ["replay", "LOG", "--csv", "OUT"],
    ["plot", "LOG", "--out", "OUT"],
    ["demo", "--in-process", "--out", "OUT"],
    ["capture", "X.mcap", "--port", "NOPORT", "--csv", "OUT"],
]


def _argv(template: list[str], files: dict[str, Path], out: Path) -> list[str]:
    subst = {"LOG": str(files["log"]), "PLAN": str(files["plan"]), "MAP": str(files["map"]),
             "NOPORT": str(files["tmp"] / "no-such-port"), "OUT": str(out),
             "OUT.mcap": str(out), "OUT.asc": str(out),
             "X.mcap": str(files["tmp"] / "unused.mcap")}
    return [subst.get(a, a) for a in template]


def _ids(cases: list[list[str]]) -> list[str]:
    return [" ".join(a for a in c if a not in TUNE) for c in cases]


def _name(template: list[str], stem: str) -> str:
    """A name the command takes for OUT (capture wants .mcap, --can-log .asc)."""
    if "OUT.asc" in template:
        return f"{stem}.asc"
    return f"{stem}.mcap" if "OUT.mcap" in template else stem


@pytest.mark.parametrize("template", FILE_OUTPUTS, ids=_ids(FILE_OUTPUTS))
def test_a_directory_where_a_file_is_meant(files: dict[str, Path], template: list[str]) -> None:
    out = files["tmp"] / _name(template, "d")
    out.mkdir(exist_ok=True)
    r = cli(*_argv(template, files, out))
    assert_error(r, EXIT_RUNTIME, str(out), "is a directory")
    assert r.stdout == ""  # nothing ran: no search, no replay, no robot asked
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("template", FILE_OUTPUTS + DIR_OUTPUTS,
                         ids=_ids(FILE_OUTPUTS) + _ids(DIR_OUTPUTS))
def test_a_missing_folder_is_refused_not_created(files: dict[str, Path],
                                                 template: list[str]) -> None:
    missing = files["tmp"] / "no-such-folder"
    out = missing / "sub" / _name(template, "x")
    r = cli(*_argv(template, files, out))
    assert_error(r, EXIT_RUNTIME, "no such directory")
    assert r.stdout == ""
    assert not missing.exists()


@pytest.mark.parametrize("template", DIR_OUTPUTS, ids=_ids(DIR_OUTPUTS))
def test_a_file_where_a_folder_is_meant(files: dict[str, Path], template: list[str]) -> None:
    r = cli(*_argv(template, files, files["file"]))
    assert_error(r, EXIT_RUNTIME, str(files["file"]), "not a directory")
    assert r.stdout == ""
    assert files["file"].read_text() == "not a folder\n"


def test_a_file_in_the_middle_of_a_path(files: dict[str, Path]) -> None:
    r = cli("replay", files["log"], "--out", files["file"] / "x.mcap")
    assert_error(r, EXIT_RUNTIME, "is not a directory")


def test_an_output_folder_itself_is_created(files: dict[str, Path]) -> None:
    """Only the folder named: its parent exists (plot --out, replay --csv)."""
    out = files["tmp"] / "new-csv"
    assert main(["replay", str(files["log"]), "--csv", str(out)]) == 0
    assert (out / "estimate.csv").is_file()


# --- inputs that are not what they should be: no traceback either -----------------------------

@pytest.mark.parametrize("argv", [
    ["replay", "DIR"], ["plot", "DIR"], ["tune", "DIR", *TUNE], ["calibrate", "DIR"],
    ["map", "build", "DIR", "--out", "X"], ["map", "show", "DIR", "--out", "X.png"],
    ["map", "index", "DIR", "--out", "X"], ["map", "import", "DIR", "--out", "X"],
    ["import", "DIR", "--out", "X.mcap"], ["replay", "LOG", "--config", "DIR"],
    ["replay", "LOG", "--map", "DIR"], ["config", "load", "DIR", "--port", "NOPORT"],
    ["map", "upload", "DIR", "--port", "NOPORT"], ["replay", "FILE"], ["plot", "FILE"],
    ["map", "show", "FILE", "--out", "X.png"], ["replay", "MISSING"],
], ids=lambda a: " ".join(a[:3]))
def test_bad_inputs_are_one_error_line(files: dict[str, Path], argv: list[str]) -> None:
    subst = {"DIR": str(files["dir"]), "FILE": str(files["file"]), "LOG": str(files["log"]),
             "MISSING": str(files["tmp"] / "missing.mcap"),
             "NOPORT": str(files["tmp"] / "no-such-port"), "X": str(files["tmp"] / "x.map"),
             "X.png": str(files["tmp"] / "x.png"), "X.mcap": str(files["tmp"] / "x.mcap")}
    r = cli(*[subst.get(a, a) for a in argv])
    assert_error(r, EXIT_RUNTIME)
    for k in ("X", "X.png", "X.mcap"):
        assert not Path(subst[k]).exists()


# --- a log with zero cycles: an error, and no output files -------------------------------------

@pytest.mark.parametrize("argv", [
    ["replay", "EMPTY", "--out", "OUT/r.mcap", "--csv", "OUT/csv"],
    ["plot", "EMPTY", "--out", "OUT/png"],
    ["tune", "EMPTY", *TUNE, "--out", "OUT/best.toml", "--table", "OUT/t.csv"],
    ["calibrate", "EMPTY", "--out", "OUT/cal.toml"],
    ["map", "build", "EMPTY", "--out", "OUT/m.map"],
    ["map", "show", "MAP", "--log", "EMPTY", "--out", "OUT/m.png"],
], ids=lambda a: " ".join(a[:2]))
def test_a_zero_cycle_log_is_an_error(files: dict[str, Path], tmp_path: Path,
                                      argv: list[str]) -> None:
    def sub(a: str) -> str:
        if a in ("EMPTY", "MAP"):
            return str(files[a.lower()])
        return str(tmp_path / a[4:]) if a.startswith("OUT/") else a

    r = cli(*[sub(a) for a in argv])
    assert_error(r, EXIT_RUNTIME, "no cycles")
    assert list(tmp_path.iterdir()) == []


# --- options nothing would read: usage errors --------------------------------------------------

@pytest.mark.parametrize("argv, words", [
    (["sim", "X.mcap", "--duration", "2", "--set", "lines.n1=9"], ("--set", "--firmware")),
    (["replay", "LOG", "--map-sigma", "0.1"], ("--map-sigma", "--given-map")),
    (["replay", "LOG", "--map", "MAP", "--map-sigma-perp", "0.01"], ("--map-sigma",)),
    (["tune", "LOG", *TUNE, "--seed", "3"], ("--seed", "--random")),
    (["tune", "LOG", *TUNE, "--map-sigma-angle", "0.1"], ("--map-sigma", "--given-map")),
    (["calibrate", "LOG", "--mode", "lrf"], ("--mode", "--from localizer")),
    (["plot", "LOG", "--what", "trajectory", "--scan", "1"], ("--scan",)),
    (["plot", "LOG", "--what", "nis", "--every", "3"], ("--every",)),
    (["map", "show", "MAP", "--out", "X.png", "--every", "3"], ("--every", "--log")),
    (["map", "import", "PLAN", "--out", "X", "--index", "never", "--cell", "2"], ("--cell",)),
    (["config", "load", "PLAN", "--port", "NOPORT", "--dry-run", "--save"], ("--save",)),
    (["demo", "--in-process", "--jobs", "2"], ("--jobs", "--in-process")),
    (["demo", "--in-process", "--firmware", "FILE"], ("--firmware",)),
    (["demo", "--camera-position", "true"], ("--camera-position", "--camera images")),
], ids=lambda a: " ".join(a[:1] + a[-2:]) if isinstance(a, list) else None)
def test_an_option_nothing_reads_is_a_usage_error(files: dict[str, Path], argv: list[str],
                                                  words: tuple[str, ...]) -> None:
    subst = {"LOG": str(files["log"]), "MAP": str(files["map"]), "PLAN": str(files["plan"]),
             "FILE": str(files["file"]), "NOPORT": str(files["tmp"] / "no-such-port"),
             "X": str(files["tmp"] / "x.map"), "X.png": str(files["tmp"] / "x.png"),
             "X.mcap": str(files["tmp"] / "x.mcap")}
    r = cli(*[subst.get(a, a) for a in argv])
    assert_error(r, EXIT_USAGE, *words)
    assert r.stdout == ""
    for k in ("X", "X.png", "X.mcap"):
        assert not Path(subst[k]).exists()


# --- exit status: 2 for the command line, 1 for the work ---------------------------------------

@pytest.mark.parametrize("argv, status, words", [
    (["replay"], EXIT_USAGE, ("required",)),  # argparse's own
    (["no-such-command"], EXIT_USAGE, ("invalid choice",)),
    (["replay", "LOG", "--set", "lines.n1"], EXIT_USAGE, ("NAME=VALUE",)),
    (["replay", "LOG", "--set", "lines.n1=abc"], EXIT_USAGE, ("not a number",)),
    (["replay", "LOG", "--set", "lines.nn1=5"], EXIT_USAGE, ("no such parameter", "lines.n1")),
    (["replay", "LOG", "--set", "lines.n1=9999"], EXIT_RUNTIME, ("lines.n1", "ERR_RANGE")),
    (["tune", "LOG", "--param", "lines.n1"], EXIT_USAGE, ("NAME=LO:HI",)),
    (["tune", "LOG", "--param", "lines.nope=1:2"], EXIT_USAGE, ("unknown parameter",)),
    (["sim", "X.mcap", "--firmware", "--set", "garbage"], EXIT_USAGE, ("NAME=VALUE",)),
    (["sim", "X.mcap", "--firmware", "--set", "lines.nn1=5"], EXIT_USAGE,
     ("no such parameter", "lines.n1")),
    (["sim", "X.mcap", "--world", "attic"], EXIT_USAGE, ("unknown world",)),
    (["replay", "LOG", "--pose0", "1,2"], EXIT_USAGE, ("--pose0",)),
    (["tune", "LOG", *TUNE, "--out", "X", "--table", "X"], EXIT_USAGE, ("different files",)),
    (["camera"], EXIT_USAGE, ("--folder --video --sim",)),
    (["camera", "--sim", "attic"], EXIT_USAGE, ("unknown world",)),
    (["camera", "--sim", "paper_room", "--rate", "0"], EXIT_USAGE, ("--rate",)),
    (["camera", "--sim", "paper_room", "--count", "-1"], EXIT_USAGE, ("--count",)),
    (["camera", "--folder", "X", "--paper-phi0", "0"], EXIT_RUNTIME, ("not a directory",)),
    (["camera", "--sim", "paper_room", "--duration", "0.4", "--no-pace", "--interface",
      "no-such-if"], EXIT_RUNTIME, ("cannot open CAN bus",)),
    (["camera", "--folder", "X", "--position-from-bus", "--paper-phi0", "0"], EXIT_USAGE,
     ("--position-from-bus",)),
    (["camera", "--sim", "paper_room", "--landmark-radius", "-1"], EXIT_USAGE,
     ("--landmark-radius",)),
    (["camera", "--video", "X", "--paper-phi0", "0"], EXIT_RUNTIME, ("cannot open video",)),
    (["demo", "--camera", "images", "--in-process"], EXIT_USAGE, ("--camera images",
                                                                   "--in-process")),
    (["demo", "--camera", "pictures"], EXIT_USAGE, ("invalid choice",)),
], ids=lambda a: " ".join(a[:1] + a[-2:]) if isinstance(a, list) else None)
def test_exit_status(files: dict[str, Path], argv: list[str], status: int,
                     words: tuple[str, ...]) -> None:
    subst = {"LOG": str(files["log"]), "X": str(files["tmp"] / "x.out"),
             "X.mcap": str(files["tmp"] / "x.mcap")}
    r = cli(*[subst.get(a, a) for a in argv])
    assert "Traceback" not in r.stderr
    assert r.returncode == status, r.stderr
    for w in words:
        assert w in r.stderr, (w, r.stderr)


def test_the_firmwares_refusal_reaches_the_user(files: dict[str, Path]) -> None:
    from lineloc.sim.plant import firmware_path

    if not firmware_path().is_file():
        pytest.skip(f"lineloc-fw not built ({firmware_path()}): make fw-posix")
    out = files["tmp"] / "fw.mcap"
    r = cli("sim", out, "--duration", "2", "--firmware", "--set", "lines.n1=9999")
    assert_error(r, EXIT_RUNTIME, "lineloc-fw: --set lines.n1=9999",
                 "parameter 'lines.n1': out of range, refused (ERR_RANGE)")
    assert "closed its stdout" not in r.stderr
    assert not out.exists()


# --- the one place that maps exceptions to exit status -----------------------------------------

def test_classify_maps_the_projects_exceptions() -> None:
    from lineloc.core import CoreError
    from lineloc.tune import SpecError

    assert classify(UsageError("u")) == (EXIT_USAGE, "u")
    assert classify(UserError("r")) == (EXIT_RUNTIME, "r")
    assert classify(SpecError("--param x")) == (EXIT_USAGE, "--param x")
    assert classify(CoreError(-2, "refused"))[0] == EXIT_RUNTIME
    assert classify(IsADirectoryError(21, "Is a directory", "d")) == (EXIT_RUNTIME,
                                                                      "d: Is a directory")
    assert classify(TimeoutError("no ack"))[0] == EXIT_RUNTIME
    status, text = classify(KeyError("x"))
    assert status == EXIT_RUNTIME and text.startswith("internal error: KeyError")


def test_a_bug_is_one_line_and_debug_shows_the_traceback(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from lineloc.cli import core_info

    def boom(args: object) -> int:
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(core_info, "run", boom)
    assert main(["core-info"]) == EXIT_RUNTIME
    err = capsys.readouterr().err
    assert err.startswith("error: internal error: ZeroDivisionError") and "Traceback" not in err
    assert main(["--debug", "core-info"]) == EXIT_RUNTIME
    assert "Traceback" in capsys.readouterr().err
