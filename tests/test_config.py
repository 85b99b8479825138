"""Configs: every task's YAML holds only what differs from its defaults, presets are written once, dotted
overrides address the tree, and the package ships its tasks and configs (a non-editable install runs)."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from pcaif.config import PRESETS_KEY, ConfigError, Settings, TaskConfig, build_config, load_yaml, nest, parse_overrides
from pcaif.runner import resolve_config
from pcaif.tasks import ENTRY_POINT_GROUP, get_task, list_tasks

ROOT = Path(__file__).resolve().parent.parent


def restated(layer: dict, defaults: dict, prefix: str = "") -> list[str]:
    """Dotted keys of ``layer`` whose value equals the one in ``defaults`` (groups are walked)."""
    out = []
    for key, value in layer.items():
        default = defaults.get(key)
        if isinstance(value, dict) and isinstance(default, dict):
            out += restated(value, default, f"{prefix}{key}.")
        elif value == default:
            out.append(f"{prefix}{key}")
    return out


def defaults_of(cls, *layers) -> dict:
    return OmegaConf.to_container(OmegaConf.merge(OmegaConf.structured(cls.config_cls), *[nest(x) for x in layers]))


@pytest.mark.parametrize("name", sorted(list_tasks()))
def test_a_task_yaml_restates_no_default(name):
    cls = get_task(name)
    data = load_yaml(cls.config_file())
    presets = [load_yaml(cls.config_dir() / "presets" / f"{p}.yaml") for p in data.pop(PRESETS_KEY, [])]
    for i, preset in enumerate(presets):  # a preset changes what it names, over the defaults and earlier presets
        assert not restated(preset, defaults_of(cls, cls.defaults(), *presets[:i])), (name, i)
    assert not restated(data, defaults_of(cls, cls.defaults(), *presets)), name


def test_the_stiff_preset_is_written_once():
    users = [n for n in list_tasks() if "stiff_ie" in load_yaml(get_task(n).config_file()).get(PRESETS_KEY, [])]
    assert len(users) >= 4, users
    for name in users:
        cfg = resolve_config(name)
        assert cfg.ie.pi_extrinsic == 3.0, name
    assert "integrator" not in load_yaml(ROOT / "configs" / "presets" / "stiff_ie.yaml")  # the IE arm chooses its substeps
    configs = ROOT / "configs"
    assert sum("pi_extrinsic: 3.0" in p.read_text() for p in configs.rglob("*.yaml")) == 1


def test_dotted_and_nested_overrides_are_the_same():
    dotted = resolve_config("reach_avoid", {"planner.iters": 7, "ie.pi_extrinsic": 2.0})
    nested = resolve_config("reach_avoid", {"planner": {"iters": 7}, "ie": {"pi_extrinsic": 2.0}})
    assert dotted == nested and dotted.planner.iters == 7 and dotted.planner.enabled  # the YAML's values stay
    assert parse_overrides(["planner.iters=7", "body.lengths=[1, 2]"]) == {"planner": {"iters": 7}, "body": {"lengths": [1, 2]}}


def test_overrides_come_after_the_yaml_and_presets():
    cfg = resolve_config("reach_avoid", {"integrator.substeps": 2})
    assert cfg.integrator.substeps == 2 and cfg.ie.pi_extrinsic == 3.0 and cfg.steps == 400


def test_a_named_config_file_must_exist_and_parse(tmp_path):
    with pytest.raises(ConfigError, match="no such config file"):
        resolve_config("reach", path=tmp_path / "reach.yml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("steps: [1,\n")
    with pytest.raises(ConfigError, match=r"bad.yaml, line 2, column 1: not valid YAML: expected the node content"):
        resolve_config("reach", path=bad)
    unknown = tmp_path / "preset.yaml"
    unknown.write_text("presets: [nope]\n")
    with pytest.raises(ConfigError, match=r"unknown preset 'nope' \(presets: .*stiff_ie"):
        resolve_config("reach_avoid", path=unknown)


def test_a_key_set_both_as_value_and_group_is_an_error():
    with pytest.raises(ConfigError, match="'planner' is set both as a value and as a group"):
        nest({"planner": 1, "planner.iters": 2})


@dataclasses.dataclass
class Inner(Settings):
    rate: float = 1.0

    def check(self):
        self.require_positive("rate")


@dataclasses.dataclass
class Outer(TaskConfig):
    inner: Inner = dataclasses.field(default_factory=Inner)


def test_settings_validate_names_the_dotted_field():
    with pytest.raises(ConfigError, match=r"inner.rate must be finite and > 0, got -1.0"):
        build_config(Outer, {"inner.rate": -1.0})
    with pytest.raises(ConfigError, match=r"integrator.dt must be finite and > 0, got nan"):
        build_config(Outer, {"integrator.dt": float("nan")})


def test_the_wheel_ships_every_task_and_its_config(tmp_path):
    shutil.rmtree(ROOT / "build", ignore_errors=True)  # setuptools' staging folder: a stale one would ship removed modules
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(tmp_path), str(ROOT)],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("pcaif-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for task in list_tasks():
        assert f"models/configs/{task}.yaml" in names, task
    packages = {n.split("/")[1] for n in names if n.startswith("models/") and n.count("/") == 2}
    modules = {n.split("/")[1].removesuffix(".py") for n in names if n.startswith("models/") and n.count("/") == 1}
    assert not packages & modules, packages & modules  # a task is a module or a package, not both
    assert "models/configs/presets/stiff_ie.yaml" in names
    entry_points = next(n for n in names if n.endswith("entry_points.txt"))
    text = zipfile.ZipFile(wheel).read(entry_points).decode()
    assert f"[{ENTRY_POINT_GROUP}]" in text and "reach = models.reach:ReachTask" in text
    # installed without the source tree (not editable), a task runs from another directory
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(wheel)], check=True)
    run_dir = tmp_path / "elsewhere"
    run_dir.mkdir()
    env = {**os.environ, "PYTHONPATH": str(target)}
    probe = "import models, pcaif; print(models.__file__); print(pcaif.__file__)"
    where = subprocess.run([sys.executable, "-c", probe], cwd=run_dir, env=env, capture_output=True, text=True, check=True)
    assert all(line.startswith(str(target)) for line in where.stdout.split()), where.stdout
    out = run_dir / "run"
    cmd = [sys.executable, "-m", "pcaif.cli", "run", "reach", "--steps", "3", "--out", str(out), "--no-progress"]
    subprocess.run(cmd, cwd=run_dir, env=env, check=True, capture_output=True)
    assert json.loads((out / "metrics.json").read_text())["steps"] == 3


def test_a_task_registered_at_run_time_without_a_package_runs_on_its_defaults():
    from pcaif.tasks import _REGISTERED, Task, register_task

    class NotebookTask(Task):
        name = "notebook_task"
        config_cls = TaskConfig

    NotebookTask.__module__ = "__main__"  # defined in a script or a notebook: no package, no shipped configs
    register_task(NotebookTask)
    try:
        assert NotebookTask.config_file() is None
        assert resolve_config("notebook_task", {"steps": 7}).steps == 7
        with pytest.raises(ValueError, match="already registered"):
            register_task(NotebookTask)
    finally:
        del _REGISTERED["notebook_task"]
