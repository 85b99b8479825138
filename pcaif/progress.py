"""Progress of long runs, by time: a loop shows a tqdm bar, a phase without steps a status line, each only once
it has run :data:`PROGRESS_DELAY_S`, so that a short run stays quiet whatever its number of steps.

A ``show`` setting has three values: ``None`` (the default) shows progress after the delay, ``True`` from the
start, ``False`` never. :func:`showing` sets it for everything run inside it (the runner sets the run's
``progress`` around building and running a task, :func:`~pcaif.rollout` around its loop), so that parts far
from the caller (a planner called while an agent is built, the compilation of an update during its first step)
follow it without an argument. Bars go to stderr through tqdm; status lines are logged at INFO on the
``pcaif.progress`` logger (the ``pcaif`` command prints them), never printed.

>>> with showing(False):
...     with phase("a long phase"):
...         pass  # nothing is logged, however long it takes
"""

from __future__ import annotations

import contextlib
import contextvars
import logging
import threading
import time
from collections.abc import Iterable, Iterator

__all__ = ["PROGRESS_DELAY_S", "bar", "phase", "setting", "showing"]

log = logging.getLogger(__name__)
#: seconds a loop or phase runs before its bar or status line appears (with ``show`` ``None``)
PROGRESS_DELAY_S = 2.0

# the ``show`` of the code running inside :func:`showing` (a context variable: each thread and task has its own)
_SHOW: contextvars.ContextVar[bool | None] = contextvars.ContextVar("pcaif_progress_show", default=None)


@contextlib.contextmanager
def showing(show: bool | None) -> Iterator[None]:
    """Within: bars and status lines follow ``show`` unless given their own; ``None`` keeps the setting outside."""
    if show is None:
        yield
        return
    token = _SHOW.set(bool(show))
    try:
        yield
    finally:
        _SHOW.reset(token)


def setting(show: bool | None = None) -> bool | None:
    """``show`` if given, else the setting of the enclosing :func:`showing` (``None`` outside any)."""
    return _SHOW.get() if show is None else show


def bar(
    iterable: Iterable | None = None,
    *,
    desc: str,
    total: int | None = None,
    unit: str = "step",
    show: bool | None = None,
    file=None,
):
    """A tqdm bar over ``iterable`` (or one to ``update`` by hand, of ``total``), shown after the delay, on stderr
    (or ``file``), removed when done; disabled with ``show`` (or the enclosing setting) ``False``."""
    from tqdm.auto import tqdm

    show = setting(show)
    return tqdm(
        iterable,
        desc=desc,
        total=total,
        unit=unit,
        leave=False,
        delay=0.0 if show else PROGRESS_DELAY_S,
        disable=show is False,
        file=file,
    )


@contextlib.contextmanager
def phase(what: str, *, show: bool | None = None) -> Iterator[None]:
    """A status line for a phase without steps: ``what…`` at INFO on ``pcaif.progress`` once the phase has run
    the delay (at once with ``show`` ``True``), and ``what… done in 12.3 s`` (``stopped after``, if it raised) at its
    end if the first was logged. Nothing with ``show`` ``False``."""
    show = setting(show)
    if show is False:
        yield
        return
    started, said = time.perf_counter(), []

    def say() -> None:
        said.append(True)
        log.info("%s…", what)

    timer = threading.Timer(PROGRESS_DELAY_S, say)
    timer.daemon = True
    if show:
        say()
    else:
        timer.start()
    ended = "stopped after"
    try:
        yield
        ended = "done in"
    finally:
        timer.cancel()
        if timer.is_alive():
            timer.join()  # a line being logged is finished before the last one
        if said:
            log.info("%s… %s %.1f s", what, ended, time.perf_counter() - started)
