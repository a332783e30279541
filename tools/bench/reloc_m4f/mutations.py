"""Break each rule of the search once and check that tests/unit/test_reloc.c catches it.

    python3 tools/bench/reloc_m4f/mutations.py [--build BUILD] [NAME ...]

Each mutation replaces one exact piece of firmware/core/src/reloc.c (it must occur once); the test
program is built with the mutant under ASan + UBSan and run. A mutant no test fails is reported
"NOT CAUGHT" and the exit status is 1. Files go to BUILD/bench_reloc_m4f/mutations/ (a copy of the
tree's layout, so that the test's relative includes of reloc.c and map.c find the mutant).
Run from anywhere; needs gcc and libcmocka.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]

# name: (original, replacement)
MUTATIONS = {
    "no negative information": (
        "                    bm->n_through++;",
        "                    (void)0;"),
    "flipped normal: wrong theta": (
        "g->theta_a_rad = lloc_wrap_pi(mi.raw.alpha - sa->psi_rad"
        " - (g->sa ? LLOC_PI : LLOC_R(0.0)));",
        "g->theta_a_rad = lloc_wrap_pi(mi.raw.alpha - sa->psi_rad);"),
    "flipped normal: wrong theta (cos/sin too)": (
        "    const lloc_real_t sgn = g->sa ? LLOC_R(-1.0) : LLOC_R(1.0);\n    g->cth_a",
        "    const lloc_real_t sgn = LLOC_R(1.0);\n    g->cth_a"),
    "extent ignored in the score": (
        "    const lloc_real_t lo = prv_maxr(prv_minr(t1, t2), LLOC_R(0.0));\n"
        "    const lloc_real_t hi = prv_minr(prv_maxr(t1, t2), g->dd);",
        "    const lloc_real_t lo = prv_minr(t1, t2);\n"
        "    const lloc_real_t hi = prv_maxr(t1, t2);"),
    "heading unused": (
        "    st->have_heading = true;\n",
        "    st->have_heading = false;\n"),
    "no accept margin": (
        "const bool clear = !have_second || (diff > LLOC_R(0.0) && diff >= cfg->accept_margin);",
        "const bool clear = true;"),
    "accept during generation": (
        "        if (!r->gen_active) {\n            const bool verified",
        "        if (true) {\n            const bool verified"),
    "budget ignored": (
        "    if (w->used > w->limit || n > w->limit - w->used) {\n        return false;\n    }",
        ""),
    "motion composed in the wrong frame": (
        "r->hyp[k].pose = prv_compose(&r->hyp[k].pose, motion);",
        "r->hyp[k].pose = prv_compose(motion, &r->hyp[k].pose);"),
    "sign relation ignored (duplicates)": (
        "const lloc_real_t target = lloc_wrap_pi(alpha_i - d_seg"
        " + (g->sb != g->sa ? LLOC_PI : LLOC_R(0.0)));",
        "const lloc_real_t target = lloc_wrap_pi(alpha_i - d_seg);"),
    "rho test off": (
        "    if (!(cr * cr <= rho_tol * rho_tol * g->dd)) {\n        return LLOC_R(0.0);\n    }",
        ""),
    "survivors never die": (
        "        if (res == PRV_REJECT) {\n"
        "            h->alive = 0u;\n"
        "            r->killed++;\n"
        "            continue;\n"
        "        }\n"
        "        if (prv_heading_fails(st, h->pose.theta_rad)) {\n"
        "            h->alive = 0u;\n"
        "            r->pruned_heading++;\n"
        "            continue;\n"
        "        }\n"
        "        if (m < cfg->min_match_share || t > cfg->max_through_share) {\n"
        "            h->alive = 0u;",
        "        if (false) {\n            h->alive = 0u;"),
    "parallel map accepted": (
        "    if (!prv_map_has_pair(r, map, cfg->min_pair_angle_rad)) {",
        "    if (false) {"),
    "unary length constraint off": (
        "!(mi.len >= sa->len_m - st->in.cfg->length_slack_m)",
        "false"),
    "no Gauss-Newton nudge": (
        "    if (!(q->w > LLOC_R(0.0))) {\n        return;\n    }",
        "    if (true) {\n        return;\n    }"),
    "empty map accepted": (
        "    if (r->n_map_valid == 0u) {",
        "    if (false) {"),
    "bad inputs not counted": (
        "            r->rejected_input++;\n        }\n    }\n    return n_ok;",
        "        }\n    }\n    return n_ok;"),
}

CFLAGS = ["-std=c11", "-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]


def build_and_run(work: Path, mutant: str) -> tuple[bool, str]:
    """(caught, what): the tests that failed with this reloc.c, or why not."""
    (work / "firmware/core/src/reloc.c").write_text(mutant)
    exe = work / "test_reloc"
    cc = subprocess.run(
        ["gcc", *CFLAGS, f"-I{ROOT}/firmware/core/include", f"-I{ROOT}/tests/unit/support",
         str(work / "tests/unit/test_reloc.c"), str(ROOT / "tests/unit/support/test_util.c"),
         str(ROOT / "firmware/core/src/types.c"), "-lcmocka", "-lm", "-o", str(exe)],
        capture_output=True, text=True)
    if cc.returncode:
        return False, "BUILD FAILED: " + cc.stderr[:300]
    try:
        run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=300)
    except subprocess.TimeoutExpired:
        return True, "TIMEOUT"
    failed = sorted(set(re.findall(r"^\[  FAILED  \] (test_\w+)", run.stdout, re.M)))
    if failed:
        return True, " ".join(failed)
    if run.returncode:
        return True, f"CRASH (exit {run.returncode})"
    return False, "NOT CAUGHT"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--build", type=Path, default=Path("build"))
    ap.add_argument("names", nargs="*", help="only these mutations (default: all)")
    a = ap.parse_args()
    unknown = [n for n in a.names if n not in MUTATIONS]
    if unknown:
        print(f"error: no mutation {unknown[0]!r}", file=sys.stderr)
        return 2

    work = a.build.resolve() / "bench_reloc_m4f" / "mutations"
    for rel in ["tests/unit/test_reloc.c", "firmware/core/src/map.c"]:
        (work / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(ROOT / rel, work / rel)
    src = (ROOT / "firmware/core/src/reloc.c").read_text()

    missed = 0
    for name, (old, new) in MUTATIONS.items():
        if a.names and name not in a.names:
            continue
        if src.count(old) != 1:
            print(f"{name:42s} does not apply: reloc.c has the original {src.count(old)} times")
            missed += 1
            continue
        caught, what = build_and_run(work, src.replace(old, new))
        missed += 0 if caught else 1
        print(f"{name:42s} {what}", flush=True)
    return 1 if missed else 0


if __name__ == "__main__":
    raise SystemExit(main())
