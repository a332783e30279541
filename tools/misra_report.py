#!/usr/bin/env python3
"""MISRA C:2012 check of firmware/core and firmware/drivers (and the slcan codec of the posix port,
which was a driver before issue 15 moved it there) with cppcheck's misra addon.

    tools/misra_report.py --check [--build DIR]     fail on a mandatory or required finding that no
                                                   deviation below covers (make lint-c, make test)
    tools/misra_report.py --write docs/misra.md    the report: per rule its category, count and
                                                   status, the deviations and their reasons

Standard library only (runs with the system python3). The rule texts are MISRA's and not free:
rules are named by number and a short title of our own; cppcheck prints numbers only.
The generated CAN code (lineloc_can.c/.h, cantools; lineloc_can_scale.h, tools/gen_can.py) is left
out.
"""
# ruff: noqa: E501  (the markdown table rows of the report are single lines)
from __future__ import annotations

import argparse
import collections
import fnmatch
import glob
import hashlib
import os
import re
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GENERATED = ("firmware/drivers/src/lineloc_can.c", "firmware/drivers/include/lineloc/lineloc_can.h",
             "firmware/drivers/include/lineloc/lineloc_can_scale.h")

# Category of every rule the cppcheck 2.10 addon checks (M mandatory, R required, A advisory), from
# MISRA C:2012 with Amendments 1 and 2. Rules not listed are not checked by the addon.
_CATS = """
R 1.4 2.2 3.1 3.2 4.1 5.1 5.2 5.4 5.5 5.6 5.7 5.8 6.1 6.2 7.1 7.2 7.3 7.4 8.1 8.2 8.4 8.5 8.6 8.8
R 8.10 8.12 8.14 9.2 9.3 9.4 9.5 10.1 10.2 10.3 10.4 10.6 10.7 10.8 11.1 11.2 11.3 11.6 11.7 11.8
R 11.9 12.2 13.1 13.5 14.1 14.2 14.4 15.2 15.3 15.6 15.7 16.1 16.2 16.3 16.4 16.5 16.6 16.7 17.1
R 17.2 17.7 18.7 18.8 20.2 20.3 20.4 20.7 20.8 20.9 20.11 20.12 20.13 20.14 21.1 21.2 21.3 21.4
R 21.5 21.6 21.7 21.8 21.9 21.10 21.11 21.14 21.15 21.16 21.21 22.7 22.8 22.9 22.10
M 13.6 17.3 17.6 21.19 21.20 22.5
A 2.3 2.4 2.5 2.7 4.2 5.9 8.7 8.9 8.11 10.5 11.4 11.5 12.1 12.3 12.4 13.3 13.4 15.1 15.4 15.5
A 17.8 18.4 18.5 19.2 20.1 20.5 20.10 21.12
"""
CATEGORY = {r: line.split()[0] for line in _CATS.strip().splitlines() for r in line.split()[1:]}
CAT_NAME = {"M": "mandatory", "R": "required", "A": "advisory"}

# Short titles (ours) of the rules with findings, before or now.
TITLE = {
    "1.4": "emergent language features", "2.2": "dead code", "2.5": "unused macro",
    "5.9": "internal-linkage identifiers unique", "8.7": "external linkage used in one unit only",
    "8.9": "object used in one function at file scope", "9.3": "array partially initialised",
    "10.2": "character-type arithmetic", "10.4": "operands of different essential types",
    "10.6": "composite expression assigned to a wider type",
    "10.8": "composite expression cast to a wider or different type",
    "11.4": "pointer/integer conversion", "11.5": "conversion from pointer to void",
    "12.1": "precedence made explicit", "12.2": "shift amount below the operand's width",
    "12.3": "comma operator", "13.3": "++/-- with other side effects",
    "13.4": "result of an assignment used", "14.1": "floating loop counter",
    "14.2": "well-formed for loop", "14.4": "controlling expression essentially Boolean",
    "15.4": "more than one break in a loop", "15.5": "single point of exit",
    "15.7": "if ... else if without a final else", "17.7": "return value not used",
    "17.8": "parameter modified", "18.4": "pointer arithmetic with + and -",
    "19.2": "union", "20.1": "#include after code", "20.5": "#undef",
    "20.7": "macro parameter not parenthesised", "20.10": "# and ## operators",
    "21.15": "memcpy/memcmp of incompatible pointers",
}

