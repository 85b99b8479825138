"""The agent's update traced to one graph of tensor ops and compiled to C++ by inductor."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import nn
from torch.fx.experimental.proxy_tensor import make_fx

from .unit import flatten_beliefs, unflatten_beliefs

__all__ = ["CompiledUpdate", "MAX_GRAPHS"]

#: graphs kept per agent before a warning that something changes every step (a shape, a dtype, ``dt``)
MAX_GRAPHS = 8

#: inductor options: a C++ wrapper (no Python between kernels), one allocation for all temporaries
#: (``memory_planning``), and no size asserts in the graph (:class:`CompiledUpdate` checks the shapes and
#: strides before the call). ``aot_inductor.allow_stack_allocation`` would be faster still (20 µs less at
#: batch 1) but returns outputs that the next call overwrites.
INDUCTOR_OPTIONS = {"cpp_wrapper": True, "memory_planning": True, "size_asserts": False}


def _all_finite(tensors) -> torch.Tensor:
    return torch.stack([torch.isfinite(t).all() for t in tensors]).all()


class _Steps(nn.Module):
    """The agent's pure update as a module call, so that ``functional_call`` can swap its state."""

    def __init__(self, agent: nn.Module):
        super().__init__()
        self.agent = agent

    def forward(self, beliefs, inputs, action):
        return self.agent._functional_steps(beliefs, inputs, action)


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
    """:meth:`Agent.update <pcaif.core.agent.Agent.update>` as one compiled function of flat tensors.

    The first call with a given structure traces the agent's ``torch.func`` update (every substep
    unrolled) with ``make_fx`` into one graph of tensor operations, forward and gradient together, whose
    inputs are the beliefs, the inputs, the action and the parameters and buffers it reads; inductor
    compiles that graph to C++ (:data:`INDUCTOR_OPTIONS`). Later calls flatten their arguments, look the
    graph up by their structure, shapes, dtypes and devices, and call it: no Python runs between the
    kernels and no guards are evaluated, so a call costs tens of microseconds at batch 1.

    What a trace fixes, like ``jax.jit``: the agent's structure and the Python numbers its energy reads
    (gains, speeds, the attractors' settings). Tensors stay live: new beliefs, inputs, parameters (an
    optimiser's step, ``load_state_dict``) and buffers are read at every call. A change of ``dt``,
    ``dt_action``, ``substeps``, of a shape (a new batch size, a new path), dtype or device traces again;
    after any other change of a Python setting, call ``agent.compile_update()`` again.

    No Python reads a value inside the graph: whether the inputs and the new beliefs are finite is one
    more output of it (:meth:`checked`), from which :meth:`Agent.step` raises the eager path's errors.
    """

    def __init__(self, agent: nn.Module, options: dict | None = None, inductor: bool = True):
        self.agent = agent  # a plain attribute: the agent holds this object, not the other way round
        self.options = {**INDUCTOR_OPTIONS, **(options or {})}
        self.inductor = inductor
        self.graphs: dict[tuple, _Graph] = {}
        self._warned = False
        from .agent import Update  # the agent module imports this one

        self._update_type = Update

    def __call__(self, beliefs, inputs, action):
        """The :class:`~pcaif.core.agent.Update` of ``(beliefs, inputs, action)``."""
        return self.checked(beliefs, inputs, action)[0]

    def checked(self, beliefs, inputs, action) -> tuple:
        """``(update, inputs_finite, finite)``: the update, whether every belief, input and the action were
        finite, and whether the new beliefs and action are (computed in the graph, one read)."""
        flat, structure = flatten_beliefs(beliefs)
        input_keys = tuple([(unit, tuple(values)) for unit, values in inputs.items()])
        for values in inputs.values():
            flat.extend(values.values())
        if action is not None:
            flat.append(action)
        flat = [t.contiguous() for t in flat]  # the graph was compiled for contiguous inputs
        agent = self.agent
        key = (
            structure,
            input_keys,
            action is not None,
            tuple([(t.shape, t.dtype, t.get_device()) for t in flat]),
            agent.substeps,
            agent.dt,
            agent.dt_action,
        )
        graph = self.graphs.get(key)
        if graph is not None:
            state = [d[n] for d, n in graph.state]
            if any([a is not b for a, b in zip(state, graph.state_seen, strict=True)]):  # a parameter or buffer replaced
                if [(t.shape, t.stride()) for t in state] != graph.state_layout:
                    graph = None  # by one of another shape: trace again
                else:
                    graph.state_seen = state
        if graph is None:
            graph = self._trace(inputs, action, structure, input_keys, flat)
            self.graphs[key] = graph
            state = [d[n] for d, n in graph.state]
        out = graph.fn(*[flat[i] for i in graph.call_index], *state)
        it = iter(out)
        new_beliefs = unflatten_beliefs(it, structure)
        new_action = next(it) if graph.has_action else None
        free_energy, flags = next(it), next(it)
        terms = dict(zip(graph.terms, it, strict=True))
        inputs_finite, finite = flags.tolist()
        return self._update_type(new_beliefs, new_action, free_energy, terms), inputs_finite, finite

    def _trace(self, inputs, action, structure, input_keys, flat) -> _Graph:
        if len(self.graphs) >= MAX_GRAPHS and not self._warned:
            self._warned = True
            warnings.warn(
                f"compiled update: {len(self.graphs) + 1} graphs traced for this agent; something changes at "
                "every call (a shape, dtype, device, dt or substeps), and each change costs a compilation",
                stacklevel=4,
            )
        steps = _Steps(self.agent)
        named = dict(steps.named_parameters())
        named.update(steps.named_buffers())
        names = list(named)
        n_call, terms, has_action = len(flat), [], []

        def update(*tensors):
            call, state = tensors[:n_call], dict(zip(names, tensors[n_call:], strict=True))
            it = iter(call)
            bel = unflatten_beliefs(it, structure)
            inp = {unit: {k: next(it) for k in keys} for unit, keys in input_keys}
            act = next(it) if action is not None else None
            out = torch.func.functional_call(steps, state, (bel, inp, act))
            terms[:] = list(out.terms)
            has_action[:] = [out.action is not None]
            outs = flatten_beliefs(out.beliefs)[0] + ([] if out.action is None else [out.action])
            flags = torch.stack([_all_finite(call), _all_finite(outs)])
            return (*outs, out.free_energy, flags, *out.terms.values())

        examples = [t.detach() for t in flat] + [t.detach() for t in named.values()]
        with torch.no_grad():
            gm = make_fx(update, tracing_mode="fake")(*examples)
        # keep only the inputs the graph reads: most buffers (stored beliefs, sensor histories) are not
        placeholders = [node for node in gm.graph.nodes if node.op == "placeholder"]
        used = [i for i, node in enumerate(placeholders) if node.users]
        for node in placeholders:
            if not node.users:
                gm.graph.erase_node(node)
        gm.recompile()
        call_index = [i for i in used if i < n_call]
        modules = dict(steps.named_modules())
        state = []
        for i in used[len(call_index) :]:
            owner, _, attr = names[i - n_call].rpartition(".")
            module = modules[owner]
            state.append((module._parameters if attr in module._parameters else module._buffers, attr))
        if self.inductor:
            fn = torch._inductor.compile(gm, [examples[i] for i in used], options=self.options)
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
