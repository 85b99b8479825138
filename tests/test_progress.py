"""Progress by time (:mod:`pcaif.progress`): what a user sees of a long run, and that a short or silenced one shows nothing.

* bars: a loop slower than the delay shows its bar (on a captured stream), a faster one none, ``progress=False``
  none, ``True`` one from the start: for :func:`~pcaif.progress.bar`, a rollout, a training job and a loop task;
* status lines of phases without steps, logged on ``pcaif.progress``: after the delay only, a ``done in`` line
  after a start line, ``stopped after`` when the phase raised; the planner's (with its bar of iterations) and
  the compiled update's (traced op by op in the default tier, compiled by inductor in the slow one);
* ``progress=False`` (``--no-progress``) silences the status lines of everything run inside a task, planning
  while the agent is built included.

The delay is shortened with ``monkeypatch`` where a test needs a slow loop, so that the default tier stays fast.
"""

from __future__ import annotations

import io
import logging
import time

import pytest

from pcaif import progress, rollout
from pcaif.cli import main
from pcaif.rollout import Callback
from pcaif.runner import run_task
from tests.agents import joint, planned_arm

LOGGER = "pcaif.progress"
SHORT_DELAY = 0.15  #: seconds, the delay of the tests of slow loops and phases
SLOW = 0.03  #: seconds a step of a slow loop sleeps: 20 of them take 4 delays


class Sleep(Callback):
    """Makes each step of a rollout slow."""

    def on_step(self, t, out, obs, info, agent):
        time.sleep(SLOW)


@pytest.fixture
def short_delay(monkeypatch):
    monkeypatch.setattr(progress, "PROGRESS_DELAY_S", SHORT_DELAY)


@pytest.fixture
def status(caplog):
    """The status lines logged during the test."""
    caplog.set_level(logging.INFO, logger=LOGGER)
    return lambda: [r.getMessage() for r in caplog.records if r.name == LOGGER]


def loop(steps: int, pause: float, **kwargs) -> str:
    out = io.StringIO()
    for _ in progress.bar(range(steps), desc="work", file=out, **kwargs):
        time.sleep(pause)
    return out.getvalue()


def test_a_loop_longer_than_the_delay_shows_its_bar(short_delay):
    shown = loop(20, SLOW)
    assert "work:" in shown and "/20" in shown


def test_a_loop_shorter_than_the_delay_shows_none():
    assert loop(200, 0.0) == ""  # the default delay (2 s), 200 iterations of nothing


def test_progress_false_shows_no_bar_and_true_one_from_the_start(short_delay):
    assert loop(12, SLOW, show=False) == ""
    assert "work:" in loop(3, 0.0, show=True)
    with progress.showing(False):
        assert loop(12, SLOW) == ""  # the enclosing setting
        assert "work:" in loop(3, 0.0, show=True)  # unless the bar says otherwise


def test_a_slow_rollout_shows_a_bar_and_a_fast_one_none(short_delay, capsys):
    agent, plant = joint()
    rollout(agent, plant, 20, callbacks=[Sleep()])  # 300 steps or 3: only the time counts
    assert "rollout:" in capsys.readouterr().err
    agent, plant = joint()
    rollout(agent, plant, 20, callbacks=[Sleep()], progress=False)
    assert capsys.readouterr().err == ""


def test_a_fast_rollout_shows_no_bar(capsys):
    agent, plant = joint()
    rollout(agent, plant, 30)
    assert capsys.readouterr().err == ""


def test_a_slow_phase_logs_a_status_line_and_its_duration(short_delay, status):
    with progress.phase("thinking"):
        time.sleep(3 * SHORT_DELAY)
    first, last = status()
    assert first == "thinking…"
    assert last.startswith("thinking… done in ") and last.endswith(" s")
    assert float(last.split()[-2]) >= 3 * SHORT_DELAY - 0.05


