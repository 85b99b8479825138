"""A newcomer's mistakes (issue 17): each bad input is one line naming the file, key or row, and changes nothing.

From the command line (``pcaif.cli.main`` in-process, a few cases in a real subprocess): exit status 2, one
``pcaif: error: …`` line on stderr, no traceback, and the working folder exactly as it was (no run folder, no
file touched). From the API: the error names the argument and shape, and the object is left as it was. Runs
that stop early (divergence, Ctrl-C) keep what they did: ``metrics.json`` with their status and steps, and
TensorBoard events of every step taken.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import train.learn_kinematics as lk
from models.reach import ReachTask
from pcaif import Agent, ConfigError, Unit, tasks
from pcaif.cli import main
from pcaif.discrete import DiscreteModel, Policies, evaluate_policies
from pcaif.rollout import Callback
from pcaif.runner import resolve_config, run_task

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
LEARN = str(CONFIGS / "learn_kinematics.yaml")
TINY_TRAINING = ["--set", "samples=300", "--set", "epochs=1", "--no-progress"]  #: a learn_kinematics run of about a second


def tree(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` with a hash of its contents, and every folder (empty ones too)."""
    out = {}
    for path in sorted(folder.rglob("*")):
        key = str(path.relative_to(folder))
        out[key] = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else "<dir>"
    return out


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """An empty working folder (default run folders would appear under its ``runs/``)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def fails(argv: list[str], capsys, folder: Path) -> str:
    """Run the CLI on ``argv``: exit 2, one ``pcaif: error:`` line and nothing in ``folder`` changed; the line."""
    before = tree(folder)
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("pcaif: error: "), captured.err
    assert captured.out == ""
    assert tree(folder) == before, "the failed command changed files"
    return lines[0].removeprefix("pcaif: error: ")


# ------------------------------------------------------------------------------------------ config files
def test_a_named_config_file_that_does_not_exist(workdir, capsys):
    (workdir / "my.yaml").write_text("epochs: 1\n")
    assert fails(["train", "my.yml"], capsys, workdir) == "my.yml: no such config file"


def test_a_yaml_syntax_error_names_the_file_and_line(workdir, capsys):
    (workdir / "bad.yaml").write_text("epochs: 1\nlr: [1, 2\nsamples: 3\n")
    msg = fails(["train", "bad.yaml"], capsys, workdir)
    assert msg.startswith("bad.yaml, line 3, column 8: not valid YAML: expected ',' or ']'"), msg


def test_a_bad_key_in_a_config_file_names_the_file(workdir, capsys):
    (workdir / "mine.yaml").write_text("epochs: 1\nepoch: 2\n")
    msg = fails(["train", "mine.yaml"], capsys, workdir)
    assert msg.startswith("mine.yaml: unknown key 'epoch'; valid keys: steps, seed"), msg


def test_a_run_config_given_to_train(workdir, capsys):
    msg = fails(["train", str(CONFIGS / "reach.yaml")], capsys, workdir)
    assert msg.startswith(f"{CONFIGS / 'reach.yaml'}: a config of task 'reach', which is not a training job")
    assert "training jobs: learn_kinematics" in msg and "pcaif run reach" in msg


def test_a_set_value_that_is_not_yaml(workdir, capsys):
    msg = fails(["run", "reach", "--set", "rho_deg=[1,"], capsys, workdir)
    assert msg.startswith("--set rho_deg=[1,: the value is not valid YAML: expected the node content"), msg


@pytest.mark.parametrize("value", [".nan", ".inf", "-.inf", "0"])
def test_a_non_finite_or_zero_dt(workdir, capsys, value):
    msg = fails(["run", "reach", "--set", f"integrator.dt={value}"], capsys, workdir)
    shown = {".nan": "nan", ".inf": "inf", "-.inf": "-inf", "0": "0.0"}[value]
    assert msg == f"task 'reach': integrator.dt must be finite and > 0, got {shown}"


def test_an_unknown_task_has_no_stray_quotes(workdir, capsys):
    msg = fails(["run", "nope"], capsys, workdir)
    assert re.fullmatch(r"unknown task 'nope'; tasks: affordances, .*, two_agents", msg), msg


@pytest.mark.parametrize("where", ["afile", "afile/run"])
def test_out_naming_a_file(workdir, capsys, where):
    (workdir / "afile").write_text("keep me\n")
    msg = fails(["run", "reach", "--steps", "2", "--out", where], capsys, workdir)
    assert (
        msg
        == {"afile": "--out afile: exists and is not a folder", "afile/run": "--out afile/run: cannot be made: afile is a file"}[
            where
        ]
    )


# -------------------------------------------------------------------------------- data and checkpoints
def write_csv(path: Path, text: str) -> str:
    path.write_text(text)
    return f"data={path.name}"


CSV_HEADER = "theta_0,theta_1,x_0,y_0,x_1,y_1\n"
BAD_DATA = {
    "missing.npz": (None, "data: missing.npz: no such file"),
    "empty.csv": ("", "data: empty.csv: empty file (expected a header row theta_0, …, x_0, y_0, …)"),
    "header.csv": (CSV_HEADER, "data: header.csv: no data rows after the header"),
    "truncated.csv": (
        CSV_HEADER + "0.1,0.2,1,2,3,4\n0.3,0.4,1",
        "data: truncated.csv, line 3: 3 fields, the header has 6 (a truncated or extra row?)",
    ),
    "letters.csv": (
        CSV_HEADER + "0.1,0.2,1,2,3,4\n0.3,abc,1,2,3,4\n",
        "data: letters.csv, line 3, column theta_1: 'abc' is not a number",
    ),
    "noangle.csv": (
        CSV_HEADER + "0.1,,1,2,3,4\n",
        "data: noangle.csv, line 2, column theta_1: empty (every joint angle must be given)",
    ),
    "noheader.csv": ("a,b\n1,2\n", "data: noheader.csv, line 1: the header has no theta_0, theta_1, … columns (got a, b)"),
}


@pytest.mark.parametrize("name", sorted(BAD_DATA))
def test_bad_data_files(workdir, capsys, name):
    text, expected = BAD_DATA[name]
    if text is not None:
        (workdir / name).write_text(text)
    assert fails(["train", LEARN, "--set", f"data={name}", *TINY_TRAINING], capsys, workdir) == expected


def test_a_truncated_or_foreign_npz(workdir, capsys):
    np.savez(workdir / "good.npz", angles=np.zeros((10, 2)), positions=np.ones((10, 2, 2)))
    data = (workdir / "good.npz").read_bytes()
    (workdir / "cut.npz").write_bytes(data[: len(data) // 2])
    msg = fails(["train", LEARN, "--set", "data=cut.npz", *TINY_TRAINING], capsys, workdir)
    assert (
        msg
        == "data: cut.npz: not a readable .npz file, truncated or not made by numpy.savez (BadZipFile: File is not a zip file)"
    )
    np.savez(workdir / "other.npz", angles=np.zeros((10, 2)))
    msg = fails(["train", LEARN, "--set", "data=other.npz", *TINY_TRAINING], capsys, workdir)
    assert msg == "data: other.npz: missing arrays ['positions'] (has ['angles'])"


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    """A real ``checkpoint.pt`` of a tiny training run."""
    out = tmp_path_factory.mktemp("trained")
    assert main(["train", LEARN, "--out", str(out / "run"), *TINY_TRAINING]) == 0
    return out / "run" / "checkpoint.pt"


def test_bad_checkpoints_to_resume(workdir, capsys, checkpoint):
    args = ["train", LEARN, *TINY_TRAINING, "--set", "epochs=2", "--set"]
    assert fails([*args, "resume=nope.pt"], capsys, workdir) == "resume: nope.pt: no such file"
    data = checkpoint.read_bytes()
    (workdir / "cut.pt").write_bytes(data[: len(data) // 2])
    msg = fails([*args, "resume=cut.pt"], capsys, workdir)
    assert msg.startswith("resume: cut.pt: not a readable checkpoint, truncated or not made by torch.save ("), msg
    torch.save({"weights": torch.zeros(2)}, workdir / "other.pt")
    msg = fails([*args, "resume=other.pt"], capsys, workdir)
    assert msg == "resume: other.pt: not a learn_kinematics checkpoint (no agent, optimizer, epoch, scale, generator)"
    msg = fails([*args, f"resume={checkpoint}", "--set", "true_lengths=[50,50]"], capsys, workdir)
    assert msg.startswith(f"resume: {checkpoint}: the checkpoint was trained on data of reach "), msg


def test_a_checkpoint_of_another_body(workdir, capsys, checkpoint):
    """Same reach, other number of links: the checkpoint does not fit the model."""
    state = torch.load(checkpoint, weights_only=True)
    angles, positions = lk.generate_dataset(
        lk.LearnKinematicsConfig(true_lengths=[250.0, 250.0]), torch.Generator().manual_seed(0), 300
    )
    positions = positions / positions.norm(dim=-1).max() * state["scale"]  # the checkpoint's reach, two links
    lk.save_npz(workdir / "two.npz", angles, positions)
    msg = fails(["train", LEARN, *TINY_TRAINING, "--set", "data=two.npz", "--set", f"resume={checkpoint}"], capsys, workdir)
    assert msg.startswith(f"resume: {checkpoint}: does not fit this model (Error(s) in loading state_dict"), msg


# ------------------------------------------------------------------------------- in a real process
def pcaif(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-m", "pcaif.cli", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=120
    )


def test_a_process_prints_one_line_and_debug_shows_the_traceback(tmp_path, monkeypatch):
    quiet = pcaif("train", "my.yml", cwd=tmp_path)
    assert (quiet.returncode, quiet.stdout, quiet.stderr) == (2, "", "pcaif: error: my.yml: no such config file\n")
    assert "Traceback" not in quiet.stderr
    loud = pcaif("--debug", "train", "my.yml", cwd=tmp_path)
    assert loud.returncode == 1 and "Traceback (most recent call last)" in loud.stderr
    assert loud.stderr.rstrip().endswith("ConfigError: my.yml: no such config file")
    assert list(tmp_path.iterdir()) == []
    monkeypatch.chdir(tmp_path)
    for args in (["--debug", "run", "nope"], ["run", "nope", "--debug"]):  # before or after the command: raised
        with pytest.raises(tasks.UnknownTaskError, match="unknown task 'nope'"):
            main(args)


def test_a_gif_run_prints_no_library_info_and_no_warning(tmp_path):
    done = pcaif("run", "reach", "--steps", "3", "--gif", "--out", "run", "--no-progress", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stderr == "reach: wrote run\n"  # no matplotlib 'Animation.save using …', no torch warning
    assert (tmp_path / "run" / "reach.gif").stat().st_size > 0


def test_the_first_jvp_raises_no_torch_deprecation_warning(tmp_path):
    """torch warns that torch.jit.script is deprecated on the first jvp of a process (2.13: DeprecationWarning)."""
    code = "import torch, pcaif; torch.func.jvp(torch.sin, (torch.ones(2),), (torch.ones(2),)); print('ok')"
    flags = ["-W", "error::DeprecationWarning", "-W", "error::FutureWarning"]
    quiet = subprocess.run([sys.executable, *flags, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert (quiet.returncode, quiet.stdout) == (0, "ok\n"), quiet.stderr
    bare = subprocess.run(
        [sys.executable, *flags, "-c", code.replace(", pcaif", "")], capture_output=True, text=True, timeout=120
    )
    if torch.__version__ >= "2.13":  # the oracle: without pcaif's loading the same call warns
        assert bare.returncode != 0 and "torch.jit.script` is deprecated" in bare.stderr


# ------------------------------------------------------------------------------ nothing left half-done
def test_a_failed_run_leaves_no_default_run_folder(workdir, capsys):
    fails(["train", LEARN, "--set", "data=missing.csv", *TINY_TRAINING], capsys, workdir)
    assert not (workdir / "runs").exists()


def test_a_diverging_run_writes_its_status_and_steps(workdir, capsys):
    args = ["run", "reach", "--steps", "100", "--out", "div", "--set", "integrator.dt=50", "--set", "proprio.dt_action=0.1"]
    assert main(args) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("pcaif: error: unit 'arm': belief update at step ")
    diverged_at = int(re.search(r"at step (\d+)", err[0]).group(1))
    metrics = json.loads((workdir / "div" / "metrics.json").read_text())
    assert metrics["status"] == "diverged" and metrics["steps"] == diverged_at > 0
    assert metrics["error"] == "DivergenceError: " + err[0].removeprefix("pcaif: error: ")
    events = EventAccumulator(str(workdir / "div" / "tb"))
    events.Reload()
    assert [e.step for e in events.Scalars("free_energy/total")] == list(range(diverged_at))  # every step taken, flushed


class Interrupt(Callback):
    """Ctrl-C during step ``at``: Python raises KeyboardInterrupt in whatever code runs then."""

    def __init__(self, at: int):
        self.at = at

    def on_step(self, t, out, obs, info, agent):
        if t == self.at:
            raise KeyboardInterrupt


class InterruptedReach(ReachTask):
    name = "reach_interrupted"

    def callbacks(self):
        return [Interrupt(at=4)]


def test_an_interrupted_run_writes_its_status_and_steps(workdir, capsys, monkeypatch):
    monkeypatch.setitem(tasks._REGISTERED, InterruptedReach.name, InterruptedReach)
    assert main(["run", InterruptedReach.name, "--steps", "50", "--out", "cut", "--no-progress"]) == 130
    assert capsys.readouterr().err == "pcaif: interrupted\n"
    metrics = json.loads((workdir / "cut" / "metrics.json").read_text())
    assert (metrics["status"], metrics["steps"], metrics["error"]) == ("interrupted", 5, "KeyboardInterrupt")  # step 4 was taken
    events = EventAccumulator(str(workdir / "cut" / "tb"))
    events.Reload()
    assert [e.step for e in events.Scalars("free_energy/total")] == [0, 1, 2, 3, 4]


def test_an_interrupted_training_writes_its_epochs(workdir, capsys, monkeypatch):
    real, calls = lk.run_epoch, []

    def second_epoch_interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(lk, "run_epoch", second_epoch_interrupted)
    assert main(["train", LEARN, "--out", "cut", "--set", "samples=300", "--set", "epochs=3", "--no-progress"]) == 130
    metrics = json.loads((workdir / "cut" / "metrics.json").read_text())
    assert (metrics["status"], metrics["epochs"], metrics["steps"]) == ("interrupted", 1, 1)  # 300 samples: one minibatch of 250
    events = EventAccumulator(str(workdir / "cut" / "tb"))
    events.Reload()
    assert [e.step for e in events.Scalars("free_energy/total")] == [1]


class FailsBeforeItsFirstStep(ReachTask):
    name = "reach_fails_at_start"

    def callbacks(self):
        class Broken(Callback):
            def on_start(self, agent, plant, obs):
                raise RuntimeError("broken sink")

        return [Broken()]


def test_a_run_that_fails_before_its_first_step_removes_the_folder_it_made(tmp_path, monkeypatch):
    monkeypatch.setitem(tasks._REGISTERED, FailsBeforeItsFirstStep.name, FailsBeforeItsFirstStep)
    with pytest.raises(RuntimeError, match="broken sink"):
        run_task(FailsBeforeItsFirstStep.name, out=tmp_path / "new", progress=False)
    assert not (tmp_path / "new").exists()
    mine = tmp_path / "mine"  # a folder the user made is not removed
    mine.mkdir()
    (mine / "notes.txt").write_text("keep\n")
    with pytest.raises(RuntimeError, match="broken sink"):
        run_task(FailsBeforeItsFirstStep.name, out=mine, progress=False)
    assert (mine / "notes.txt").read_text() == "keep\n"


# ------------------------------------------------------------------------------------------------- API
def test_an_agent_without_units_and_a_unit_of_no_agents():
    with pytest.raises(ValueError, match="agent: needs at least one unit, got none"):
        Agent([], dt=0.1)
    for batch in (0, -2, 1.5, True):
        with pytest.raises(ValueError, match=rf"unit 'arm': batch_size must be an integer >= 1, got {batch!r}"):
            Unit("arm", (1,), batch_size=batch)
    for dt, dt_action in ((float("nan"), None), (0.1, float("inf")), (0.0, None)):
        with pytest.raises(ValueError, match="agent: dt and dt_action must be finite and > 0"):
            Agent([Unit("arm", (1,))], dt=dt, dt_action=dt_action)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"state_shape": (0,)}, r"unit 'arm': state_shape \(0,\) has an empty axis"),
        ({"state_shape": (2, 0)}, r"unit 'arm': state_shape \(2, 0\) has an empty axis"),
        ({"state_shape": (1,), "cause_shape": (0,)}, r"unit 'arm': cause_shape \(0,\) has an empty axis"),
    ],
)
def test_a_unit_with_an_empty_axis(kwargs, message):
    """A unit without states would infer nothing, silently (its free energy is 0 whatever it observes)."""
    with pytest.raises(ValueError, match=message):
        Unit("arm", **kwargs)
    assert Unit("arm", ()).mu_x.shape == (1, 2)  # a scalar state is one number an order, not an empty one


def test_a_reset_to_no_agents_changes_nothing():
    agent = Agent([Unit("arm", (2,), init_state=torch.tensor([0.5, -0.5]), batch_size=3)], dt=0.1)
    agent.units["arm"].mu_x[:, 1] = 2.0
    before = {k: v.clone() for k, v in agent.state_dict().items()}
    with pytest.raises(ValueError, match="unit 'arm': batch_size must be an integer >= 1, got 0"):
        agent.reset(0)
    torch.testing.assert_close(agent.state_dict(), before, rtol=0, atol=0)


@pytest.mark.parametrize(
    "bad, message",
    [
        (lambda mu: {"hand": (mu, None)}, r"set_beliefs: unknown unit 'hand' \(units: \['arm'\]\)"),
        (lambda mu: {"arm": (mu[:, :1], None)}, r"set_beliefs: unit 'arm' mu_x has shape \(3, 1, 2\), expected \(3, 2, 2\)"),
        (lambda mu: {"arm": (mu.numpy(), None)}, "set_beliefs: unit 'arm' mu_x: expected a tensor, got ndarray"),
        (lambda mu: {"arm": (torch.full_like(mu, float("nan")), None)}, "set_beliefs: unit 'arm' mu_x: contains NaN or Inf"),
        (
            lambda mu: {"arm": (mu.double(), None)},
            "set_beliefs: unit 'arm' mu_x is torch.float64 on cpu, the beliefs are torch.float32",
        ),
    ],
)
def test_set_beliefs_names_the_unit_and_leaves_the_beliefs(bad, message):
    agent = Agent([Unit("arm", (2,), batch_size=3)], dt=0.1)
    mu = torch.randn(3, 2, 2, generator=torch.Generator().manual_seed(0))
    agent.set_beliefs({"arm": (mu, None)})
    with pytest.raises(ValueError, match=message):
        agent.set_beliefs(bad(mu.clone()))
    assert torch.equal(agent.units["arm"].mu_x, mu)


def tiny_model(batch: int = 1) -> DiscreteModel:
    """Two factors (3 and 2 states, 2 and 1 controls), one modality; ``batch`` copies of ``A``."""
    A = torch.full((batch, 2, 3, 2), 0.5)
    B = [torch.eye(3)[:, :, None].expand(3, 3, 2).clone(), torch.eye(2)[:, :, None]]
    return DiscreteModel([A], B, dtype=torch.float64)


QS = [torch.tensor([[0.2, 0.3, 0.5]], dtype=torch.float64), torch.tensor([[0.4, 0.6]], dtype=torch.float64)]


@pytest.mark.parametrize(
    "qs, message",
    [
        (
            [QS[0][0], QS[1]],
            r"qs\[0\] \(factor 0\): expected shape \(B, 3\), got \(3,\); add the batch axis, e.g. qs\[0\]\[None\]",
        ),
        ([QS[0].numpy(), QS[1]], r"qs\[0\]: expected a torch tensor \(B, 3\), got ndarray"),
        ([QS[0]], r"qs: expected 2 tensors, one per state factor, got 1"),
        (QS[0], r"qs: expected a list of 2 tensors \(B, S_f\), one per state factor, got Tensor"),
        ([QS[0], torch.ones(1, 3, dtype=torch.float64) / 3], r"qs\[1\] \(factor 1\): expected shape \(B, 2\), got \(1, 3\)"),
        ([QS[0], QS[1] * 2], r"qs\[1\] \(factor 1\): each row must sum to 1 within 1e-05; row 0: 2"),
        ([QS[0] - 0.25, QS[1]], r"qs\[0\] \(factor 0\): expected finite, non-negative probabilities"),
        ([QS[0].repeat(2, 1), QS[1]], r"qs: batch sizes must be one common size, got \[2, 1\]"),
    ],
)
def test_evaluate_policies_names_the_bad_posterior(qs, message):
    model = tiny_model()
    policies = Policies.enumerate(model.num_controls, 2)
    kept = [q.clone() if isinstance(q, torch.Tensor) else q.copy() for q in qs]
    with pytest.raises(ValueError, match=message):
        evaluate_policies(model, qs, policies)
    for q, k in zip(qs, kept, strict=True):
        assert np.array_equal(np.asarray(q), np.asarray(k))
    evaluate_policies(model, QS, policies)  # the good posterior is accepted


def test_evaluate_policies_batch_must_fit_the_model():
    model = tiny_model(batch=3)
    policies = Policies.enumerate(model.num_controls, 1)
    with pytest.raises(ValueError, match=r"qs: batch sizes must be 3 \(the model's\), got \[2, 2\]"):
        evaluate_policies(model, [q.repeat(2, 1) for q in QS], policies)
    assert evaluate_policies(model, [q.repeat(3, 1) for q in QS], policies).G.shape == (3, policies.num_policies)


def test_resolve_config_rejects_non_finite_positives():
    for value in (float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="integrator.dt must be finite and > 0"):
            resolve_config("reach", {"integrator.dt": value})
