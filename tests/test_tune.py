"""``pcaif tune``: Optuna sweeps over a task's settings, each trial a run folder (``pcaif.tune``)."""

from __future__ import annotations

import csv
import json
import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from pcaif.cli import main
from pcaif.config import ConfigError, to_dict
from pcaif.runner import resolve_config
from pcaif.tune import Param, load_space, parse_param, tune

optuna = pytest.importorskip("optuna")

ROOT = Path(__file__).resolve().parent.parent
TASK = "reach"  # 1-DoF: a 20-step run takes well under a second
STEPS = 20
SPACE = ["--param", "pi_dynamics=log:0.5:8", "--param", "integrator.method=choice:euler,implicit"]
FIXED = ["--set", f"steps={STEPS}", "--set", "seed=1"]
DIVERGING = [parse_param("pi_dynamics=log:1e5:1e7")]  # the belief update overflows within a few steps


def _tune_args(out: Path, *extra: str, trials: int = 3) -> list[str]:
    return ["tune", TASK, *SPACE, *FIXED, "--metric", "final_error_deg", "--trials", str(trials), "--seed", "0", "--out", str(out), *extra]


def _flatten(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        out.update(_flatten(value, f"{prefix}{key}.") if isinstance(value, dict) else {f"{prefix}{key}": value})
    return out


def _rows(path: Path) -> list[dict]:
    return list(csv.DictReader(path.read_text().splitlines()))


def _study(out: Path):
    return optuna.load_study(study_name=TASK, storage=f"sqlite:///{out / 'study.db'}")


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("tune") / "sweep"
    assert main(_tune_args(out)) == 0
    return out


def test_every_trial_is_a_run_folder_in_the_sqlite_study(sweep):
    assert (sweep / "study.db").is_file()
    trials = _study(sweep).get_trials()
    assert [t.state.name for t in trials] == ["COMPLETE"] * 3
    for t in trials:
        folder = sweep / f"trial-{t.number}"
        metrics = json.loads((folder / "metrics.json").read_text())
        assert metrics["task"] == TASK and metrics["steps"] == STEPS and metrics["seed"] == 1
        assert t.value == pytest.approx(metrics["final_error_deg"])
        config = yaml.safe_load((folder / "config.yaml").read_text())
        assert config["pi_dynamics"] == pytest.approx(t.params["pi_dynamics"]) and 0.5 <= t.params["pi_dynamics"] <= 8
        assert config["integrator"]["method"] == t.params["integrator.method"] in ("euler", "implicit")
        assert t.user_attrs["folder"] == str(folder.resolve())
    rows = _rows(sweep / "trials.csv")
    assert [int(r["trial"]) for r in rows] == [0, 1, 2] and {r["state"] for r in rows} == {"COMPLETE"}
    assert [float(r["value"]) for r in rows] == pytest.approx([t.value for t in trials])


def test_best_yaml_is_the_best_trials_settings_and_config(sweep):
    study = _study(sweep)
    best = min(study.get_trials(), key=lambda t: t.value)
    layer = yaml.safe_load((sweep / "best.yaml").read_text())
    assert layer["task"] == TASK
    flat = _flatten(layer)
    assert {k: flat[k] for k in best.params} == best.params and flat["steps"] == STEPS and flat["seed"] == 1
    # as a config file in place of the task's YAML, it is the best trial's resolved config
    trial_config = yaml.safe_load((sweep / f"trial-{best.number}" / "config.yaml").read_text())
    assert {"task": TASK, **to_dict(resolve_config(TASK, path=sweep / "best.yaml"))} == trial_config
    summary = json.loads((sweep / "tune.json").read_text())
    assert summary["best"]["trial"] == best.number and summary["best"]["value"] == best.value
    assert summary["best"]["params"] == best.params and summary["trials"]["COMPLETE"] == 3
    assert f"--set integrator.method={best.params['integrator.method']}" in summary["best"]["command"]


def test_hparams_event_files_hold_each_trial(sweep):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    for number in range(3):
        events = EventAccumulator(str(sweep / "tb" / f"trial-{number}"))
        events.Reload()
        assert events.PluginTagToContent("hparams")  # the experiment, session start and end summaries
        (scalar,) = events.Scalars("final_error_deg")
        assert scalar.value == pytest.approx(_study(sweep).trials[number].value)


def test_a_second_process_resumes_the_same_study(sweep, tmp_path):
    shared = tmp_path / "shared.db"
    shutil.copy(sweep / "study.db", shared)  # a copy: the module's sweep stays as it was
    storage = f"sqlite:///{shared}"
    other = tmp_path / "other-machine"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    args = _tune_args(other, "--storage", storage, trials=1)
    done = subprocess.run([sys.executable, "-m", "pcaif.cli", *args], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    trials = optuna.load_study(study_name=TASK, storage=storage).get_trials()
    assert [t.number for t in trials] == [0, 1, 2, 3] and trials[3].state.name == "COMPLETE"
    assert (other / "trial-3" / "metrics.json").is_file() and not (other / "trial-0").exists()
    # the sampler is seeded with --seed plus the trials already there: the resumed trial is not trial 0 again
    assert trials[3].params != trials[0].params
    summary = json.loads((other / "tune.json").read_text())
    assert summary["trials"]["COMPLETE"] == 4 and summary["storage"] == storage


def test_a_stored_study_refuses_another_metric(sweep, tmp_path, capsys):
    args = _tune_args(tmp_path / "t", "--storage", f"sqlite:///{sweep / 'study.db'}", trials=0)
    args[args.index("final_error_deg")] = "free_energy_final"
    assert main(args) == 2
    assert "was made with metric 'final_error_deg', not 'free_energy_final'" in capsys.readouterr().err
    assert len(_study(sweep).trials) == 3 and not (tmp_path / "t").exists()


def test_a_diverging_trial_is_recorded_as_failed(tmp_path, caplog):
    caplog.set_level(logging.WARNING, logger="pcaif.tune")
    summary = tune(TASK, DIVERGING, metric="final_error_deg", trials=2, seed=3, overrides={"steps": STEPS}, out=tmp_path / "a")
    assert summary["trials"] == {"COMPLETE": 0, "FAIL": 2, "RUNNING": 0} and summary["best"] is None
    assert summary["first_error"].startswith("DivergenceError: unit 'arm'")
    assert "no trial finished" in caplog.text and not (tmp_path / "a" / "best.yaml").exists()
    rows = _rows(tmp_path / "a" / "trials.csv")
    assert [r["state"] for r in rows] == ["FAIL", "FAIL"] and all(r["error"].startswith("DivergenceError") for r in rows)
    assert (tmp_path / "a" / "trial-1" / "config.yaml").is_file()
    # the same seed samples the same settings
    tune(TASK, DIVERGING, metric="final_error_deg", trials=2, seed=3, overrides={"steps": STEPS}, out=tmp_path / "b")
    assert [r["pi_dynamics"] for r in rows] == [r["pi_dynamics"] for r in _rows(tmp_path / "b" / "trials.csv")]


def test_a_metric_the_runs_do_not_report_stops_the_sweep(tmp_path):
    space = [parse_param("pi_dynamics=log:1:2")]
    with pytest.raises(ConfigError, match=r"--metric nope: not in .*metrics.json; its numbers: .*final_error_deg"):
        tune(TASK, space, metric="nope", trials=2, seed=0, overrides={"steps": 3}, out=tmp_path)
    assert [t.state.name for t in _study(tmp_path).trials] == ["FAIL"]  # not left running


@pytest.mark.parametrize(
    "param, message",
    [
        ("pi_dynamicz=log:0.5:8", "--param pi_dynamicz=log:0.5:8.0: task 'reach': unknown key 'pi_dynamicz'; valid keys: "),
        ("pi_dynamics=lg:0.5:8", "--param pi_dynamics=lg:0.5:8: unknown kind 'lg'; kinds: float, log, int, logint, choice"),
        ("pi_dynamics=float:2:1", "--param pi_dynamics=float:2:1: expected finite bounds with LOW <= HIGH"),
        ("pi_dynamics=log:0:1", "--param pi_dynamics=log:0:1: a log scale needs LOW > 0"),
        ("steps=int:1.5:9", "--param steps=int:1.5:9: bounds of int must be int numbers"),
        ("log_every=float:1:5", "--param log_every=float:1.0:5.0: task 'reach': log_every: Value '1.0' of type 'float' could not"),
        ("integrator.method=choice:euler,rk4", "--param integrator.method=choice:euler,rk4: task 'reach': integrator.method must be"),
        ("pi_dynamics=choice:", "--param pi_dynamics=choice:: a choice needs at least one value"),
        ("pi_dynamics", "--param expects key=spec"),
        ("seed=int:0:3", "--param seed: also fixed by --set seed"),
    ],
)
def test_a_bad_param_is_one_line_naming_it(tmp_path, capsys, param, message):
    out = tmp_path / "t"
    assert main(["tune", TASK, "--param", param, *FIXED, "--metric", "final_error_deg", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"pcaif: error: {message}") and err.count("\n") == 1
    assert not out.exists()


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--storage", "nodb://host/x"], "--storage nodb://host/x: NoSuchModuleError: Can't load plugin: sqlalchemy.dialects:nodb"),
        (["--trials", "-1"], "--trials must be >= 0, got -1"),
        (["--out", "{file}"], "--out {file}: exists and is not a folder"),
    ],
)
def test_a_bad_sweep_option_is_one_line_and_leaves_no_folder(tmp_path, capsys, extra, message):
    file = tmp_path / "a-file"
    file.write_text("")
    args = [a.format(file=file) for a in _tune_args(tmp_path / "t", *extra)]
    assert main(args) == 2
    assert capsys.readouterr().err == f"pcaif: error: {message.format(file=file)}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"] and file.read_text() == ""


