"""A pure update function traced to one graph of tensor ops and compiled to C++ by inductor."""

from __future__ import annotations

import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import nn
from torch.fx.experimental.proxy_tensor import make_fx

from ..progress import phase
from .unit import flatten_beliefs, unflatten_beliefs
from .update import Update, finite_flags, flat_arguments

__all__ = ["CompiledUpdate", "MAX_GRAPHS"]

#: graphs traced for one update before a warning that something changes every step (a shape, a dtype, ``dt``)
MAX_GRAPHS = 8

#: inductor options: a C++ wrapper (no Python between kernels), one allocation for all temporaries
#: (``memory_planning``), and no size asserts in the graph (:class:`CompiledUpdate` checks the shapes and
#: strides before the call). ``aot_inductor.allow_stack_allocation`` would be faster still (20 µs less at
#: batch 1) but returns outputs that the next call overwrites.
INDUCTOR_OPTIONS = {"cpp_wrapper": True, "memory_planning": True, "size_asserts": False}


#: the recursion limit while inductor compiles: its memory planning recurses about once per buffer of the graph
#: (in Python frames, which take no C stack), which for an IE pair unrolled over 16 substeps goes past Python's
#: default 1000 (tested with this limit); a graph deeper still is compiled again without memory planning
COMPILE_RECURSION_LIMIT = 100_000


def _inductor(gm: torch.fx.GraphModule, examples: list[torch.Tensor], options: dict) -> Callable:
    """``gm`` compiled by inductor with ``options``, under :data:`COMPILE_RECURSION_LIMIT`; if its memory
    planning still recurses too deep, compiled again without it."""
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, COMPILE_RECURSION_LIMIT))
    try:
        return torch._inductor.compile(gm, examples, options=options)
    except Exception as err:  # inductor wraps the RecursionError in its own error
        if not options.get("memory_planning") or "RecursionError" not in f"{type(err).__name__}: {err}":
            raise
        return torch._inductor.compile(gm, examples, options={**options, "memory_planning": False})
    finally:
        sys.setrecursionlimit(limit)


class _Bound(nn.Module):
    """``fn`` as the forward of a module that holds ``module``, so that ``functional_call`` swaps the
    parameters and buffers ``fn`` reads."""

    def __init__(self, fn: Callable, module: nn.Module):
        super().__init__()
        self.fn = fn
        self.module = module

    def forward(self, *args):
        return self.fn(*args)


@dataclass
class _Graph:
    """One traced and compiled update, for one structure and one set of shapes."""

    fn: Callable  #: the compiled function of flat tensors
    call_index: list[int]  #: which per-call tensors (beliefs, inputs, action) the graph reads
    state: list[tuple[dict, str]]  #: the parameters and buffers it reads, as ``(module._parameters, name)``
    state_layout: list[tuple]  #: their shapes and strides when traced
    state_seen: list[torch.Tensor]  #: the tensors of the last call (the same objects: the same layout)
    terms: list[str]  #: the energy terms, in output order
    has_action: bool  #: whether the update returns an action