# Findings at commit fd6b056 (issue 15 opened), same command and scope.
BEFORE = {
    "1.4": 108, "2.2": 6, "2.5": 69, "5.9": 27, "8.7": 25, "8.9": 1, "9.3": 6, "10.2": 1,
    "10.4": 9, "10.6": 7, "10.8": 23, "11.4": 1, "11.5": 3, "12.1": 823, "12.2": 14, "12.3": 69,
    "13.3": 29, "13.4": 3, "14.1": 1, "14.2": 3, "14.4": 11, "15.4": 1, "15.5": 674, "15.7": 33,
    "17.7": 111, "17.8": 29, "18.4": 62, "19.2": 7, "20.1": 8, "20.5": 1, "20.7": 1,
}

# Deviations of mandatory and required rules: the files a deviation covers (globs) and its reason.
# A finding of such a rule outside those files fails --check.
# the posix port's slcan codec: portable code like the drivers, checked as they are
SLCAN = "firmware/ports/posix/slcan.c"
ALL = ["firmware/core/*", "firmware/drivers/*", SLCAN]
FAULT_WORK = ["firmware/drivers/src/hostlink.c", "firmware/drivers/src/can_msgs.c"]
DEVIATIONS = {
    "1.4": (["firmware/drivers/src/params.c"],
            "`_Generic` in `PRV_TYPE_OK`, params.c: a compile-time proof that each row of the "
            "parameter table names a field of the C type its tag says (a mismatch makes an array "
            "size negative and the build fails). It sits inside `sizeof` in an integer constant "
            "expression that evaluates to 0: no code, nothing at run time. Both compilers of the "
            "project (gcc 12, arm-none-eabi-gcc 12) implement C11 `_Generic`."),
    "20.7": (["firmware/drivers/src/params.c", "firmware/drivers/src/hostlink.c",
              "firmware/core/src/cfg_fx.c"],
             "The same macro, `PRV_TYPE_OK(field, ctype)`: `field` follows `->` and `ctype` is a "
             "type name in a `_Generic` association; neither can be parenthesised. hostlink.c's "
             "`PRV_F(T, m)` (a field table row: `offsetof(T, m)` and the size of `((T *)0)->m`): "
             "a type name and a member designator, which cannot be parenthesised either. cfg_fx.c: "
             "`PRV_SZLOG(f)`, the size of the check table's field `f` of `lloc_config_t`, which "
             "follows `->` as well."),
    "9.3": (["firmware/core/src/*"],
            "Tool false positives. `{{0}}` zero-initialises a 2-D array (the `{0}` exception, one "
            "level of braces per dimension, which `-Wmissing-braces` asks for); `{w1, w2}` and "
            "`{&a, &b}` initialise every element of a two-element array. cppcheck 2.10 counts "
            "neither as complete."),
    "10.2": ([SLCAN],
             "`(char)('0' + f->dlc)`: the DLC digit of an SLCAN frame, dlc <= 8 (checked when the "
             "frame is built), the conversion the rule's own exception describes; cast to char."),
    "10.4": (ALL,
             "Non-negative constants with the unsigned operand: `sizeof(lloc_real_t) * LLOC_NX` "
             "(an enum constant, 3), the SLCAN command letters mapped to one enum in a conditional "
             "chain, `LLOC_HL_LOG_MAX_TEXT + 1` in hostlink.h. Every value fits both types; no "
             "conversion changes a value."),
    "10.6": (ALL,
             "Conditionals of two constants (`x ? 8u : 3u`, `cond ? LLOC_ERR_FULL : LLOC_OK`) and "
             "`1u << bits`, assigned to their C type (`uint32_t`, `size_t`, `lloc_status_t`). "
             "MISRA gives a small constant the essential type `unsigned char`; in C the operand is "
             "`unsigned int` and the value is computed at the width it is stored in."),
    "10.8": (ALL,
             "Deliberate conversions of a computed value: unsigned time and counter differences "
             "read as signed two's complement (`(int32_t)(cur - prev)`, the wrap-safe way of "
             "odom.c and localizer.c, tested at the wrap in test_odom and test_localizer); small "
             "counts converted to `lloc_real_t` (`(lloc_real_t)(n_beams - 1u)`, < 2^24, exact); "
             "SLCAN/config/parameter-text digits (`(uint8_t)(d - '0')` after a range check); a byte offset "
             "`(size_t)(4u * i)` in map_store.c (i < LLOC_MAP_ROW_N), widened explicitly for "
             "clang-tidy's bugprone-implicit-widening-of-multiplication-result. In the fixed-point "
             "code (fixed.c, lines_fx.c, docs/fixed-point.md): squares of 64-bit coordinate "
             "differences, non-negative and below 2^63 by the documented bounds, taken as "
             "`(uint64_t)(dx * dx)` so that their sum cannot overflow; the two's-complement "
             "helpers that spell out signed shifts (`(int64_t)((uint64_t)v >> s)` for v >= 0, "
             "`-(int64_t)(~u) - 1`); shift counts and beam counts below 64 and 722 converted to "
             "the other operand's type."),
    "12.2": (ALL,
             "Flag and bit masks `1u << n` with n < 32 (`LLOC_LOC_F_*`, `1u << (i % 32u)`): the "
             "left operand is `unsigned int`, 32 bits on every target (gcc x86-64, Cortex-M3/M4). "
             "MISRA's essential type of the constant `1u` is 8 bits wide, which is what the addon "
             "measures against."),
    "14.1": (["firmware/core/src/reloc.c"],
             "Tool false positive: the loop counter `q` is `uint32_t`; the float `rc - rho` is an "
             "argument of the call that gives its start value."),
    "14.2": (["firmware/core/src/reloc.c", "firmware/core/src/lines.c", "firmware/core/src/lines_fx.c",
              "firmware/core/src/lines_flow_priv.h"],
             "The heap sort's count-down loops `for (k = n / 2u; k-- > 0u;)` (the counter is "
             "decremented in the condition so that an unsigned counter ends at 0 without "
             "wrapping), and the bounded refinement loops of the line extractor (lines.c, "
             "lines_fx.c, and prv_emit's end trimming in lines_flow_priv.h, the control flow both "
             "include) whose exit is inside the body (at most LLOC_LINES_TRIM_MAX iterations)."),
    "15.7": (ALL,
             "Chains of `if ... else if` with nothing to do in the remaining case: counters "
             "incremented for some outcomes only (`prv_count_line`), validation chains that set "
             "`bad` at the first failing field with `bad = NULL` initialised before the chain. An "
             "empty final `else` would add lines and no decision; each chain is short and the "
             "remaining case is visible above it."),
    "21.15": (["firmware/drivers/src/config_store.c", "firmware/drivers/src/map_store.c",
               "firmware/drivers/src/params.c", "firmware/core/src/localizer_fx_real.c",
               "firmware/core/src/wire_fx.c", "firmware/core/src/cfg_fx.c",
               "firmware/drivers/include/lineloc/f32i.h", "firmware/drivers/src/f32i.c",
               "firmware/drivers/include/lineloc/le_bytes.h"],
              "Byte-wise storage: `memcpy` between a typed field (`uint16_t`, `float`) and a byte "
              "buffer (`unsigned char`, `uint8_t`) of the flash bank or the parameter table, the "
              "defined way to read and write a value at any alignment; the size is the field's "
              "(`sizeof x`). The addon reported these only once the calls were `(void)`-cast "
              "(rule 17.7): they were there before. localizer_fx_real.c (hosts only): a float's "
              "binary32 bit pattern as the target's parameter table holds it (`memcpy` to a "
              "`uint32_t` of the same size), the input of cfg_fx's integer conversions. wire_fx.c: "
              "the same for the fixed image's `lloc_real_t` fields (`lloc_fx_f32_bits_of_real`: "
              "`memcpy` of `sizeof(uint32_t)` or `sizeof(uint64_t)` bytes, asserted equal to "
              "`sizeof(lloc_real_t)`), the only way to read a float's bits without float arithmetic. "
              "cfg_fx.c: the check table reads a field of `lloc_config_t` at its offset "
              "(`memcpy` of the field's size from the configuration's bytes into a `uint16_t`, "
              "`uint32_t` or `lloc_real_t`), and a binary32 pattern into a float "
              "(`prv_real_of_bits`, host and tests). "
              "f32i.h: the same for the app's and drivers' real operations in the fixed image "
              "(`lloc_rop_bits`/`_real`, `uint32_t` and binary32 `lloc_real_t`, asserted of one size) "
              "and the 8-byte store record's `uint64_t` read as the `double` it is."),
    "17.7": (FAULT_WORK,
             "Temporary: `memset`/`memcpy` in hostlink.c and can_msgs.c, which are under edit on "
             "the fault-handling branch; the `(void)` casts follow there (everywhere else they are "
             "done). Their return value is their first argument; nothing is lost."),
}


