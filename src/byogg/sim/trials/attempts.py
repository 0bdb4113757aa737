"""The attempts of one trial, every method alike: from new reaches, or re-wraps after a failed lift.

An attempt returns the judge's result or why it ended before it (a failure reason of ``trials.csv``). After
a failed one the user tries again while ``trial.retry.max_attempts`` and the trial's time allow; the time
counts in the trial. What a further attempt is (``trial.retry.byogg``, ``trial.retry.ssc``):

* from a new reach (``"retrigger"``, ``"rereach"``): after any failed attempt, :func:`run_attempts` has the
  user take the hand back (the method's ``restart``) and make a whole new attempt;
* a re-wrap (``"rewrap"``): only after a failed lift, within the one attempt (:func:`rewrap_attempts`), the
  hand opened and wrapped again with the wrist left where it is.
"""

from __future__ import annotations

from collections.abc import Callable

from byogg.sim.judge import JudgeResult
from byogg.sim.trials.config import RetryConfig
from byogg.sim.trials.result import TrialResult, clear_attempt_columns, end_row
from byogg.sim.trials.world import World
from byogg.sim.trials.wrap import WrapOutcome

__all__ = ["clearance", "note_wrap", "rewrap_attempts", "run_attempts"]

Attempt = Callable[[int], "JudgeResult | str"]


def run_attempts(w: World, res: TrialResult, attempt: Attempt, restart: Callable[[], bool]) -> TrialResult:
    """The attempts of one trial from new reaches.

    ``attempt(n)`` (n = 1, 2, ...) runs one and returns the judge's result or why it ended before. After a failed
    one, while ``max_attempts`` and the trial's time allow, ``restart()`` takes the user to the next one's start
    (False: not possible). A failure ``no_trigger`` or ``timeout`` ends the trial. Fills in ``attempts`` and
    ``attempt_failures``; returns the finished row.
    """
    cfg = w.cfg.trial
    failures: list[str] = []
    n = 0
    while True:
        n += 1
        if n > 1:
            clear_attempt_columns(res)
        out = attempt(n)
        res.attempts = n
        if isinstance(out, JudgeResult) and out.success:
            break
        reason = ("judge: " + out.reason) if isinstance(out, JudgeResult) else out
        if n >= cfg.retry.max_attempts or reason in ("no_trigger", "timeout") or w.t > cfg.max_trial_s:
            break
        if not restart():
            break
        failures.append(reason)
        res.attempt_failures = ";".join(failures)
    return end_row(res, out, w.t)


def rewrap_attempts(
    w: World, first: JudgeResult, again: Callable[[int], None], *, max_attempts: int
) -> tuple[JudgeResult, int]:
    """Further grasp attempts after a failed lift, by re-wraps (every method alike).

    The user sees that the object did not come up with the hand: after a reaction time ``again(k)``
    (k = 2, 3, ...) opens the hand, re-wraps it onto the grasp and closes again, and the judge is run again.
    A world past ``max_trial_s`` gets no further attempt. Returns the last judgement and the attempts made.
    """
    j, n = first, 1
    while not j.success and n < max_attempts and w.t < w.cfg.trial.max_trial_s:
        n += 1
        w.step_time(w.subject.reaction_s(w.rng_user))
        w.raised_m = 0.0
        again(n)
        w.step_time(w.subject.reaction_s(w.rng_user))
        j = w.judge()
    return j, n


def clearance(attempt: int, retry: RetryConfig) -> float:
    """How much more room the user leaves in attempt ``attempt`` (2, 3, ...): after a failed attempt they back off
    further and turn the hand further in front of the object (``retry.clearance`` times the attempt before's)."""
    return retry.clearance ** (attempt - 1)


def note_wrap(res: TrialResult, info: WrapOutcome) -> None:
    """The wrap's columns of ``trials.csv``."""
    res.wrap_stop = str(info.stopped)
    res.grasp_error_m = float(info.G_error_m)
    res.closing_axis_error_deg = float(info.closing_axis_error_deg)
    res.approach_error_deg = float(info.approach_error_deg)