class CompiledUpdate:
    """A pure update ``fn(beliefs, inputs, action, static) -> Update`` as one compiled function of flat tensors.

    ``fn`` is the function both paths run (:class:`~pcaif.core.update.UpdateFunction`); ``module`` holds
    every parameter and buffer it reads (the agent). The first call with a given structure traces ``fn``
    (every substep unrolled, its autograd call included) with ``make_fx`` into one graph of tensor
    operations, forward and gradient together, whose inputs are the beliefs, the inputs, the action and
    the parameters and buffers of ``module`` it reads (swapped in by ``torch.func.functional_call``);
    inductor compiles that graph to C++ (:data:`INDUCTOR_OPTIONS`). The trace runs on the real tensors
    (``tracing_mode="real"``), so that a tensor ``fn`` reads without its being a parameter or buffer (one
    captured by a lambda likelihood) becomes a constant of the graph, fixed at its value when traced. Later calls flatten their arguments,
    look the graph up by their structure, shapes, dtypes, devices and ``static``, and call it: no Python
    runs between the kernels and no guards are evaluated, so a call costs tens of microseconds at batch 1.

    What a trace fixes, like ``jax.jit``: the structure and the Python numbers ``fn`` reads (gains,
    speeds, the attractors' settings). ``static`` (hashable: the agent passes its
    :class:`~pcaif.core.update.StepSizes`) is given to ``fn`` and is part of the lookup, so a new value
    traces again, as does a new shape (a batch size, a path), dtype or device. Tensors stay live: new
    beliefs, inputs, parameters (an optimiser's step, ``load_state_dict``) and buffers are read at every
    call. After any other change of a Python setting, build a new ``CompiledUpdate``.

    A trace that takes :data:`~pcaif.progress.PROGRESS_DELAY_S` or longer logs a status line
    (:func:`pcaif.progress.phase`: ``compiling the update… done in 12.3 s``), unless progress is off.

    No Python reads a value inside the graph: whether the arguments and the new beliefs and action are
    finite (:func:`~pcaif.core.update.finite_flags`) is one more output of it (:meth:`checked`).

    When the trace or the compilation fails (Python that reads a tensor's value, the implicit integrator's
    batched Hessian products, an inductor error), the call runs ``fn`` eagerly instead: if that raises too,
    the call itself was bad and its error is raised; otherwise one warning names the reason
    (:attr:`eager_reason`) and every later call runs eagerly, with the same results.

    Args:
        fn: ``fn(beliefs, inputs, action, static) -> Update``, pure: it changes none of its arguments.
        module: the module whose parameters and buffers ``fn`` reads.
        options: inductor options, over :data:`INDUCTOR_OPTIONS`.
        inductor: ``False`` runs the traced graph op by op, uncompiled (debugging, tests of the trace).
    """

    def __init__(self, fn: Callable, module: nn.Module, options: dict | None = None, inductor: bool = True):
        self.bound = _Bound(fn, module)  # not a submodule of ``module``: the agent holds this object, not the reverse
        self.options = {**INDUCTOR_OPTIONS, **(options or {})}
        self.inductor = inductor
        self.graphs: dict[tuple, _Graph] = {}
        self._warned = False
        #: why the update runs eagerly (the error its trace or compilation raised), or ``None`` while it compiles
        self.eager_reason: str | None = None

    def __call__(self, beliefs, inputs, action, static) -> Update:
        """``fn(beliefs, inputs, action, static)``."""
        return self.checked(beliefs, inputs, action, static)[0]

    def checked(self, beliefs, inputs, action, static) -> tuple[Update, bool, bool]:
        """``(update, given_finite, new_finite)``: ``fn(beliefs, inputs, action, static)``, and the two
        :func:`~pcaif.core.update.finite_flags` (computed in the graph, one read)."""
        flat, structure = flat_arguments(beliefs, inputs, action)
        input_keys = tuple([(unit, tuple(values)) for unit, values in inputs.items()])
        flat = [t.contiguous() for t in flat]  # the graph was compiled for contiguous inputs
        key = (structure, input_keys, action is not None, tuple([(t.shape, t.dtype, t.get_device()) for t in flat]), static)
        graph = self.graphs.get(key)
        if graph is not None:
            state = [d[n] for d, n in graph.state]
            if any([a is not b for a, b in zip(state, graph.state_seen, strict=True)]):  # a parameter or buffer replaced
                if [(t.shape, t.stride()) for t in state] != graph.state_layout:
                    graph = None  # by one of another shape: trace again
                else:
                    graph.state_seen = state
        if graph is None:
            if self.eager_reason is not None:
                return self._eager(beliefs, inputs, action, static)
            what = "compiling the update" if self.inductor else "tracing the update"
            try:
                with phase(what if not self.graphs else f"{what} (graph {len(self.graphs) + 1})"):
                    graph = self._trace(action, structure, input_keys, flat, static)
            except Exception as err:  # noqa: BLE001 - any failure to trace or compile: the eager path decides
                return self._fall_back(err, beliefs, inputs, action, static)
            self.graphs[key] = graph
            state = [d[n] for d, n in graph.state]
        out = graph.fn(*[flat[i] for i in graph.call_index], *state)
        it = iter(out)
        new_beliefs = unflatten_beliefs(it, structure)
        new_action = next(it) if graph.has_action else None
        free_energy, flags = next(it), next(it)
        terms = dict(zip(graph.terms, it, strict=True))
        given_finite, new_finite = flags.tolist()
        return Update(new_beliefs, new_action, free_energy, terms), given_finite, new_finite

    def _eager(self, beliefs, inputs, action, static) -> tuple[Update, bool, bool]:
        """The eager update and its :func:`~pcaif.core.update.finite_flags` (what a graph returns)."""
        update = self.bound.fn(beliefs, inputs, action, static)
        new = flat_arguments(update.beliefs, {}, update.action)[0]
        given_finite, new_finite = finite_flags(flat_arguments(beliefs, inputs, action)[0], new).tolist()
        return update, given_finite, new_finite

    def _fall_back(self, err: Exception, beliefs, inputs, action, static) -> tuple[Update, bool, bool]:
        """After the trace or the compilation raised ``err``: the eager update. If that raises too, the call
        was bad (a missing input, a wrong shape) and its error is raised, compiling stays on; if it runs, the
        update cannot be compiled, and it runs eagerly from now on, after one warning naming ``err``."""
        out = self._eager(beliefs, inputs, action, static)
        reason = f"{type(err).__name__}: {str(err).strip().splitlines()[0] if str(err).strip() else 'no message'}"
        self.eager_reason = reason
        warnings.warn(
            f"compile_update: the update cannot be {'compiled' if self.inductor else 'traced'} ({reason}); "
            "it runs eagerly from now on (same results, eager speed)",
            stacklevel=4,
        )
        return out

    def _trace(self, action, structure, input_keys, flat, static) -> _Graph:
        if len(self.graphs) >= MAX_GRAPHS and not self._warned:
            self._warned = True
            warnings.warn(
                f"compiled update: {len(self.graphs) + 1} graphs traced for this update; something changes at "
                "every call (a shape, dtype, device, dt or substeps), and each change costs a compilation",
                stacklevel=4,
            )
        bound = self.bound
        named = dict(bound.named_parameters())
        named.update(bound.named_buffers())
        names = list(named)
        n_call, terms, has_action = len(flat), [], []

        def update(*tensors):
            call, state = tensors[:n_call], dict(zip(names, tensors[n_call:], strict=True))
            it = iter(call)
            bel = unflatten_beliefs(it, structure)
            inp = {unit: {k: next(it) for k in keys} for unit, keys in input_keys}
            act = next(it) if action is not None else None
            out = torch.func.functional_call(bound, state, (bel, inp, act, static))
            terms[:] = list(out.terms)
            has_action[:] = [out.action is not None]
            outs = flatten_beliefs(out.beliefs)[0] + ([] if out.action is None else [out.action])
            return (*outs, out.free_energy, finite_flags(call, outs), *out.terms.values())

        # ``fn`` records its own gradient (``torch.autograd.grad``) while it is traced, also when called
        # under ``torch.inference_mode()`` (the examples are cloned out of it); the graph runs without autograd
        with torch.inference_mode(False), torch.no_grad():
            examples = [t.detach() if not t.is_inference() else t.clone() for t in [*flat, *named.values()]]
            gm = make_fx(update, tracing_mode="real")(*examples)
        # keep only the inputs the graph reads: most buffers (stored beliefs, sensor histories) are not
        placeholders = [node for node in gm.graph.nodes if node.op == "placeholder"]
        used = [i for i, node in enumerate(placeholders) if node.users]
        for node in placeholders:
            if not node.users:
                gm.graph.erase_node(node)
        for node in gm.graph.nodes:  # a real trace's values each come from their own fake mode: inductor makes its own
            node.meta.pop("val", None)
            node.meta.pop("tensor_meta", None)
        gm.recompile()
        call_index = [i for i in used if i < n_call]
        modules = dict(bound.named_modules())
        state = []
        for i in used[len(call_index) :]:
            owner, _, attr = names[i - n_call].rpartition(".")
            module = modules[owner]
            state.append((module._parameters if attr in module._parameters else module._buffers, attr))
        if self.inductor:
            fn = _inductor(gm, [examples[i] for i in used], self.options)
        else:
            fn = torch.no_grad()(gm)  # op by op: no autograd history through learnable parameters
        return _Graph(
            fn=fn,
            call_index=call_index,
            state=state,
            state_layout=[(d[n].shape, d[n].stride()) for d, n in state],
            state_seen=[d[n] for d, n in state],
            terms=terms,
            has_action=has_action[0],
        )