STATIC_ANALYSIS = """
## Static analysis

`make lint-c` runs four checks; `make test` and `make lint` run the same four, each a pass/fail
line of the summary (`cppcheck`, `clang-tidy`, `misra`, `call-cycles`). Any finding fails unless
it is fixed or suppressed with its reason. Tools: Debian 12's cppcheck 2.10 and clang-tidy 14 (`make apt`,
`tools/bootstrap.sh --lint`, installs them). Logs: `$BUILD/lint/`.

| check | what it runs | configuration | suppressions (each with its reason) |
|---|---|---|---|
| cppcheck | `--enable=warning,style,performance,portability`, four runs: the posix SIL build (float), the double build, stm32f4 and stm32f1 (their caps force-included as in port.mk); core, drivers, app, the ports, host/csrc | `tools/lint_c.sh` | `tools/lint/cppcheck-suppressions.txt`; inline `cppcheck-suppress id ; reason` at the line |
| clang-tidy | bugprone, cert, clang-analyzer, misc, readability, with the Makefile's warning flags; core, drivers (without the generated CAN code), app, posix port | `.clang-tidy` (the checks left out and why) | `NOLINT(check)` with its reason at the line; `tools/lint/clang-tidy-suppressions.txt` for files under edit elsewhere |
| misra | cppcheck's MISRA C:2012 addon on core, drivers and the posix port's slcan codec | `tools/misra_report.py` | the deviations below (per rule, with the files they cover) |
| call-cycles | calls run one way: the file-level graph of each program (file A uses file B when a symbol A leaves undefined is defined by B, from `nm` of the objects) has no cycle; the posix firmware, the host library, the stm32f1 and stm32f4 images (LTO objects, the toolchain's nm; where arm-none-eabi-gcc is installed); a cycle fails, printed as the files round it with the symbols of each step | `tools/lint/call_cycles.py`, `make call-cycles` (makes the objects first) | none: move the shared helper into a file below both (docs/app.md, "Sources and layers") |

Run one: `tools/lint_c.sh cppcheck|clang-tidy|misra|call-cycles` (about 25 s, 2 min, 1 min and
10 s on this 2-core machine, the last with the objects built). Rewrite this page: `make misra-report`.
The MISRA run keeps cppcheck's build dir (`$BUILD/lint/misra-cache`: about 2 s when nothing
changed) only while none of its inputs changed (a digest of the command, the sources and every
header); any edit empties it, since a stale file's dump beside a fresh one makes the whole-program
rules (5.6, 5.7) see one typedef twice (tests/host/test_misra_cache.py).

What is enforced: cppcheck and clang-tidy clean; MISRA mandatory and required rules clean or
deviated below (a finding outside its deviation's files fails); advisory rules counted; no call
cycle between files. The call graph sees what the linker sees: calls through function pointers
(the callbacks a lower layer is handed) and static inline functions of headers are not in it.

Not covered yet: clang-tidy on the stm32 ports (their register and vector-table layouts are
32-bit; on the host's 64-bit target clang-tidy misreads them: cppcheck checks them) and on the
host shim `host/csrc`; MISRA on the app and the ports.
"""