def test_nothing_to_search_and_missing_optuna_are_one_line(tmp_path, capsys, monkeypatch):
    assert main(["tune", TASK, "--metric", "x", "--out", str(tmp_path / "t")]) == 2
    assert "nothing to search: give at least one --param" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "optuna", None)  # import optuna raises ImportError
    assert main(["tune", TASK, *SPACE, "--metric", "x", "--out", str(tmp_path / "t")]) == 2
    assert capsys.readouterr().err == "pcaif: error: pcaif tune needs optuna, an optional extra: pip install 'pcaif[tune]'\n"
    assert not (tmp_path / "t").exists()


def test_a_space_file_nests_keys_and_lists_choices(tmp_path):
    path = tmp_path / "space.yaml"
    path.write_text("proprio:\n  pi: log:0.3:3\n  dt_action: float:0.5:4:0.5\nintegrator.method: [euler, implicit]\nsteps: int:5:9\n")
    space = load_space(path)
    assert space == [
        Param("proprio.pi", "log", 0.3, 3.0),
        Param("proprio.dt_action", "float", 0.5, 4.0, 0.5),
        Param("integrator.method", "choice", choices=("euler", "implicit")),
        Param("steps", "int", 5, 9),
    ]
    assert [parse_param(f"{p.key}={p.spec}") for p in space] == space  # a spec reads back as itself
    assert parse_param("ie.link_orders=choice:1,2,true,null").choices == (1, 2, True, None)  # YAML values, as --set's
