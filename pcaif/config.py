"""Typed task configs: dataclass defaults, YAML files that hold what differs, ``--set`` overrides."""

from __future__ import annotations

import dataclasses
import os
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import torch
import yaml

__all__ = ["TaskConfig", "ConfigError", "build_config", "config_dir", "parse_overrides", "to_dict"]

C = TypeVar("C", bound="TaskConfig")


class ConfigError(ValueError):
    """A config key or value is not valid for the task."""


@dataclasses.dataclass
class TaskConfig:
    """Settings every task has.

    Attributes:
        steps: number of perception–action cycles.
        seed: seed of the plant's generator.
        batch_size: independent agents run at once.
        dt: belief update step and plant time step.
        substeps: Euler steps of the agent per plant step (:attr:`pcaif.Agent.substeps`), for stiff models.
        log_every: steps between TensorBoard scalars.
        device: torch device.
        dtype: ``float32`` or ``float64``.
        compile: use the traced and compiled update (:meth:`pcaif.Agent.compile_update`).
    """

    steps: int = 300
    seed: int = 0
    batch_size: int = 1
    dt: float = 0.3
    substeps: int = 1
    log_every: int = 1
    device: str = "cpu"
    dtype: str = "float32"
    compile: bool = False

    def validate(self) -> None:
        """Check values; tasks extend this. Raises :class:`ConfigError` naming the field."""
        for name in ("steps", "batch_size", "log_every", "substeps"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        self.require_positive("dt")

        if self.dtype not in ("float32", "float64"):
            raise ConfigError(f"dtype must be float32 or float64, got {self.dtype!r}")
        self._check_device()

    def _check_device(self) -> None:
        try:
            device = torch.device(self.device)
        except RuntimeError:
            raise ConfigError(f"device: {self.device!r} is not a torch device (e.g. cpu, cuda, cuda:1)") from None
        if device.type == "cuda" and not torch.cuda.is_available():
            raise ConfigError(f"device: {self.device!r} requested but CUDA is not available here")

    def require_length(self, length: int, *names: str) -> None:
        """Raise :class:`ConfigError` unless every named list field has ``length`` entries."""
        for name in names:
            if len(getattr(self, name)) != length:
                raise ConfigError(f"{name} must have {length} entries, got {getattr(self, name)}")

    def require_positive(self, *names: str) -> None:
        """Raise :class:`ConfigError` unless every named field is > 0."""
        for name in names:
            if getattr(self, name) <= 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")


def config_dir() -> Path:
    """``$PCAIF_CONFIG_DIR`` or the repository's ``configs/``."""
    env = os.environ.get("PCAIF_CONFIG_DIR")
    return Path(env) if env else Path(__file__).resolve().parent.parent / "configs"


def parse_overrides(pairs: Sequence[str]) -> dict[str, Any]:
    """``["a=1", "b=[1, 2]"]`` → ``{"a": 1, "b": [1, 2]}`` (values parsed as YAML)."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set expects key=value, got {pair!r}")
        out[key.strip()] = yaml.safe_load(value)
    return out


def _coerce_value(hint: Any, value: Any, name: str) -> Any:
    """``value`` as the type ``hint`` says (recursively for lists and dicts), or :class:`ConfigError`."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        for option in options:
            try:
                return _coerce_value(option, value, name)
            except ConfigError:
                pass
        raise ConfigError(f"{name}: expected {' or '.join(_type_name(a) for a in args)}, got {value!r}")
    if origin in (list, tuple) and isinstance(value, (list, tuple)):
        item = args[0] if args else Any
        return [_coerce_value(item, v, f"{name}[{i}]") for i, v in enumerate(value)]
    if origin is dict and isinstance(value, dict):
        return dict(value)
    if hint is Any:
        return value
    if hint is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if hint in (int, bool, str) and type(value) is hint:
        return value
    if hint is dict and isinstance(value, dict):
        return dict(value)
    raise ConfigError(f"{name}: expected {_type_name(hint)}, got {value!r}")


def _type_name(hint: Any) -> str:
    return "null" if hint is type(None) else str(hint) if typing.get_origin(hint) else getattr(hint, "__name__", str(hint))


def _coerce(cls: type, name: str, value: Any) -> Any:
    return _coerce_value(typing.get_type_hints(cls)[name], value, name)


def build_config(cls: type[C], *layers: Mapping[str, Any], source: str = "config") -> C:
    """Dataclass defaults, then each mapping of ``layers`` in turn; unknown keys are an error."""
    valid = [f.name for f in dataclasses.fields(cls)]
    values: dict[str, Any] = {}
    for layer in layers:
        unknown = sorted(set(layer) - set(valid))
        if unknown:
            raise ConfigError(f"{source}: unknown key(s) {unknown}; valid keys: {', '.join(valid)}")
        values.update({k: _coerce(cls, k, v) for k, v in layer.items()})
    cfg = cls(**values)
    cfg.validate()
    return cfg


def to_dict(cfg: TaskConfig) -> dict[str, Any]:
    return dataclasses.asdict(cfg)


def load_yaml(path: Path) -> dict[str, Any]:
    if not path.exists():
        return {}
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys to values")
    return data
