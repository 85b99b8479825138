"""Forward-mode AD (``torch.func.jvp``) without the deprecation warning torch raises the first time.

The first jvp of a process makes torch import its forward-AD decompositions, which compile a few
functions with ``torch.jit.script``; from torch 2.13 on, each of those calls warns that ``torch.jit.script``
is deprecated (a ``DeprecationWarning`` in 2.13, a ``FutureWarning``, shown by default, in later
versions). The warning is about torch's own internals, and a user can do nothing about it.
:func:`load_jvp_decompositions` makes that first call once, with exactly that warning ignored; every
later jvp (pcaif's units and IE links, or the user's own) finds the decompositions loaded and warns
about nothing. Other warnings, and this one raised by any other call, are left as they are.
"""

from __future__ import annotations

import warnings

import torch

__all__ = ["JIT_SCRIPT_DEPRECATED", "load_jvp_decompositions"]

#: the message torch's ``torch.jit.script`` and ``torch.jit.script_method`` warn with (a regex for ``warnings``)
JIT_SCRIPT_DEPRECATED = r"`torch\.jit\.script(_method)?` is deprecated"


def load_jvp_decompositions() -> None:
    """Run one tiny ``torch.func.jvp`` with torch's ``torch.jit.script`` deprecation warning ignored."""
    with warnings.catch_warnings():
        for category in (DeprecationWarning, FutureWarning):
            warnings.filterwarnings("ignore", message=JIT_SCRIPT_DEPRECATED, category=category)
        x = torch.zeros(1)
        torch.func.jvp(torch.sin, (x,), (x,))