def files() -> list[str]:
    src = sorted(glob.glob("firmware/core/src/*.c") + glob.glob("firmware/drivers/src/*.c") + [SLCAN])
    return [f for f in src if f not in GENERATED]


def inputs_digest(cmd: list[str]) -> str:
    """SHA-256 of the command and of every file the analysis reads (the sources and all headers)."""
    h = hashlib.sha256("\0".join(cmd).encode())
    paths = sorted(set(files()) | set(glob.glob("firmware/*/include/**/*.h", recursive=True))
                   | set(glob.glob("firmware/*/src/*.h")))
    for p in paths:
        h.update(p.encode() + b"\0")
        with open(os.path.join(ROOT, p), "rb") as fh:
            h.update(hashlib.sha256(fh.read()).digest())
    return h.hexdigest()


def fresh_cache(cache: str, cmd: list[str]) -> None:
    """cppcheck's build dir holds one dump per source file, reused while that file's own text is
    unchanged; the whole-program rules (5.6, 5.7, 8.x across files) then compare a stale dump's
    header lines with a fresh one's (a header edited: the same typedef "at two places"). So the
    cache is kept only while no input changed at all, and emptied otherwise."""
    stamp = os.path.join(cache, "inputs.sha256")
    digest = inputs_digest(cmd)
    try:
        with open(stamp, encoding="ascii") as fh:
            same = fh.read().strip() == digest
    except OSError:
        same = False
    if not same:
        shutil.rmtree(cache, ignore_errors=True)
        os.makedirs(cache, exist_ok=True)
        with open(stamp, "w", encoding="ascii") as fh:
            fh.write(digest + "\n")


