"""The call-cycle check (tools/lint/call_cycles.py, make lint-c): its graph functions on tables of
symbols, and the whole tool on objects compiled here, one pair of files calling each other on
purpose (it must fail and name both files and the symbols) and one pair calling one way (clean).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest
from tool_loader import load_tool

ROOT = Path(__file__).resolve().parents[2]


def _tool() -> ModuleType:
    return load_tool("call_cycles", "tools/lint/call_cycles.py")


cc = _tool()


def test_components_are_the_cycles_and_nothing_else() -> None:
    graph = {
        "a.c": {"b.c": {"fb"}},
        "b.c": {"c.c": {"fc"}, "d.c": {"fd"}},
        "c.c": {"a.c": {"fa"}},
        "d.c": {},                          # used by the cycle, in none
        "e.c": {"f.c": {"ff"}},
        "f.c": {"e.c": {"fe"}},             # a second, separate cycle
        "g.c": {"a.c": {"fa"}},             # calls into a cycle, not part of it
    }
    assert cc.components(graph) == [["a.c", "b.c", "c.c"], ["e.c", "f.c"]]
    assert cc.closed_path(graph, ["a.c", "b.c", "c.c"]) == ["a.c", "b.c", "c.c", "a.c"]
    one_way = {"app.c": {"app_hl_tx.c": {"x"}, "app_util.c": {"y"}},
               "app_hl_tx.c": {"app_util.c": {"z"}}}
    assert cc.components(one_way) == []


def test_a_strong_definition_wins_over_a_weak_one() -> None:
    # startup.c's weak default handler h and the port's own h: a user of h uses the port only
    symbols = {
        "startup.c": ({"reset"}, {"h"}, {"main"}),
        "port.c": ({"h", "main"}, set(), set()),
        "user.c": (set(), set(), {"h"}),
        "weak_only.c": (set(), {"w"}, set()),
        "w_user.c": (set(), set(), {"w"}),
    }
    g = cc.build_graph(symbols)
    assert g["user.c"] == {"port.c": {"h"}}
    assert g["startup.c"] == {"port.c": {"main"}}
    assert g["w_user.c"] == {"weak_only.c": {"w"}}
    assert cc.components(g) == []


def test_source_name_is_the_path_after_obj() -> None:
    assert cc.source_name("build/x/fw/posix/obj/firmware/app/src/app.o") == "firmware/app/src/app.c"
    assert cc.source_name("lib/thing.o") == "lib/thing.c"


def _compile(tmp: Path, sources: dict[str, str]) -> list[str]:
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("no gcc")
    objs = []
    for name, text in sources.items():
        src = tmp / name
        src.write_text(text)
        obj = tmp / "obj" / "demo" / name.replace(".c", ".o")
        obj.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run([gcc, "-c", str(src), "-o", str(obj)], check=True)
        objs.append(str(obj))
    return objs


def test_a_pair_calling_each_other_fails_with_both_files(tmp_path: Path) -> None:
    objs = _compile(tmp_path, {
        "orch.c": "int part_step(int x);\n"
                  "int orch_helper(int x) { return x + 1; }\n"
                  "int orch_run(int x) { return part_step(x); }\n",
        "part.c": "int orch_helper(int x);\n"
                  "int part_step(int x) { return orch_helper(x) * 2; }\n",
    })
    r = subprocess.run([sys.executable, str(ROOT / "tools/lint/call_cycles.py"), "--group", "demo",
                        *objs], capture_output=True, text=True, check=False)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "call-cycles: demo: cycle: demo/orch.c -> demo/part.c -> demo/orch.c" in r.stdout
    assert "demo/part.c -> demo/orch.c: orch_helper" in r.stdout
    assert "demo/orch.c -> demo/part.c: part_step" in r.stdout


def test_the_same_pair_one_way_passes(tmp_path: Path) -> None:
    # the helper moved into its own file, below both
    objs = _compile(tmp_path, {
        "orch.c": "int part_step(int x);\n"
                  "int orch_run(int x) { return part_step(x); }\n",
        "part.c": "int util_helper(int x);\n"
                  "int part_step(int x) { return util_helper(x) * 2; }\n",
        "util.c": "int util_helper(int x) { return x + 1; }\n",
    })
    r = subprocess.run([sys.executable, str(ROOT / "tools/lint/call_cycles.py"), "--group", "demo",
                        *objs], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.strip() == "call-cycles: demo: 3 files, 2 file-to-file references, no cycle"


def test_usage_errors() -> None:
    r = subprocess.run([sys.executable, str(ROOT / "tools/lint/call_cycles.py"), "a.o"],
                       capture_output=True, text=True, check=False)
    assert r.returncode != 0 and "usage:" in r.stderr
    r = subprocess.run([sys.executable, str(ROOT / "tools/lint/call_cycles.py"), "--group", "x"],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 2 and "no object files" in r.stderr
