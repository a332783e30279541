"""The MISRA check's cache (tools/misra_report.py): cppcheck's build dir is kept only while no input
of the analysis changed. A header edited under a kept cache left stale per-file dumps beside fresh
ones, and the whole-program rules (5.6, 5.7) then reported one typedef "at two places": a false
failure of make test on an incremental tree, never on a clean clone. Checked on a small tree of its
own: the digest follows every source and header, and the cache is emptied exactly when it moves.
"""

from __future__ import annotations

import os
from pathlib import Path
from types import ModuleType

import pytest
from tool_loader import load_tool


def _tool() -> ModuleType:
    return load_tool("misra_report", "tools/misra_report.py")


@pytest.fixture()
def tree(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[ModuleType, Path]:
    mr = _tool()
    for rel, text in {
        "firmware/core/src/a.c": '#include "lineloc/a.h"\nint a(void) { return A; }\n',
        "firmware/core/src/a_priv.h": "#define A_PRIV 1\n",
        "firmware/core/include/lineloc/a.h": "#define A 1\n",
        "firmware/drivers/src/d.c": "int d(void) { return 0; }\n",
        "firmware/drivers/include/lineloc/d.h": "#define D 1\n",
        "firmware/ports/posix/slcan.c": "int s(void) { return 0; }\n",
    }.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    monkeypatch.setattr(mr, "ROOT", str(tmp_path))
    monkeypatch.chdir(tmp_path)
    return mr, tmp_path


@pytest.mark.parametrize(
    "edited",
    ["firmware/core/include/lineloc/a.h", "firmware/core/src/a_priv.h",
     "firmware/drivers/include/lineloc/d.h", "firmware/core/src/a.c",
     "firmware/ports/posix/slcan.c"],
)
def test_the_digest_follows_every_source_and_header(
    tree: tuple[ModuleType, Path], edited: str
) -> None:
    mr, root = tree
    cmd = ["cppcheck", "--addon=misra"]
    before = mr.inputs_digest(cmd)
    assert mr.inputs_digest(cmd) == before  # deterministic
    (root / edited).write_text((root / edited).read_text() + "/* edited */\n")
    assert mr.inputs_digest(cmd) != before


def test_the_digest_follows_the_command(tree: tuple[ModuleType, Path]) -> None:
    mr, _ = tree
    assert mr.inputs_digest(["cppcheck", "-DX"]) != mr.inputs_digest(["cppcheck", "-DY"])


def test_the_cache_is_kept_while_nothing_changed_and_emptied_when_a_header_did(
    tree: tuple[ModuleType, Path],
) -> None:
    mr, root = tree
    cache = root / "build" / "lint" / "misra-cache"
    cache.mkdir(parents=True)
    (cache / "old.a1.dump").write_text("from an unknown state")
    cmd = ["cppcheck"]
    mr.fresh_cache(str(cache), cmd)
    assert not (cache / "old.a1.dump").exists()  # no stamp: nothing in it can be trusted
    assert (cache / "inputs.sha256").is_file()
    (cache / "a.a1.dump").write_text("this run's")
    mr.fresh_cache(str(cache), cmd)
    assert (cache / "a.a1.dump").is_file()  # the same inputs: kept
    (root / "firmware/core/include/lineloc/a.h").write_text("\n#define A 2\n")
    mr.fresh_cache(str(cache), cmd)
    assert sorted(os.listdir(cache)) == ["inputs.sha256"]