def run(build: str) -> list[tuple[str, int, str]]:
    cache = os.path.join(build, "lint", "misra-cache")
    os.makedirs(cache, exist_ok=True)
    cmd = ["cppcheck", "-q", "--std=c11", "-D__GNUC__", "--addon=misra", "--inline-suppr",
           f"--cppcheck-build-dir={cache}", "-Ifirmware/core/include", "-Ifirmware/drivers/include",
           "--template={file}:{line}:{id}", *files()]
    fresh_cache(cache, cmd)
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False)
    out = []
    for line in (res.stdout + res.stderr).splitlines():
        m = re.match(r"^(.+?):(\d+):misra-c2012-([0-9.]+)$", line.strip())
        if m and m.group(1) not in GENERATED:
            out.append((m.group(1), int(m.group(2)), m.group(3)))
        elif line.strip() and "misra-c2012" not in line and not re.match(r"^.+:\d+:\w+$", line):
            print(f"misra: cppcheck: {line}", file=sys.stderr)
    return sorted(set(out))


def rule_key(r: str) -> tuple[int, ...]:
    return tuple(int(x) for x in r.split("."))


def covered(rule: str, path: str) -> bool:
    dev = DEVIATIONS.get(rule)
    return dev is not None and any(fnmatch.fnmatch(path, g) for g in dev[0])


def check(found: list[tuple[str, int, str]]) -> int:
    count = collections.Counter(r for _, _, r in found)
    bad = [(f, ln, r) for f, ln, r in found if CATEGORY.get(r, "R") != "A" and not covered(r, f)]
    by_cat = collections.Counter(CATEGORY.get(r, "R") for _, _, r in found)
    dev = sum(1 for f, _, r in found if CATEGORY.get(r, "R") != "A" and covered(r, f))
    print(f"misra: {len(found)} findings: mandatory {by_cat['M']}, required {by_cat['R']} "
          f"({dev} deviated), advisory {by_cat['A']} (counted: {len(count)} rules; docs/misra.md)")
    for f, ln, r in bad:
        print(f"{f}:{ln}: misra-c2012-{r} ({CAT_NAME[CATEGORY.get(r, 'R')]}, "
              f"{TITLE.get(r, 'no deviation')}): not deviated; fix it or add a deviation "
              "with its reason in tools/misra_report.py")
    unknown = sorted({r for _, _, r in found if r not in CATEGORY}, key=rule_key)
    if unknown:
        print(f"misra: rules without a category in tools/misra_report.py: {', '.join(unknown)}")
    return 1 if bad or unknown else 0


