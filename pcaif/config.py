"""Task configs: a tree of component settings, merged from YAML files and dotted ``--set`` overrides.

A task's config is a :class:`TaskConfig` dataclass whose fields are run settings and its components'
:class:`~pcaif.core.settings.Settings`. :func:`build_config` starts from the dataclass defaults (each
component owns its own), merges each layer in turn with OmegaConf's structured configs (typed: a value
of the wrong type is an error naming its dotted key), then validates the tree. A YAML file may name
``presets`` (shared layers, one file each, merged before the file's own values).
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import torch
import yaml
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from .core.settings import ConfigError, IntegratorSettings, Settings

__all__ = [
    "ConfigError",
    "IntegratorSettings",
    "Settings",
    "TaskConfig",
    "build_config",
    "config_layers",
    "load_yaml",
    "nest",
    "parse_overrides",
    "to_dict",
]

C = TypeVar("C", bound="TaskConfig")
PRESETS_KEY = "presets"  #: the YAML key naming the presets a config file builds on


@dataclasses.dataclass
class TaskConfig(Settings):
    """Settings every task has.

    Attributes:
        steps: number of perception–action cycles.
        seed: seed of the plant's generator.
        batch_size: independent agents run at once.
        log_every: steps between TensorBoard scalars.
        device: torch device.
        dtype: ``float32`` or ``float64``.
        compile: use the traced and compiled update (:meth:`pcaif.Agent.compile_update`).
        integrator: ``dt`` and ``substeps`` of the agent (and ``dt`` of the plant).

    A config class whose task's build chooses the substeps from the energy's curvature sets
    :attr:`chooses_substeps` (the IE arm's); elsewhere ``integrator.substeps`` 0 is refused.
    """

    chooses_substeps: typing.ClassVar[bool] = False

    steps: int = 300
    seed: int = 0
    batch_size: int = 1
    log_every: int = 1
    device: str = "cpu"
    dtype: str = "float32"
    compile: bool = False
    integrator: IntegratorSettings = dataclasses.field(default_factory=IntegratorSettings)

    @property
    def dt(self) -> float:
        """The plant's (and the beliefs') time step, ``integrator.dt``."""
        return self.integrator.dt

    def check(self) -> None:
        self.require_at_least(1, "steps", "batch_size", "log_every")
        if self.integrator.substeps == 0 and not self.chooses_substeps:
            raise ConfigError(
                "integrator.substeps must be an integer >= 1 (0, chosen from the curvature, is the IE arm's), got 0"
            )
        if self.dtype not in ("float32", "float64"):
            raise ConfigError(f"dtype must be float32 or float64, got {self.dtype!r}")
        try:
            device = torch.device(self.device)
        except RuntimeError:
            raise ConfigError(f"device: {self.device!r} is not a torch device (e.g. cpu, cuda, cuda:1)") from None
        if device.type == "cuda" and not torch.cuda.is_available():
            raise ConfigError(f"device: {self.device!r} requested but CUDA is not available here")


def nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    """``{"a.b": 1, "c": 2}`` → ``{"a": {"b": 1}, "c": 2}`` (nested mappings are nested further)."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        *parents, leaf = str(key).split(".")
        node = out
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{key}: '{part}' is set both as a value and as a group")
        node[leaf] = nest(value) if isinstance(value, Mapping) else value
    return out


