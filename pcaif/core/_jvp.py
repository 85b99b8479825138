"""Forward-mode AD (``torch.func.jvp``) without the deprecation warning torch raises the first time.

The first jvp of a process makes torch import its forward-AD decompositions, which compile a few
functions with ``torch.jit.script``; from torch 2.13 on, each of those calls warns that ``torch.jit.script``
is deprecated (a ``DeprecationWarning`` in 2.13, a ``FutureWarning``, shown by default, in later
versions). The warning is about torch's own internals, and a user can do nothing about it.
:func:`load_jvp_decompositions` makes that first call once, with exactly that warning ignored; every
later jvp (pcaif's units and IE links, or the user's own) finds the decompositions loaded and warns
about nothing. Other warnings, and this one raised by any other call, are left as they are.

:func:`jvp` is ``torch.func.jvp`` for pcaif's own directional derivatives, unless the function gives its
derivative in closed form.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import torch

__all__ = ["JIT_SCRIPT_DEPRECATED", "has_closed_form", "jvp", "load_jvp_decompositions"]

#: the message torch's ``torch.jit.script`` and ``torch.jit.script_method`` warn with (a regex for ``warnings``)
JIT_SCRIPT_DEPRECATED = r"`torch\.jit\.script(_method)?` is deprecated"


def load_jvp_decompositions() -> None:
    """Run one tiny ``torch.func.jvp`` with torch's ``torch.jit.script`` deprecation warning ignored."""
    with warnings.catch_warnings():
        for category in (DeprecationWarning, FutureWarning):
            warnings.filterwarnings("ignore", message=JIT_SCRIPT_DEPRECATED, category=category)
        x = torch.zeros(1)
        torch.func.jvp(torch.sin, (x,), (x,))


def jvp(fn: Callable, primals: tuple, tangents: tuple) -> tuple:
    """``(fn(*primals), ∂fn · tangents)``: ``fn.jvp(primals, tangents)`` where ``fn``'s own class defines one (a
    model's derivative in closed form, e.g. :meth:`~pcaif.hierarchy.PlanarIE.jvp`), else ``torch.func.jvp``.

    ``torch.func.jvp`` works for any differentiable function, but in eager mode each product of a tangent
    with a constant (a link length, a gain, a Python number) runs through torch's Python decompositions of
    zero tangents (``torch._refs``), a few times the cost of the function itself; a closed form avoids them.
    A closed form is not inherited: a subclass may change what ``forward`` computes (``forward`` itself or a
    method it calls), so its instances get ``torch.func.jvp`` unless the subclass declares the closed form
    again (``jvp = Parent.jvp``, after checking that it still holds).
    """
    if has_closed_form(fn):
        return fn.jvp(primals, tangents)
    return torch.func.jvp(fn, primals, tangents)


def has_closed_form(fn: Callable, method: str = "jvp") -> bool:
    """Whether ``fn``'s own class declares the closed-form derivative ``method`` (see :func:`jvp`: it is not inherited)."""
    return callable(type(fn).__dict__.get(method))
