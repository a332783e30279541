"""The errors a subcommand raises for the user, and the one place that turns any exception into
an `error: ...` line and an exit status (docs/cli.md, "Exit status"). One module, so that
`python -m lineloc.cli.main` and the `lineloc` script see the same classes.

- 2, usage: the command line itself is wrong, found before anything is read, opened, written or
  sent: argparse's own errors, an option value outside its documented range, options that
  exclude each other, an option that nothing would read, a malformed `--set`/`--param`.
- 1, runtime: the command line was fine but the work failed: a file that cannot be read or
  written (including an output path that is a directory or lacks its parent folder), a log with
  no cycles, a value the parameter table / the firmware / the robot refuses, a robot that does
  not answer, the C core library missing.
"""

from __future__ import annotations

import sys

EXIT_OK = 0
EXIT_RUNTIME = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class UserError(Exception):
    """An error the user can act on: printed as `error: ...`, exit status 1."""

    exit_status = EXIT_RUNTIME


class UsageError(UserError):
    """A bad command line (a malformed --param, an option out of range or unused): `error: ...`,
    exit status 2."""

    exit_status = EXIT_USAGE


# The project's own exceptions that reach the user as runtime errors (exit 1) if a subcommand
# lets one through: a library's message is already written for the user. Looked up only in the
# modules already imported (an exception of a module never imported cannot have been raised).
RUNTIME_ERRORS = (
    ("lineloc.core", "CoreLibraryError"),
    ("lineloc.core", "CoreError"),
    ("lineloc.params", "ParamError"),
    ("lineloc.config_file", "ConfigFileError"),
    ("lineloc.mapfile", "MapFileError"),
    ("lineloc.calibrate", "CalibrationError"),
    ("lineloc.datasets", "DatasetError"),
    ("lineloc.capture", "CaptureError"),
    ("lineloc.sim.plant", "PlantError"),
    ("lineloc.logs.mcap_io", "LogFormatError"),
    ("lineloc.logs.reading", "LogImportError"),
    ("lineloc.links.can", "CanCodecError"),
    ("lineloc.links.can", "CanBusError"),
    ("lineloc.links.serial_link", "SerialLinkError"),
    ("lineloc.links.hostlink", "HostlinkError"),
    ("lineloc.links.map_upload", "MapUploadError"),
    ("lineloc.camera.sources", "SourceError"),
)
# ... and those that mean a bad command line (exit 2)
USAGE_ERRORS = (("lineloc.tune", "SpecError"),)


def _is_one_of(exc: BaseException, specs: tuple[tuple[str, str], ...]) -> bool:
    for mod, name in specs:
        cls = getattr(sys.modules.get(mod), name, None)
        if isinstance(cls, type) and isinstance(exc, cls):
            return True
    return False


def _os_text(exc: OSError) -> str:
    """`PATH: Is a directory` rather than `[Errno 21] Is a directory: 'PATH'`."""
    what = exc.strerror or str(exc)
    if exc.filename is not None:
        return f"{exc.filename}: {what}"
    return what


def classify(exc: BaseException) -> tuple[int, str]:
    """(exit status, message after `error: `) for any exception a subcommand raised."""
    if isinstance(exc, UserError):
        return exc.exit_status, str(exc)
    if _is_one_of(exc, USAGE_ERRORS):
        return EXIT_USAGE, str(exc)
    if _is_one_of(exc, RUNTIME_ERRORS):
        return EXIT_RUNTIME, str(exc)
    if isinstance(exc, TimeoutError):
        return EXIT_RUNTIME, f"no answer in time: {exc}"
    if isinstance(exc, OSError):
        return EXIT_RUNTIME, _os_text(exc)
    # a bug: still one line; --debug shows where
    return EXIT_RUNTIME, (f"internal error: {type(exc).__name__}: {exc} (this is a bug in "
                          "lineloc: run again with --debug for the traceback, and report it)")