def test_a_fast_phase_logs_nothing_and_a_silenced_one_nothing_at_all(short_delay, status):
    with progress.phase("quick"):
        pass
    with progress.showing(False), progress.phase("slow but silenced"):
        time.sleep(3 * SHORT_DELAY)
    with progress.phase("slow but silenced", show=False):
        time.sleep(3 * SHORT_DELAY)
    time.sleep(2 * SHORT_DELAY)  # a timer left running would log by now
    assert status() == []


def test_a_phase_that_raises_says_it_stopped(status):
    with pytest.raises(KeyboardInterrupt), progress.phase("planning", show=True):
        raise KeyboardInterrupt
    first, last = status()
    assert first == "planning…" and last.startswith("planning… stopped after ")


def test_the_traced_update_logs_its_status_unless_progress_is_off(status, capsys):
    agent, plant = joint()
    agent.compile_update(inductor=False)  # traced at the first step, run op by op: the same status as compiling
    rollout(agent, plant, 2, progress=False)
    assert status() == [] and capsys.readouterr().err == ""
    agent, plant = joint()
    agent.compile_update(inductor=False)
    rollout(agent, plant, 2, progress=True)
    first, last = status()
    assert first == "tracing the update…" and last.startswith("tracing the update… done in ")


@pytest.mark.slow
def test_the_compiled_update_logs_compiling_and_its_duration(status):
    agent, plant = joint()
    agent.compile_update()
    rollout(agent, plant, 2, progress=True)
    first, last = status()
    assert first == "compiling the update…" and last.startswith("compiling the update… done in ")


def test_the_planner_logs_its_status_and_shows_its_iterations(status, capsys):
    with progress.showing(True):
        planned_arm()  # build_ie_arm plans a path of postures around the obstacle
    first, last = status()
    assert first.startswith("planning a path of postures (1 scene, ") and first.endswith("waypoints)…")
    assert last.startswith(first + " done in ")
    assert "planning:" in capsys.readouterr().err
    with progress.showing(False):
        planned_arm()
    assert status() == [first, last] and capsys.readouterr().err == ""


REACH_AVOID = {"steps": 3, "planner": {"iters": 2, "restarts": 1, "waypoints": 4}}  #: a plan of a few milliseconds
#: two Adam steps plan no good path, and the task says so
POOR_PLAN = pytest.mark.filterwarnings("ignore:planner. 1 of 1 planned paths:UserWarning")


@POOR_PLAN
def test_run_task_progress_reaches_the_planning_inside_the_build(tmp_path, status, capsys):
    run_task("reach_avoid", overrides=REACH_AVOID, out=tmp_path / "quiet", progress=False)
    assert status() == [] and capsys.readouterr().err == ""
    run_task("reach_avoid", overrides=REACH_AVOID, out=tmp_path / "shown", progress=True)
    assert status()[0].startswith("planning a path of postures")
    err = capsys.readouterr().err
    assert "planning:" in err and "rollout:" in err


@POOR_PLAN
def test_no_progress_silences_the_cli(tmp_path, status, capsys):
    args = ["run", "reach_avoid", "--steps", "3", "--out", str(tmp_path / "run"), "--set", "planner.iters=2"]
    assert main([*args, "--set", "planner.restarts=1", "--no-progress"]) == 0
    assert status() == [] and "rollout" not in capsys.readouterr().err


@pytest.mark.parametrize(
    ("task", "overrides", "desc"),
    [
        ("learn_kinematics", {"samples": 300, "epochs": 2}, "learn_kinematics:"),
        ("random_bodies", {"bodies": 2, "steps": 3}, "bodies:"),
    ],
)
def test_training_and_loop_tasks_show_their_bars(tmp_path, capsys, task, overrides, desc):
    run_task(task, overrides=overrides, out=tmp_path / "quiet", progress=False)
    assert capsys.readouterr().err == ""
    run_task(task, overrides=overrides, out=tmp_path / "shown", progress=True)
    assert desc in capsys.readouterr().err
