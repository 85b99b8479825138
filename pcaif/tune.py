"""Sweeps of a task's settings with Optuna: ``pcaif tune TASK --param key=spec… --metric NAME`` (the ``tune`` extra).

Each trial is a normal run (:func:`pcaif.runner.run_task`) in ``<out>/trial-<n>`` with the fixed ``--set``
overrides and the trial's sampled settings; its objective is one number of its ``metrics.json``. A run that
raises (diverges, or its sampled settings are refused) or ends with a ``status`` other than a finished one,
or whose metric is NaN or infinite, is recorded as a failed trial and the sweep goes on.

The study lives in an Optuna storage: ``sqlite:///<out>/study.db`` by default, or any RDB URL
(``--storage``), so that processes on many machines add trials to one study (``--study-name``; a study
that exists is loaded). After each trial the tune folder gets ``trials.csv`` (every trial of the study),
``tune.json`` (the sweep and its best trial), ``best.yaml`` (the best trial's config file) and
``tb/trial-<n>`` (TensorBoard's HParams view of the trials this process ran).

A search space entry is ``KEY=SPEC``, with ``KEY`` a dotted config key and ``SPEC`` one of::

    float:LOW:HIGH[:STEP]   uniform              log:LOW:HIGH      log-uniform
    int:LOW:HIGH[:STEP]     uniform integers     logint:LOW:HIGH   log-uniform integers
    choice:A,B,…            categorical (each value parsed as YAML, as ``--set`` values are)

A space file (``--space``) is a YAML mapping of keys (dotted or nested) to such specs, or to a list of
choices.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import json
import logging
import math
import shlex
import shutil
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from .config import ConfigError, load_yaml, nest
from .runner import resolve_config, run_task
from .tasks import get_task

__all__ = ["Param", "load_space", "parse_param", "parse_spec", "tune"]

log = logging.getLogger(__name__)
KINDS = ("float", "log", "int", "logint", "choice")  #: the kinds of a search space entry
FINISHED = frozenset({"ok", "completed", "finished", "done"})  #: ``metrics.json`` statuses of a run that ran to its end
INSTALL_HINT = "pcaif tune needs optuna, an optional extra: pip install 'pcaif[tune]'"


class OptunaMissingError(ImportError):
    """``optuna`` is not installed."""


@dataclasses.dataclass(frozen=True)
class Param:
    """One dimension of the search space: a dotted config key and how to sample it.

    Attributes:
        key: dotted config key (``posture.gain``).
        kind: one of :data:`KINDS`.
        low, high, step: bounds (inclusive) and optional step of a numeric kind.
        choices: the values of ``choice``.
    """

    key: str
    kind: str
    low: float | int | None = None
    high: float | int | None = None
    step: float | int | None = None
    choices: tuple[Any, ...] = ()

    @property
    def spec(self) -> str:
        """The entry as written on the command line (``log:0.05:2``)."""
        if self.kind == "choice":
            return "choice:" + ",".join(_yaml_value(c) for c in self.choices)
        tail = "" if self.step is None else f":{self.step}"
        return f"{self.kind}:{self.low}:{self.high}{tail}"

    def extremes(self) -> list[Any]:
        """The values a config must accept for the space to be searchable: both bounds, or every choice."""
        return list(self.choices) if self.kind == "choice" else [self.low, self.high]

    def distribution(self):
        """The Optuna distribution of this entry."""
        dist = _optuna().distributions
        if self.kind == "choice":
            return dist.CategoricalDistribution(self.choices)
        if self.kind in ("int", "logint"):
            return dist.IntDistribution(self.low, self.high, log=self.kind == "logint", step=self.step or 1)
        return dist.FloatDistribution(self.low, self.high, log=self.kind == "log", step=self.step)


def parse_param(text: str) -> Param:
    """``"posture.gain=log:0.05:2"`` → a :class:`Param`.

    Raises:
        ConfigError: no ``=``, an unknown kind, bounds that are not numbers or not ordered; the message
            names the entry.
    """
    key, sep, spec = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"--param expects key=spec (e.g. posture.gain=log:0.05:2), got {text!r}")
    return parse_spec(key.strip(), spec.strip())


def parse_spec(key: str, spec: str | Sequence[Any]) -> Param:
    """The :class:`Param` of ``key`` from a spec string, or from a list of choices (a space file's form)."""
    if isinstance(spec, Sequence) and not isinstance(spec, str):
        return _choice(key, list(spec), f"{key}={spec!r}")
    if not isinstance(spec, str):
        raise ConfigError(f"--param {key}: expected a spec such as log:0.05:2 or choice:a,b, got {spec!r}")
    where = f"--param {key}={spec}"
    kind, _, args = spec.partition(":")
    if kind not in KINDS:
        raise ConfigError(f"{where}: unknown kind {kind!r}; kinds: {', '.join(KINDS)}")
    if kind == "choice":
        return _choice(key, [yaml.safe_load(v) for v in args.split(",")] if args else [], where)
    return _numeric(key, kind, args.split(":"), where)


def _choice(key: str, values: list[Any], where: str) -> Param:
    if not values:
        raise ConfigError(f"{where}: a choice needs at least one value (choice:a,b)")
    bad = [v for v in values if v is not None and not isinstance(v, (bool, int, float, str))]
    if bad:
        raise ConfigError(f"{where}: choices must be numbers, strings, booleans or null, got {bad[0]!r}")
    return Param(key, "choice", choices=tuple(values))


def _numeric(key: str, kind: str, parts: list[str], where: str) -> Param:
    number = int if kind in ("int", "logint") else float
    most = 2 if kind in ("log", "logint") else 3
    if not 2 <= len(parts) <= most:
        form = f"{kind}:LOW:HIGH" + ("" if most == 2 else "[:STEP]")
        raise ConfigError(f"{where}: expected {form}")
    try:
        low, high, *step = (number(p) for p in parts)
    except ValueError:
        raise ConfigError(f"{where}: bounds of {kind} must be {number.__name__} numbers") from None
    if not (math.isfinite(low) and math.isfinite(high)) or low > high:
        raise ConfigError(f"{where}: expected finite bounds with LOW <= HIGH")
    if kind in ("log", "logint") and low <= 0:
        raise ConfigError(f"{where}: a log scale needs LOW > 0")
    if step and not step[0] > 0:
        raise ConfigError(f"{where}: STEP must be > 0")
    return Param(key, kind, low, high, step[0] if step else None)


def load_space(path: str | Path) -> list[Param]:
    """The search space of a YAML file: keys (dotted or nested) to specs or lists of choices."""
    data = load_yaml(Path(path))
    return [parse_spec(key, spec) for key, spec in _flatten(data)]


def _flatten(tree: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    """``{"a": {"b": 1}}`` → ``("a.b", 1)`` pairs (the inverse of :func:`pcaif.config.nest`)."""
    for key, value in tree.items():
        if isinstance(value, Mapping) and value:
            yield from _flatten(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def _optuna():
    try:
        import optuna
    except ImportError:
        raise OptunaMissingError(INSTALL_HINT) from None
    return optuna


def _yaml_value(value: Any) -> str:
    """``value`` as a ``--set`` value that parses back to itself (``0.1``, ``euler``, ``[1, 2]``)."""
    return yaml.safe_dump(value, default_flow_style=True, width=10**6).removesuffix("\n").removesuffix("\n...")


@dataclasses.dataclass
class _Sweep:
    """What every trial of one ``tune`` call shares."""

    task: str
    space: list[Param]
    fixed: dict[str, Any]  # dotted keys
    metric: str
    root: Path
    storage: str

    def settings(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """The nested overrides of a trial: the fixed ones and the trial's ``params`` (dotted keys)."""
        return nest({**self.fixed, **params})

    def check(self) -> None:
        """Every key of the space and every bound or choice resolve to a valid config (before any trial runs)."""
        resolve_config(self.task, nest(self.fixed))
        for param in self.space:
            if param.key in self.fixed:
                raise ConfigError(f"--param {param.key}: also fixed by --set {param.key}")
            for value in param.extremes():
                try:
                    resolve_config(self.task, self.settings({param.key: value}))
                except ConfigError as err:
                    raise ConfigError(f"--param {param.key}={param.spec}: {err}") from None


def tune(
    task: str,
    space: Sequence[Param],
    *,
    metric: str,
    direction: str = "minimize",
    trials: int = 20,
    seed: int = 0,
    overrides: Mapping[str, Any] | None = None,
    out: str | Path | None = None,
    storage: str | None = None,
    study_name: str | None = None,
) -> dict[str, Any]:
    """Run ``trials`` trials of ``task`` with Optuna's TPE sampler, adding them to a (new or stored) study.

    Args:
        space: the settings searched (:func:`parse_param`, :func:`load_space`).
        metric: a key of the runs' ``metrics.json`` (dotted for a nested one), the objective.
        direction: ``minimize`` or ``maximize``.
        seed: seed of the sampler; a study that already holds ``n`` trials is sampled with ``seed + n``, so a
            resumed study does not repeat its first trials (give processes started together their own seeds).
        overrides: fixed settings of every trial (nested or dotted keys, as ``--set``).
        out: the tune folder (default ``runs/tune-<task>-<time>``); trial ``n`` runs in ``<out>/trial-<n>``.
        storage: an Optuna storage URL (default ``sqlite:///<out>/study.db``).
        study_name: default: the task's name.

    Returns:
        the summary written to ``tune.json``.

    Raises:
        ConfigError: a space entry or fixed override the task's config refuses (the message names it), a
            study stored with another task, metric, direction or fixed overrides, or a metric the runs do not
            report.
        OptunaMissingError: optuna is not installed.
    """
    optuna = _optuna()
    if direction not in ("minimize", "maximize"):
        raise ConfigError(f"--direction must be minimize or maximize, got {direction!r}")
    if trials < 0:
        raise ConfigError(f"--trials must be >= 0, got {trials}")
    if not space:
        raise ConfigError("nothing to search: give at least one --param KEY=SPEC or a --space file")
    root = Path(out) if out else Path("runs") / f"tune-{task}-{time.strftime('%Y%m%d-%H%M%S')}"
    fixed = dict(_flatten(nest(overrides or {})))
    sweep = _Sweep(task, list(space), fixed, metric, root, storage or f"sqlite:///{root.resolve()}/study.db")
    sweep.check()
    with _quiet(optuna):
        study = _open_study(optuna, sweep, study_name or task, direction, seed)
        with _HParams(root / "tb", space) as board:
            try:
                for _ in range(trials):
                    _trial(optuna, study, sweep, board)
                    _write_summary(study, sweep)
            except KeyboardInterrupt:  # the summaries still show the trials done, and the interrupted one as failed
                _write_summary(study, sweep)
                raise
        summary = _write_summary(study, sweep)
    if summary["best"] is None and trials:
        log.warning("tune %s: no trial finished (%s); the errors are in %s", task, summary["first_error"], root / "trials.csv")
    return summary


@contextlib.contextmanager
def _quiet(optuna):
    """Optuna's own INFO lines off (``tune`` logs one line a trial)."""
    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        yield
    finally:
        optuna.logging.set_verbosity(verbosity)


def _open_study(optuna, sweep: _Sweep, name: str, direction: str, seed: int):
    """The tune folder and the study in it (or in ``--storage``); a folder made here goes again if the study fails to open."""
    if sweep.root.exists() and not sweep.root.is_dir():
        raise ConfigError(f"--out {sweep.root}: exists and is not a folder")
    made = not sweep.root.exists()
    sweep.root.mkdir(parents=True, exist_ok=True)
    try:
        return _study(optuna, sweep, name, direction, seed)
    except BaseException:
        if made:
            shutil.rmtree(sweep.root, ignore_errors=True)
        raise


def _study(optuna, sweep: _Sweep, name: str, direction: str, seed: int):
    """The study ``name`` in the sweep's storage, created or loaded and checked against the sweep."""
    try:
        study = optuna.create_study(storage=sweep.storage, study_name=name, direction=direction, load_if_exists=True)
    except Exception as err:  # a bad URL, a missing driver, an unreachable server: one line naming the storage
        raise ConfigError(f"--storage {_masked(sweep.storage)}: {type(err).__name__}: {str(err).splitlines()[0]}") from None
    if study.direction.name.lower() != direction:
        raise ConfigError(f"study '{name}' in {_masked(sweep.storage)} is to {study.direction.name.lower()}, not {direction}")
    made = {"task": sweep.task, "metric": sweep.metric, "fixed": sweep.fixed}
    for key, value in made.items():
        stored = study.user_attrs.get(key)
        if stored is None:
            study.set_user_attr(key, value)
        elif stored != value:
            raise ConfigError(
                f"study '{name}' in {_masked(sweep.storage)} was made with {key} {stored!r}, not {value!r}; give another --study-name"
            )
    study.sampler = optuna.samplers.TPESampler(seed=seed + len(study.get_trials(deepcopy=False)))
    return study


def _masked(url: str) -> str:
    """``url`` without its password."""
    with contextlib.suppress(Exception):
        from sqlalchemy.engine import make_url  # optuna's dependency

        return make_url(url).render_as_string(hide_password=True)
    return url


def _trial(optuna, study, sweep: _Sweep, board: _HParams) -> None:
    """Ask for one trial, run it in ``trial-<n>``, tell its value (or that it failed)."""
    trial = study.ask({p.key: p.distribution() for p in sweep.space})
    folder = sweep.root / f"trial-{trial.number}"
    trial.set_user_attr("folder", str(folder.resolve()))
    try:
        value, error = _evaluate(sweep, trial.params, folder)
    except BaseException as err:  # Ctrl-C or a metric the runs do not report: the trial is not left running
        trial.set_user_attr("error", f"{type(err).__name__}: {err}")
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
        raise
    if error is not None:
        trial.set_user_attr("error", error)
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
        log.info("trial %d failed: %s", trial.number, error)
        return
    study.tell(trial, value)
    board.add(trial.number, trial.params, sweep.metric, value)
    best = study.best_trial
    log.info("trial %d: %s = %.6g (best %.6g, trial %d)", trial.number, sweep.metric, value, best.value, best.number)


def _evaluate(sweep: _Sweep, params: Mapping[str, Any], folder: Path) -> tuple[float | None, str | None]:
    """``(value, None)`` for a finished run, ``(None, why)`` for a failed one."""
    try:
        metrics = run_task(sweep.task, overrides=sweep.settings(params), out=folder, progress=False)
    except Exception as err:  # a diverging or refused setting is a result of the search, not an error of it
        return None, f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"
    status = metrics.get("status")
    if status is not None and status not in FINISHED:
        return None, f"run ended with status {status!r}"
    value = _metric(metrics, sweep.metric, folder)
    return (value, None) if math.isfinite(value) else (None, f"{sweep.metric} is {value}")


def _metric(metrics: Mapping[str, Any], name: str, folder: Path) -> float:
    """``metrics[name]`` (dotted: nested) as a float.

    Raises:
        ConfigError: the metric is missing or not a number; the message lists the numbers the run reports.
    """
    value: Any = metrics
    for part in name.split("."):
        value = value.get(part) if isinstance(value, Mapping) else None
    if isinstance(value, (bool, int, float)):
        return float(value)
    numbers = [k for k, v in _flatten(metrics) if isinstance(v, (bool, int, float))]
    found = "not in" if value is None else f"not a number ({type(value).__name__}) in"
    raise ConfigError(f"--metric {name}: {found} {folder / 'metrics.json'}; its numbers: {', '.join(numbers)}")


class _HParams:
    """TensorBoard's HParams view: one run ``trial-<n>`` a finished trial, its settings and its metric."""

    def __init__(self, log_dir: Path, space: Sequence[Param]):
        self.log_dir = log_dir
        self.domains = {p.key: [_hparam(c) for c in p.choices] for p in space if p.kind == "choice"}
        self.writer = None

    def __enter__(self) -> _HParams:
        return self

    def __exit__(self, *exc) -> None:
        if self.writer is not None:
            self.writer.close()

    def add(self, number: int, params: Mapping[str, Any], metric: str, value: float) -> None:
        if self.writer is None:
            from torch.utils.tensorboard import SummaryWriter  # lazy: tensorboard is a sink

            self.writer = SummaryWriter(log_dir=str(self.log_dir))
        hparams = {k: _hparam(v) for k, v in params.items()}
        domains = {k: d for k, d in self.domains.items() if all(type(x) is type(hparams[k]) for x in d)}
        self.writer.add_hparams(hparams, {metric: value}, hparam_domain_discrete=domains, run_name=f"trial-{number}")
        self.writer.flush()


def _hparam(value: Any) -> bool | int | float | str:
    return value if isinstance(value, (bool, int, float, str)) else _yaml_value(value)


def _write_summary(study, sweep: _Sweep) -> dict[str, Any]:
    """``trials.csv``, ``tune.json`` and (once a trial has finished) ``best.yaml`` in the tune folder."""
    trials = study.get_trials(deepcopy=False)
    _write_csv(sweep.root / "trials.csv", trials, [p.key for p in sweep.space])
    done = [t for t in trials if t.state.name == "COMPLETE"]
    best = study.best_trial if done else None
    errors = [t.user_attrs["error"] for t in trials if "error" in t.user_attrs]
    summary = {
        "task": sweep.task,
        "study": study.study_name,
        "storage": _masked(sweep.storage),
        "metric": sweep.metric,
        "direction": study.direction.name.lower(),
        "space": {p.key: p.spec for p in sweep.space},
        "fixed": nest(sweep.fixed),
        "trials": {state: sum(t.state.name == state for t in trials) for state in ("COMPLETE", "FAIL", "RUNNING")},
        "first_error": errors[0] if errors else None,
        "best": None if best is None else _best(best, sweep),
    }
    if best is not None:
        _write_best_yaml(sweep.root / "best.yaml", best, sweep, summary)
    (sweep.root / "tune.json").write_text(json.dumps(summary, indent=2))
    return summary


def _best(best, sweep: _Sweep) -> dict[str, Any]:
    overrides = [f"{k}={_yaml_value(v)}" for k, v in {**sweep.fixed, **best.params}.items()]
    command = ["pcaif", "run", sweep.task, *(part for o in overrides for part in ("--set", o))]
    return {
        "trial": best.number,
        "value": best.value,
        "params": best.params,
        "folder": best.user_attrs.get("folder"),
        "config": str(sweep.root / "best.yaml"),
        "set": overrides,
        "command": shlex.join(command),
    }


def _write_csv(path: Path, trials, keys: list[str]) -> None:
    keys = keys + sorted({k for t in trials for k in t.params} - set(keys))
    with path.open("w", newline="") as f:
        rows = csv.writer(f)
        rows.writerow(["trial", "state", "value", "duration_s", *keys, "folder", "error"])
        for t in trials:
            duration = t.duration.total_seconds() if t.duration is not None else ""
            row = [t.number, t.state.name, "" if t.value is None else t.value, duration]
            rows.writerow([*row, *(t.params.get(k, "") for k in keys), t.user_attrs.get("folder", ""), t.user_attrs.get("error", "")])


def _write_best_yaml(path: Path, best, sweep: _Sweep, summary: Mapping[str, Any]) -> None:
    """The best trial's config file: the task's own YAML (its ``presets`` kept) with the fixed and best settings
    merged in, so ``run_task(task, config=path)`` runs the best trial's config again."""
    source = get_task(sweep.task).config_file()
    layer = _merge(load_yaml(source) if source is not None else {}, sweep.settings(best.params))
    layer.pop("task", None)
    head = (
        f"# pcaif tune {sweep.task}: trial {best.number} of study '{summary['study']}', {sweep.metric} = {best.value:.6g} ({summary['direction']})\n"
        f"# the task's YAML with the sweep's --set and the trial's settings; run it with pcaif.runner.run_task('{sweep.task}', config=...)\n"
    )
    path.write_text(head + yaml.safe_dump({"task": sweep.task, **layer}, sort_keys=False))


def _merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` merged into ``base``, nested mappings key by key."""
    out = dict(base)
    for key, value in over.items():
        both = isinstance(value, Mapping) and isinstance(out.get(key), Mapping)
        out[key] = _merge(out[key], value) if both else value
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``pcaif tune``."""
    parser.add_argument("task", help="task name")
    kinds = "float:LOW:HIGH[:STEP], log:LOW:HIGH, int:LOW:HIGH[:STEP], logint:LOW:HIGH or choice:A,B,..."
    parser.add_argument("--param", action="append", default=[], metavar="KEY=SPEC", help=f"a setting to search: {kinds}")
    parser.add_argument("--space", metavar="FILE", help="YAML search space: keys to specs (or lists of choices)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="fixed setting of every trial")
    parser.add_argument("--metric", required=True, help="the objective: a key of the runs' metrics.json")
    parser.add_argument("--direction", choices=("minimize", "maximize"), default="minimize")
    parser.add_argument("--trials", type=int, default=20, help="trials this call adds to the study (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sampler (the task's own seed: --set seed=S)")
    parser.add_argument("--out", help="tune folder (default: runs/tune-<task>-<time>)")
    parser.add_argument("--storage", metavar="URL", help="Optuna storage, any RDB URL (default: sqlite:///<out>/study.db)")
    parser.add_argument("--study-name", help="study in the storage, loaded if it exists (default: the task's name)")


def command(args: argparse.Namespace, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``pcaif tune``: the sweep of ``args`` with the parsed ``--set`` ``overrides``; returns the summary."""
    space = {p.key: p for p in load_space(args.space)} if args.space else {}
    space.update((p.key, p) for p in map(parse_param, args.param))
    try:
        return tune(
            args.task, list(space.values()), metric=args.metric, direction=args.direction, trials=args.trials,
            seed=args.seed, overrides=overrides, out=args.out, storage=args.storage, study_name=args.study_name,
        )
    except OptunaMissingError as err:
        raise ConfigError(str(err)) from None