def write(found: list[tuple[str, int, str]], path: str) -> None:
    count = collections.Counter(r for _, _, r in found)
    per_file: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    for f, _, r in found:
        per_file[r][os.path.basename(f)] += 1
    version = subprocess.run(["cppcheck", "--version"], capture_output=True, text=True,
                             check=False).stdout.strip()
    rules = sorted(set(count) | set(BEFORE), key=rule_key)
    total_before = sum(BEFORE.values())
    lines = [
        "# Static analysis and the MISRA C:2012 report",
        "",
        *STATIC_ANALYSIS.strip("\n").splitlines(),
        "",
        "# MISRA C:2012 report: firmware/core and firmware/drivers",
        "",
        "Written by `tools/misra_report.py --write docs/misra.md` "
        f"({version}, its `misra` addon, Amendments 1-2 rule set of the addon); "
        "checked by `make lint-c` and `make test` (`tools/misra_report.py --check`: a mandatory or "
        "required finding outside its deviation fails). Scope: `firmware/core/src`, "
        "`firmware/drivers/src`, `firmware/ports/posix/slcan.c` (the SIL port's slcan codec, a "
        "driver until issue 15) and the headers they include, the float build (`-D__GNUC__`, "
        "default capacities), without the generated CAN code (`lineloc_can.c/.h`, cantools; `lineloc_can_scale.h`, tools/gen_can.py). "
        "The app and the rest of the ports are checked by cppcheck and clang-tidy (`make lint-c`), not "
        "against MISRA. Rules are named by number and a short title of ours: the rule texts "
        "belong to MISRA (cppcheck prints numbers only).",
        "",
        "## Summary",
        "",
        f"- Findings: {total_before} before (commit fd6b056, issue 15 opened) -> {len(found)} now.",
    ]
    for cat in ("M", "R", "A"):
        now = sum(n for r, n in count.items() if CATEGORY.get(r) == cat)
        was = sum(n for r, n in BEFORE.items() if CATEGORY.get(r) == cat)
        lines.append(f"- {CAT_NAME[cat].capitalize()}: {was} -> {now}.")
    lines += [
        "- Mandatory rules: clean. Required rules: clean, fixed, or deviated below with the reason. "
        "Advisory rules: counted; not enforced.",
        "- Not checked by the addon (review, the compilers' `-Wall -Wextra -Werror`, ASan/UBSan and "
        "cppcheck's own checks cover them): the directives, and rules such as 9.1 (uninitialised "
        "values: cppcheck `uninitvar`, UBSan), 17.4 (return on every path: `-Wreturn-type`), 12.5, "
        "13.2, 17.2 (recursion), 18.1-18.3, 18.6, 19.1, 21.13, 21.17-21.18, 22.1-22.4, 22.6.",
        "",
        "## Rules with findings",
        "",
        "| Rule | Short title | Category | Before | Now | Status | Files now |",
        "|---|---|---|---:|---:|---|---|",
    ]
    for r in rules:
        cat = CATEGORY.get(r, "R")
        now, was = count.get(r, 0), BEFORE.get(r, 0)
        if now == 0:
            status = "fixed" if was else "clean"
        elif cat == "A":
            status = "counted (advisory)"
        elif r in DEVIATIONS:
            status = "deviated (below)"
        else:
            status = "**not deviated**"
        where = ", ".join(f"{f} {n}" for f, n in per_file[r].most_common(4))
        if len(per_file[r]) > 4:
            where += ", ..."
        lines.append(f"| {r} | {TITLE.get(r, '')} | {CAT_NAME[cat]} | {was} | {now} | {status} | "
                     f"{where} |")
    clean = [r for r in sorted(CATEGORY, key=rule_key) if r not in count and r not in BEFORE]
    for cat in ("M", "R", "A"):
        rs = [r for r in clean if CATEGORY[r] == cat]
        lines += ["", f"Clean, {CAT_NAME[cat]} ({len(rs)}): {', '.join(rs)}."]
    lines += ["", "## Deviations", "",
              "Each covers the files named; a finding of the rule elsewhere fails the check.", ""]
    for r in sorted(DEVIATIONS, key=rule_key):
        globs, reason = DEVIATIONS[r]
        scope = "core, drivers, slcan.c" if globs == ALL else ", ".join(f"`{g}`" for g in globs)
        lines += [f"### Rule {r} ({CAT_NAME[CATEGORY[r]]}, {TITLE.get(r, '')}): "
                  f"{count.get(r, 0)} finding(s)", "", f"Scope: {scope}.", "", reason, ""]
    lines += ["## Advisory rules, notes", "",
              "- 15.5 (single point of exit) and 12.1 (explicit precedence) are most of the count: "
              "the code returns early on a refused argument (STYLE.md, one status type) and writes "
              "`a * b + c` without parentheses; neither is enforced.",
              "- 2.5: most unused macros are the public headers' constants used by the host tools, "
              "the tests or the other branch of a capacity switch.", ""]
    with open(os.path.join(ROOT, path), "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--write", metavar="MD")
    ap.add_argument("--build", default="build")
    a = ap.parse_args()
    os.chdir(ROOT)
    found = run(a.build)
    rc = check(found) if a.check or not a.write else 0
    if a.write:
        write(found, a.write)
        print(f"misra: wrote {a.write}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