def parse_overrides(pairs: Sequence[str]) -> dict[str, Any]:
    """``["a.b=1", "c=[1, 2]"]`` → ``{"a": {"b": 1}, "c": [1, 2]}`` (values parsed as YAML)."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects key=value, got {pair!r}")
        try:
            out[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as err:
            raise ConfigError(f"--set {pair}: the value is not valid YAML: {_yaml_problem(err)}") from None
    return nest(out)


def _check_keys(cls: type, layer: Mapping[str, Any], prefix: str, source: str) -> None:
    """Raise :class:`ConfigError` for a key of ``layer`` that ``cls`` (a dataclass) has not, listing the valid ones."""
    names = _names(cls)
    for key, value in layer.items():
        if key not in names:
            where = f" under '{prefix.rstrip('.')}'" if prefix else ""
            raise ConfigError(f"{source}: unknown key '{prefix}{key}'; valid keys{where}: {', '.join(names)}")
        sub = _settings_type(cls, key)
        if sub is not None:
            if not isinstance(value, Mapping):
                raise ConfigError(f"{source}: '{prefix}{key}' is a group of settings ({', '.join(_names(sub))}), got {value!r}")
            _check_keys(sub, value, f"{prefix}{key}.", source)


def _names(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def _settings_type(cls: type, name: str) -> type | None:
    """The settings class of field ``name`` of ``cls``, or ``None`` when it holds a plain value."""
    hint = typing.get_type_hints(cls)[name]
    return hint if isinstance(hint, type) and issubclass(hint, Settings) else None


def build_config(cls: type[C], *layers: Mapping[str, Any], source: str = "config", sources: Sequence[str] | None = None) -> C:
    """Dataclass defaults, then each (nested or dotted) mapping of ``layers`` in turn, validated.

    Args:
        source: what the errors name (a task, a file); sources: one such name a layer (e.g. the file it came
            from) for the errors of that layer's keys and values; ``source`` names those of the merged config.

    Raises:
        ConfigError: an unknown key (the valid ones at its level are listed), a value of the wrong type,
            or a value the settings' own checks refuse; the message names the dotted key.
    """
    merged = OmegaConf.structured(cls)
    for i, layer in enumerate(layers):
        where = source if sources is None else sources[i]
        layer = nest(layer)
        _check_keys(cls, layer, "", where)
        try:
            merged = OmegaConf.merge(merged, layer)
        except OmegaConfBaseException as err:
            key = getattr(err, "full_key", "") or "?"
            raise ConfigError(f"{where}: {key}: {str(err).splitlines()[0]}") from None
    cfg = OmegaConf.to_object(merged)
    try:
        cfg.validate()
    except ConfigError as err:
        raise ConfigError(f"{source}: {err}") from None
    return cfg


def to_dict(cfg: Settings) -> dict[str, Any]:
    """The config as plain nested dicts and lists (for ``config.yaml``)."""
    return dataclasses.asdict(cfg)


def load_yaml(path: Path | Any) -> dict[str, Any]:
    """A YAML mapping from ``path`` (a file or an ``importlib.resources`` traversable).

    Raises:
        ConfigError: the file does not exist, does not parse, or is not a mapping.
    """
    if not path.is_file():
        raise ConfigError(f"{path}: no such config file")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file (a config is YAML)") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = "" if mark is None else f", line {mark.line + 1}, column {mark.column + 1}"
        raise ConfigError(f"{path}{where}: not valid YAML: {_yaml_problem(err)}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys to values, got {type(data).__name__}")
    return data


def _yaml_problem(err: yaml.YAMLError) -> str:
    """What a YAML error says went wrong, in one line (``expected ',' or ']', but got ...``)."""
    problem = getattr(err, "problem", None) or str(err).splitlines()[0]
    context = getattr(err, "context", None)
    return f"{problem} ({context})" if context else problem


def config_layers(path: Path | Any, presets_dir: Path | Any | None) -> list[dict[str, Any]]:
    """The layers of one config file: each preset it names (``presets: [name, …]``, from ``presets_dir``), then its own values."""
    data = load_yaml(path)
    names = data.pop(PRESETS_KEY, [])
    names = [names] if isinstance(names, str) else names
    if not isinstance(names, Iterable) or not all(isinstance(n, str) for n in names):
        raise ConfigError(f"{path}: '{PRESETS_KEY}' must be a list of preset names, got {names!r}")
    layers = []
    for name in names:
        preset = None if presets_dir is None else presets_dir / f"{name}.yaml"
        if preset is None or not preset.is_file():
            found = [] if presets_dir is None or not presets_dir.is_dir() else presets_dir.iterdir()
            available = sorted(p.name.removesuffix(".yaml") for p in found if p.name.endswith(".yaml"))
            raise ConfigError(f"{path}: unknown preset '{name}' (presets: {', '.join(available)})")
        layers.append(load_yaml(preset))
    return [*layers, data]
