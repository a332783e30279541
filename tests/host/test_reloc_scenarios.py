"""Lost and found, end to end: a small set of the trials of `make reloc-eval`
(lineloc.reloc_eval), each judged by the goal it measures (issue 13): a kidnap standing and one
driving in every world, an unknown start, the symmetric room without the camera, a normal run with
the door open and one with a crowd. The simulator feeds the C core (float build) in-process; each
check can fail (a detection later than 2 s, no recovery within 10 s, a pose guessed in the
symmetric room, a LOST in a normal run, a confident wrong pose for more than 2 s)."""

from __future__ import annotations

import pytest

from lineloc.reloc_eval import (
    ALL_WORLDS,
    GOAL_DETECT_S,
    GOAL_LOCALIZE_S,
    GOAL_RECOVER_S,
    GOAL_WRONG_S,
    MODE_NO_CAMERA,
    SYM_ROOM,
    Trial,
    TrialResult,
    detected,
    evaluate,
    judge,
    localized,
    no_guess,
    recovered,
    trial_seed_base,
)

KIDNAPS = [Trial("kidnap", w, trial_seed_base(w) + 1, driving=d)
           for w in ALL_WORLDS for d in (False, True)]
# the trials that broke a rule once (docs/reloc.md, docs/match.md), kept as regressions:
# l_corridor 2205: a person beside a door niche's side fused as that wall (the pose 25 cm off);
# paper_room 1101 without the camera: the plates of the walls through the origin not joined, so only
# the point-symmetric twin was generated and taken; sym_room 5303: the twin carried off along the
# room by the nudge along a direction no wall fixes, then killed, the survivor taken;
# paper_room 1010: the truth against single plates never generated, a pose 1.5 m off taken.
UNKNOWN = [Trial("unknown", "paper_room", trial_seed_base("paper_room") + 201),
           Trial("unknown", "pillar_room", trial_seed_base("pillar_room") + 201, start="random"),
           Trial("unknown", "l_corridor", trial_seed_base("l_corridor") + 205)]
SYMMETRIC = [Trial("kidnap", SYM_ROOM, trial_seed_base(SYM_ROOM) + 101, MODE_NO_CAMERA),
             Trial("kidnap", "paper_room", trial_seed_base("paper_room") + 101, MODE_NO_CAMERA),
             Trial("unknown", SYM_ROOM, trial_seed_base(SYM_ROOM) + 303, MODE_NO_CAMERA)]
HARD = [Trial("kidnap", "paper_room", trial_seed_base("paper_room") + 10)]
NORMAL = [Trial("normal", "paper_room", 1, variant="door"),
          Trial("normal", "l_corridor", 1, variant="crowd")]
ALL = KIDNAPS + UNKNOWN + SYMMETRIC + HARD + NORMAL


@pytest.fixture(scope="module")
def results() -> dict[str, TrialResult]:
    """Every trial of this file, once, on two processes."""
    return {r.trial.label: r for r in evaluate(ALL, jobs=2, say=lambda _: None)}


def _why(r: TrialResult) -> str:
    keys = ("degraded_after_s", "lost_after_s", "recovered_after_detection_s",
            "localized_after_s", "wrong_tracking_max_s", "lost_entries", "final_state",
            "final_pos_err_m")
    return f"{r.trial.label}: kidnap {r.kidnap}; " + ", ".join(
        f"{k}={r.get(k)}" for k in keys) + f"; counters {r.counters}"


@pytest.mark.parametrize("trial", KIDNAPS, ids=lambda t: t.label)
def test_kidnap_detected_within_2_s(trial: Trial, results: dict[str, TrialResult]) -> None:
    r = results[trial.label]
    assert r.kidnap is not None and 0.3 <= r.kidnap["dist_m"] <= 3.0
    assert detected(r), f"LOST not within {GOAL_DETECT_S} s: " + _why(r)


@pytest.mark.parametrize("trial", KIDNAPS, ids=lambda t: t.label)
def test_kidnap_recovered_within_10_s(trial: Trial, results: dict[str, TrialResult]) -> None:
    """With the camera every world is resolvable, the symmetric room too."""
    r = results[trial.label]
    assert recovered(r), f"not within 5 cm / 1 deg {GOAL_RECOVER_S} s after: " + _why(r)
    assert r.found_wrong == 0, "a relocalization accepted > 0.3 m off: " + _why(r)


@pytest.mark.parametrize("trial", UNKNOWN, ids=lambda t: t.label)
def test_unknown_start_localized_within_5_s(trial: Trial,
                                            results: dict[str, TrialResult]) -> None:
    r = results[trial.label]
    assert r.get("lost_entries") >= 1  # it starts lost
    assert localized(r), f"not localized within {GOAL_LOCALIZE_S} s: " + _why(r)


@pytest.mark.parametrize("trial", SYMMETRIC, ids=lambda t: t.label)
def test_symmetric_room_without_camera_guesses_nothing(trial: Trial,
                                                       results: dict[str, TrialResult]) -> None:
    r = results[trial.label]
    assert r.get("lost_entries") >= 1, _why(r)  # lost after the kidnap, or from the start
    assert no_guess(r), "a pose was accepted in a symmetric room without the camera: " + _why(r)


@pytest.mark.parametrize("trial", HARD, ids=lambda t: t.label)
def test_ambiguous_spot_is_never_taken_for_a_pose(trial: Trial,
                                                  results: dict[str, TrialResult]) -> None:
    """A standing robot whose scan two poses explain: found right, or AMBIGUOUS; never wrong."""
    r = results[trial.label]
    assert detected(r), _why(r)
    assert r.found_wrong == 0, "a relocalization accepted > 0.3 m off: " + _why(r)


@pytest.mark.parametrize("trial", NORMAL, ids=lambda t: t.label)
def test_normal_run_raises_no_false_alarm(trial: Trial, results: dict[str, TrialResult]) -> None:
    r = results[trial.label]
    assert r.get("lost_entries") == 0, _why(r)
    assert r.get("final_pos_err_m") < 0.05, _why(r)  # and it tracked all along


def test_never_confidently_wrong(results: dict[str, TrialResult]) -> None:
    bad = [_why(r) for r in results.values() if r.get("wrong_tracking_max_s") > GOAL_WRONG_S]
    assert not bad, "TRACKING with the error > 0.3 m for more than 2 s:\n" + "\n".join(bad)


def test_the_evaluation_judges_these_trials_met(results: dict[str, TrialResult]) -> None:
    """make reloc-eval's own verdicts on this small set (a goal no trial here measures: n/a);
    the standing robot of HARD is not recovered by design (AMBIGUOUS), so it is left out here."""
    hard = {t.label for t in HARD}
    goals = judge([r for r in results.values() if r.trial.label not in hard])
    assert len(goals) == 7
    missed = [f"{g.name}: {g.figure} (goal {g.goal}); {g.failed}" for g in goals if g.met is False]
    assert not missed, "\n".join(missed)
