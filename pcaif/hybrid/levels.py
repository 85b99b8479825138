r"""Hybrid levels: categorical causes on any part of any unit, their reduced evidences in one batched computation.

A *hybrid level* is a hybrid unit (``fig:hybrid``) in the domain of one part of a unit of a hierarchy: some
entries of an intrinsic unit (the angles of the finger joints, for an "open"/"closed" posture), or of an
extrinsic unit (the position of the hand link of every entity, for "stay"/"hand at the ball"), per entity or
across entities. Each level ``i`` has its own intentions ``i⁽ⁱ⁾_m(x) = W⁽ⁱ⁾_m x + b⁽ⁱ⁾_m`` over its ``n_i``
entries, its categorical cause ``v⁽ⁱ⁾ ~ Cat(H⁽ⁱ⁾)`` over its ``M_i`` intentions, its window ``T_i`` and its
precisions. Within its entries the unit's dynamics are the level's full prior (``eq:traj_prior``)

.. math:: η'⁽ⁱ⁾ = Σ_m v⁽ⁱ⁾_m f⁽ⁱ⁾_m(x),\qquad f⁽ⁱ⁾_m(x) = i⁽ⁱ⁾_m(x) − x \quad(\text{eq:red\_dyn}),

given to the unit as :meth:`HybridLevels.dynamics`, and every step the reduced log-evidences
``L⁽ⁱ⁾_m`` (``eq:log_ev``) of *all* levels are one call of :func:`~pcaif.hybrid.reduced_log_evidence` on
tensors with a leading level axis ``(B, Lv, M, n)``, whatever unit each level belongs to: the levels are
padded to the largest ``M`` and ``n`` (padded entries have ``μ' = η' = f = 0`` and unit precisions, so
they add exactly 0; padded intentions get ``L = 0`` and ``ln H = −∞``, so ``v = 0`` there).

**Moving targets** (``HybridLevel(feed_forward=True)``, the default). Entry ``i`` of an intention relaxes toward a
target that moves when the entries it reads move, ``i_m(x)_i − x_i = k_i (ρ_i(x) − x_i)``; in generalised coordinates
the flow that tracks it without lag is ``x'_i = ρ'_i + k_i (ρ_i − x_i)``, so the reduced priors are

.. math:: f⁽ⁱ⁾_m(x, x') = W⁽ⁱ⁾_m x + b⁽ⁱ⁾_m − x + V⁽ⁱ⁾_m x', \qquad V_{ij} = W_{ij} / (1 − W_{ii})\ (j ≠ i)

(:func:`velocity_weights`): the self's hand toward the ball's moves with the ball's believed velocity as well. The
targets' ``x'`` is read as given, as their ``x`` is: the unit's prior sends it no gradient, and ``eq:log_ev`` is the
exact evidence of the other entries' ``x'`` given the targets' believed motion (a kept target's own reduced priors
are the same in every model, so it adds nothing). A first-order tracker of a target moving at ``u`` lags by
``u / k``; fed forward, by the part of ``u`` its believed motion misses. The unit passes ``[x, x']`` to such dynamics
(``Unit``'s ``dynamics.window = 2``), so they must be the unit's whole dynamics.

Other dynamics may act on a level's entries too (``SumDynamics([levels.dynamics(unit), attractor])``):
the evidence is computed against the unit's whole dynamics ``f_u(x)``, the reduced model ``m`` of level
``i`` replacing its mixture ``Σ_m v_m f_m`` by ``f_m`` and keeping the rest, ``f_u − η'⁽ⁱ⁾ + f⁽ⁱ⁾_m``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import torch
from torch import nn

from ..core.buffers import ResizableBuffers
from ..core.errors import DivergenceError
from ..core.intention import Intentions
from ..core.unit import Beliefs, Unit
from ..discrete.model import NORMALISATION_ATOL
from .reduction import reduced_log_evidence

__all__ = ["HybridLevel", "HybridLevels", "LevelDynamics", "level_entries", "velocity_weights"]


@dataclasses.dataclass
class HybridLevel:
    """One hybrid level: a categorical cause over intentions acting on some entries of one unit.

    Attributes:
        name: the level's name (its cause; how an interface links it to a discrete modality).
        unit: the name of the unit whose entries it covers.
        intentions: ``M`` intentions over the level's ``n`` entries, in the order of :func:`level_entries`
            (``W (M, n, n)``, ``b (M, n)``; copied, not learned).
        window: ``T``, the continuous steps between two comparisons ``v ← σ(ln H + l)`` (``eq:disc_v``).
        posterior_precision: ``P_x``, the Laplace precision of the posterior over the level's ``x'``,
            broadcastable to ``(n,)`` (as :class:`~pcaif.hybrid.HybridUnit`'s).
        entries: which entries of the unit's state ``S``: an index such as ``(slice(None), 3)`` (link 3
            of every entity of an intrinsic unit ``(E, L)``) or ``(0, 3, slice(0, 2))`` (the position of
            link 3 of entity 0 of an extrinsic unit ``(E, L, 4)``), or a 1-D tensor of flat indices;
            ``None`` is the whole state.
        prior: the initial ``H`` ``(M,)``; ``None`` is uniform.
        reduced_precisions: ``Π_{x,m}`` broadcastable to ``(M, n)``; ``None`` is the unit's ``Π_x``.
        max_speed: ``s``: each reduced prior is capped, ``f_m ← f_m / max(1, ‖f_m‖ / s)`` (the norm over the
            level's entries), so that a far target pulls as hard as one at ``‖f_m‖ = s`` and a high gain stays
            safe from afar (as :class:`~pcaif.hierarchy.ExtrinsicAttractor`'s ``max_speed``); ``None``: linear.
        targets: positions (in the level's entry order) that the intentions of the *other* entries read as given:
            the unit's prior sends no gradient from those entries' reduced priors to the targets' beliefs (as
            :class:`~pcaif.hierarchy.ExtrinsicAttractor`'s ``detach_target``: the agent does not explain a hand
            lagging behind a ball by believing the ball nearer the hand). The values, and the evidence, are unchanged.
        feed_forward: each reduced prior also moves with its target, ``f_m = i_m(x) − x + V_m x'`` (see
            :func:`velocity_weights`): an intention toward a moving target tracks it without lag. ``False``: the
            plain ``i_m(x) − x``. Intentions whose targets are fixed (postures, "stay") are the same either way.
    """

    name: str
    unit: str
    intentions: Intentions
    window: int
    posterior_precision: float | torch.Tensor
    entries: Any = None
    prior: torch.Tensor | None = None
    reduced_precisions: float | torch.Tensor | None = None
    max_speed: float | None = None
    targets: Sequence[int] = ()
    feed_forward: bool = True


def level_entries(state_shape: Sequence[int], entries: Any) -> torch.Tensor:
    """The flat indices ``(n,)`` into a state of ``state_shape`` that ``entries`` selects (see :class:`HybridLevel`)."""
    size = math.prod(state_shape)
    if isinstance(entries, torch.Tensor) and not entries.is_floating_point() and entries.dim() == 1:
        flat = entries.long()
        if flat.numel() and (flat.min() < 0 or flat.max() >= size):
            raise ValueError(f"entries {flat.tolist()} out of range for a state of {size} entries")
    else:
        ids = torch.arange(size).reshape(tuple(state_shape))
        flat = ids if entries is None else ids[entries]
        flat = flat.reshape(-1)
    if flat.numel() == 0 or flat.unique().numel() != flat.numel():
        raise ValueError(f"entries must select at least one entry, each once; got {flat.tolist()}")
    return flat


def velocity_weights(weights: torch.Tensor) -> torch.Tensor:
    r"""``V (…, n, n)``: how each entry's intention moves with the motion of the entries it reads, from ``W (…, n, n)``.

    Entry ``i`` of a linear intention ``i(x) = W x + b`` relaxes toward a target at the rate ``k_i = 1 − W_ii``:
    ``i(x)_i − x_i = k_i (ρ_i(x) − x_i)`` with ``ρ_i(x) = (Σ_{j≠i} W_ij x_j + b_i) / k_i``, a point that moves when the
    entries it reads move. In generalised coordinates the flow that tracks a moving target without lag is
    ``x'_i = ρ'_i + k_i (ρ_i − x_i)``, and ``ρ'_i = Σ_{j≠i} (W_ij / k_i) x'_j``: so ``V_ij = W_ij / k_i`` off the
    diagonal, 0 on it and on the rows that do not move (``k_i = 0``: "stay", kept entries). A fixed target (a
    posture: ``W`` diagonal) has ``V = 0``.

    Raises:
        ValueError: a row with ``W_ii = 1`` that reads other entries (a drift, not an attractor: no target to track).
    """
    diagonal = weights.diagonal(dim1=-2, dim2=-1)  # (…, n)
    off = weights - torch.diag_embed(diagonal)
    rate = 1.0 - diagonal
    still = rate == 0
    if (still & (off != 0).any(-1)).any():
        raise ValueError("velocity_weights: a row with W_ii = 1 reads other entries, so it has no target to move with")
    return torch.where(still.unsqueeze(-1), torch.zeros_like(off), off / torch.where(still, 1.0, rate).unsqueeze(-1))


class HybridLevels(ResizableBuffers):
    r"""The hybrid levels of a hierarchy, stacked along a level axis (see the module docstring).

    State (buffers, in ``state_dict``): ``probs`` ``v`` ``(B, Lv, M)``, ``log_prior`` ``ln H`` ``(B, Lv, M)``,
    ``accumulated`` ``l`` ``(B, Lv, M)`` (``l ← l + Δt L`` after every step), ``last_evidence`` (the ``l`` of
    each level's last comparison) and ``step_in_window`` ``(Lv,)``. ``M`` is the largest level's count;
    the entries past a level's own ``M_i`` are padding (``v = 0``, ``l = 0``). :meth:`probs_of` and
    :meth:`evidence_of` give one level's ``(B, M_i)``.

    Args:
        levels: the :class:`HybridLevel` specs, in the order of the level axis.
        shapes: ``{unit name: state shape S}`` of every unit a level names (the units are built after the
            levels, with :meth:`dynamics` as, or in, their dynamics; :meth:`check_units` checks them).
        batch_size: ``B``.

    Raises:
        ValueError: naming the level and the field: unknown unit, entries out of range or shared with
            another level of the unit, intentions that do not act on the level's ``n`` entries, a prior
            that is not a distribution over the ``M`` intentions, a non-positive precision, or a window < 1.
    """

    _resizable = ("probs", "log_prior", "accumulated", "last_evidence")

    def __init__(self, levels: Sequence[HybridLevel], shapes: Mapping[str, Sequence[int]], *, batch_size: int = 1):
        super().__init__()
        if not levels:
            raise ValueError("hybrid levels: give at least one HybridLevel")
        names = [lv.name for lv in levels]
        if len(set(names)) != len(names):
            raise ValueError(f"hybrid levels: level names must be unique, got {names}")
        self.names, self.counts = names, [lv.intentions.count for lv in levels]
        self.unit_names = list(dict.fromkeys(lv.unit for lv in levels))
        missing = [u for u in self.unit_names if u not in shapes]
        if missing:
            raise ValueError(f"hybrid levels: units {missing} have no state shape in shapes (given: {sorted(shapes)})")
        self.shapes = {u: tuple(shapes[u]) for u in self.unit_names}
        local = [self._entries(lv) for lv in levels]
        self._check_overlaps(levels, local)
        self.sizes = [len(e) for e in local]
        self._register_layout(levels, local)
        self._register_parameters(levels)
        for name in self._resizable:
            self.register_buffer(name, torch.empty(0))
        self.reset(batch_size)

    # ------------------------------------------------------------------ construction
    def _entries(self, level: HybridLevel) -> torch.Tensor:
        try:
            return level_entries(self.shapes[level.unit], level.entries)
        except (IndexError, ValueError) as err:
            raise ValueError(
                f"hybrid level '{level.name}': entries of unit '{level.unit}' {self.shapes[level.unit]}: {err}"
            ) from None

    @staticmethod
    def _check_overlaps(levels: Sequence[HybridLevel], local: list[torch.Tensor]) -> None:
        owner: dict[tuple[str, int], str] = {}
        for lv, entries in zip(levels, local, strict=True):
            for e in entries.tolist():
                other = owner.setdefault((lv.unit, e), lv.name)
                if other != lv.name:
                    raise ValueError(
                        f"hybrid levels '{other}' and '{lv.name}' share entry {e} of unit '{lv.unit}'; give each entry to one level"
                    )

    def _register_layout(self, levels: Sequence[HybridLevel], local: list[torch.Tensor]) -> None:
        """Index tensors ``(Lv, n)``: each level's entries in its unit (``local_index``) and in the
        concatenation of every unit's flat state (``index``), and which are real (``entry_mask``)."""
        sizes = [math.prod(self.shapes[u]) for u in self.unit_names]
        offsets = dict(zip(self.unit_names, [sum(sizes[:k]) for k in range(len(sizes))], strict=True))
        n, count = max(self.sizes), len(levels)
        local_index = torch.zeros(count, n, dtype=torch.long)
        mask = torch.zeros(count, n, dtype=torch.bool)
        for i, entries in enumerate(local):
            local_index[i, : len(entries)], mask[i, : len(entries)] = entries, True
        unit_of = torch.tensor([self.unit_names.index(lv.unit) for lv in levels])
        global_index = local_index + torch.tensor([offsets[lv.unit] for lv in levels]).unsqueeze(1)
        self.register_buffer("local_index", local_index)
        self.register_buffer("index", torch.where(mask, global_index, 0))
        self.register_buffer("entry_mask", mask)
        self.register_buffer("level_unit", unit_of)
        self.register_buffer("windows", torch.tensor([self._window(lv) for lv in levels]))
        self.register_buffer("step_in_window", torch.zeros(count, dtype=torch.long))

    @staticmethod
    def _window(level: HybridLevel) -> int:
        if not isinstance(level.window, int) or level.window < 1:
            raise ValueError(f"hybrid level '{level.name}': window must be an integer >= 1, got {level.window!r}")
        return level.window

    def _register_parameters(self, levels: Sequence[HybridLevel]) -> None:
        """Intentions ``W (Lv, M, n, n)``, ``b (Lv, M, n)``, the precisions and the initial ``ln H`` ``(Lv, M)``, padded."""
        dtype, count, m, n = torch.get_default_dtype(), len(levels), max(self.counts), max(self.sizes)
        weights, biases = torch.zeros(count, m, n, n, dtype=dtype), torch.zeros(count, m, n, dtype=dtype)
        velocity = torch.zeros(count, m, n, n, dtype=dtype)
        posterior = torch.ones(count, n, dtype=dtype)
        reduced, has_reduced = torch.ones(count, m, n, dtype=dtype), torch.zeros(count, dtype=torch.bool)
        log_prior = torch.full((count, m), -math.inf, dtype=dtype)
        speed = torch.full((count,), math.inf, dtype=dtype)
        given = torch.zeros(count, n, n, dtype=dtype)
        for i, lv in enumerate(levels):
            k, size = self.counts[i], self.sizes[i]
            w, b = lv.intentions.weights.detach(), lv.intentions.biases.detach()
            if w.shape != (k, size, size):
                raise ValueError(f"hybrid level '{lv.name}': intentions act on {w.shape[1]} entries, its entries are {size}")
            weights[i, :k, :size, :size], biases[i, :k, :size] = w, b
            if lv.feed_forward:
                try:
                    velocity[i, :k, :size, :size] = velocity_weights(w)
                except ValueError as err:
                    raise ValueError(f"hybrid level '{lv.name}': {err} (or give feed_forward=False)") from None
            posterior[i, :size] = self._positive(lv, "posterior_precision", lv.posterior_precision, (size,))
            if lv.reduced_precisions is not None:
                reduced[i, :k, :size] = self._positive(lv, "reduced_precisions", lv.reduced_precisions, (k, size))
                has_reduced[i] = True
            log_prior[i, :k] = self._prior(lv, k)
            if lv.max_speed is not None:
                speed[i] = self._positive(lv, "max_speed", lv.max_speed, ())
            given[i, :size, :size] = self._given(lv, size)
        self.register_buffer("weights", weights)
        self.register_buffer("biases", biases)
        self.register_buffer("velocity", velocity)  # (Lv, M, n, n): V_m, 0 without feed-forward
        self.moves_with_target = (velocity != 0).flatten(1).any(-1).tolist()  # (Lv,) which levels read x'
        self.register_buffer("posterior_precision", posterior)
        self.register_buffer("reduced_precision", reduced)
        self.register_buffer("has_reduced", has_reduced)
        self.register_buffer("base_log_prior", log_prior)
        self.register_buffer("max_speed", speed)  # (Lv,), inf: no cap
        self.register_buffer("given", given)  # (Lv, n, n): 1 where entry r's intention reads target entry c
        self.has_targets = bool(given.any())
        self.register_buffer("intention_mask", torch.arange(m) < torch.tensor(self.counts).unsqueeze(1))  # (Lv, M)

    @staticmethod
    def _positive(level: HybridLevel, field: str, value, shape) -> torch.Tensor:
        value = torch.as_tensor(value, dtype=torch.get_default_dtype())
        if not torch.isfinite(value).all() or (value <= 0).any():
            raise ValueError(f"hybrid level '{level.name}': {field} must be finite and > 0, got {value.tolist()}")
        try:
            return torch.broadcast_to(value, shape)
        except RuntimeError:
            raise ValueError(
                f"hybrid level '{level.name}': {field} of shape {tuple(value.shape)} does not broadcast to {shape}"
            ) from None

    @staticmethod
    def _given(level: HybridLevel, size: int) -> torch.Tensor:
        """``(n, n)``: 1 at ``[r, c]`` for a target entry ``c`` and an entry ``r`` that is not a target."""
        targets = list(level.targets)
        if any(not isinstance(t, int) or not 0 <= t < size for t in targets) or len(set(targets)) != len(targets):
            raise ValueError(
                f"hybrid level '{level.name}': targets must be distinct positions in its {size} entries, got {targets}"
            )
        column = torch.zeros(size, dtype=torch.get_default_dtype())
        column[targets] = 1.0
        return (1.0 - column).unsqueeze(1) * column.unsqueeze(0)

    @staticmethod
    def _prior(level: HybridLevel, count: int) -> torch.Tensor:
        prior = (
            torch.full((count,), 1.0 / count)
            if level.prior is None
            else torch.as_tensor(level.prior, dtype=torch.get_default_dtype())
        )
        _check_distribution(f"hybrid level '{level.name}': prior", prior, (count,))
        return prior.log()

    def check_units(self, units: Mapping[str, Unit]) -> None:
        """Raise unless every unit a level names exists with the declared shape, first-order dynamics that
        include :meth:`dynamics` of this object, a dynamics precision, and ``P_x + Π_{x,m} − Π_x > 0``."""
        for u in self.unit_names:
            unit = units[u] if u in units else None
            if unit is None:
                raise ValueError(f"hybrid levels: unit '{u}' is not one of the agent's units {sorted(units)}")
            if unit.state_shape != self.shapes[u]:
                raise ValueError(
                    f"hybrid levels: unit '{u}' has state shape {unit.state_shape}, the levels were built for {self.shapes[u]}"
                )
            if unit.dynamics_order != 1 or unit.dynamics_precision is None:
                raise ValueError(f"hybrid levels: unit '{u}' needs first-order dynamics with a dynamics_precision")
            if not _contains(unit.dynamics, self, u):
                raise ValueError(f"hybrid levels: the dynamics of unit '{u}' do not include levels.dynamics('{u}')")
            if _reads_velocity(unit.dynamics, self, u) > unit.dynamics_window:
                raise ValueError(
                    f"hybrid levels: unit '{u}' has levels that feed their targets' velocity forward; they need "
                    f"levels.dynamics('{u}') as the unit's whole dynamics (or feed_forward=False on its levels)"
                )
        pi = self._prior_precision(units)  # (Lv, n)
        reduced = torch.where(self.has_reduced[:, None, None], self.reduced_precision, pi.unsqueeze(1))
        bad = ((self.posterior_precision.unsqueeze(1) + reduced - pi.unsqueeze(1)) <= 0).flatten(1).any(-1)
        if bad.any():
            raise ValueError(
                f"hybrid levels {[self.names[i] for i in bad.nonzero()[:, 0].tolist()]}: posterior_precision must exceed "
                "Π_x − Π_x,m (the reduced posterior precision P_x + Π_x,m − Π_x must be > 0)"
            )

    def dynamics(self, unit: str) -> LevelDynamics:
        """The dynamics ``f(x) = Σ_{levels i of unit} scatter(Σ_m v⁽ⁱ⁾_m f⁽ⁱ⁾_m(x))`` for ``unit`` (0 off the levels)."""
        if unit not in self.unit_names:
            raise ValueError(f"hybrid levels: no level covers unit '{unit}' (units: {self.unit_names})")
        return LevelDynamics(self, unit)

    # ------------------------------------------------------------------ state
    @property
    def batch_size(self) -> int:
        return self.probs.shape[0]

    @property
    def count(self) -> int:
        """``Lv``, the number of levels."""
        return len(self.names)

    def level(self, name: str) -> int:
        """The position of level ``name`` on the level axis."""
        if name not in self.names:
            raise ValueError(f"hybrid levels: unknown level '{name}' (levels: {self.names})")
        return self.names.index(name)

    def probs_of(self, name: str) -> torch.Tensor:
        """``v`` of one level, ``(B, M_i)``."""
        i = self.level(name)
        return self.probs[:, i, : self.counts[i]]

    def evidence_of(self, name: str) -> torch.Tensor:
        """``l`` accumulated so far by one level, ``(B, M_i)``."""
        i = self.level(name)
        return self.accumulated[:, i, : self.counts[i]]

    def reset(self, batch_size: int | None = None) -> None:
        """Every prior back to the initial ``H``, ``v = H``, no evidence, new windows."""
        b = self.batch_size if batch_size is None else batch_size
        self.log_prior = self.base_log_prior.expand(b, -1, -1).clone()
        self.probs = self.log_prior.exp()
        self.accumulated = torch.zeros_like(self.probs)
        self.last_evidence = torch.zeros_like(self.probs)
        self.step_in_window.zero_()

    def set_prior(self, name: str, probs: torch.Tensor) -> None:
        """Set one level's ``H`` from probabilities ``(M_i,)`` or ``(B, M_i)``; it enters the next comparison.

        Raises:
            ValueError: unknown level, wrong shape, negative, NaN or not normalised; nothing changes.
        """
        i = self.level(name)
        probs = torch.as_tensor(probs).to(self.probs)
        _check_distribution(f"hybrid level '{name}': prior", probs, (self.counts[i],), self.batch_size)
        log_prior = self.log_prior.clone()
        log_prior[:, i, : self.counts[i]] = probs.log().expand(self.batch_size, -1)
        self.log_prior = log_prior

    def set_log_priors(self, log_prior: torch.Tensor, mask: torch.Tensor) -> None:
        """``ln H ← log_prior`` ``(B, Lv, M)`` on the levels of ``mask`` ``(Lv,)``, checked (padding must be ``−inf``)."""
        log_prior = log_prior.to(self.probs)
        if log_prior.shape != self.probs.shape:
            raise ValueError(f"hybrid levels: log_prior must be {tuple(self.probs.shape)}, got {tuple(log_prior.shape)}")
        chosen = log_prior[:, mask]
        total = torch.logsumexp(chosen, -1)
        if torch.isnan(chosen).any() or (chosen == math.inf).any() or ((total.exp() - 1).abs() > NORMALISATION_ATOL).any():
            raise ValueError(
                f"hybrid levels: log_prior of levels {[n for n, k in zip(self.names, mask.tolist(), strict=True) if k]} must be normalised log-probabilities"
            )
        padded = ~self.intention_mask[mask]
        if (chosen[:, padded] != -math.inf).any():
            raise ValueError("hybrid levels: log_prior past a level's own intentions must be -inf")
        self.log_prior = torch.where(mask[None, :, None], log_prior, self.log_prior)

    def restart(self, mask: torch.Tensor) -> None:
        """Start a discrete step on the levels of ``mask`` ``(Lv,)``: ``l ← 0``, new windows, ``v ← H``."""
        m = mask[None, :, None]
        self.accumulated = torch.where(m, 0.0, self.accumulated)
        self.probs = torch.where(m, self.log_prior.exp(), self.probs)
        self.step_in_window.masked_fill_(mask, 0)

    # ------------------------------------------------------------------ evidence
    def _flat(self, tensors: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Every unit's ``(B, *S)`` (or ``(*S)``) flattened and concatenated in unit order: ``(…, N)``."""
        parts = [tensors[u].reshape(*tensors[u].shape[: tensors[u].dim() - len(self.shapes[u])], -1) for u in self.unit_names]
        return torch.cat(parts, -1)

    def _gather(self, flat: torch.Tensor) -> torch.Tensor:
        """``(…, N)`` → ``(…, Lv, n)`` at every level's entries, 0 on the padding."""
        out = flat[..., self.index]  # (…, Lv, n)
        return out * self.entry_mask.to(out)

    def _prior_precision(self, units: Mapping[str, Unit]) -> torch.Tensor:
        """``Π_x`` of each level's entries ``(Lv, n)``, 1 on the padding (read live: it may be learned)."""
        values = {u: units[u].dynamics_precision.value.expand(units[u].orders - 1, *self.shapes[u])[0] for u in self.unit_names}
        pi = self._flat(values)[self.index]
        return torch.where(self.entry_mask, pi, torch.ones_like(pi))

    def attractors(self, x: torch.Tensor, velocity: torch.Tensor | None = None) -> torch.Tensor:
        """``f⁽ⁱ⁾_m(x) = W⁽ⁱ⁾_m x + b⁽ⁱ⁾_m − x + V⁽ⁱ⁾_m x'`` for all levels at once: ``x``, ``x' (B, Lv, n)`` →
        ``(B, Lv, M, n)``, 0 on padding, capped at each level's ``max_speed`` (``x'`` ``None``: no feed-forward)."""
        f = torch.einsum("lmij,blj->blmi", self.weights.to(x), x) + self.biases.to(x) - x.unsqueeze(2)
        if velocity is not None:
            f = f + torch.einsum("lmij,blj->blmi", self.velocity.to(x), velocity)
        return _cap(f * self.entry_mask.unsqueeze(1).to(f), self.max_speed.to(f))

    def log_evidence(
        self, units: Mapping[str, Unit], beliefs: Beliefs | None = None, probs: torch.Tensor | None = None
    ) -> torch.Tensor:
        r"""``L⁽ⁱ⁾_m`` ``(B, Lv, M)`` of every level at the beliefs (``eq:log_ev``): one batched call, 0 on padding.

        With ``μ'`` the first order and ``x`` the 0th order of each level's entries, ``Π_x`` the unit's
        dynamics precision there, ``P_x`` and ``Π_{x,m}`` the level's, and ``η'``, ``f_m`` the unit's whole
        dynamics and its reduced versions (module docstring).

        Args:
            units: the agent's units (for ``Π_x`` and the dynamics).
            beliefs: ``{unit: (μ̃ₓ, μ̃ᵥ)}``; default the units' current ones.
            probs: ``v`` ``(B, Lv, M)`` the full prior is weighted with; default :attr:`probs`.
        """
        beliefs = {u: (units[u].mu_x, units[u].mu_v) for u in self.unit_names} if beliefs is None else beliefs
        probs = self.probs if probs is None else probs
        x = self._gather(self._flat({u: beliefs[u][0][:, 0] for u in self.unit_names}))  # (B, Lv, n)
        mu = self._gather(self._flat({u: beliefs[u][0][:, 1] for u in self.unit_names}))  # (B, Lv, n)
        f = self.attractors(x, mu)  # (B, Lv, M, n): the targets' x' read as given, as x is
        other = self._other_dynamics(units, beliefs, f)  # (B, Lv, n): the rest of the unit's dynamics
        eta = torch.einsum("blm,blmi->bli", probs.to(f), f) + other  # (B, Lv, n): η' = Σ_m v_m f_m + the rest
        pi = self._prior_precision(units).to(x)
        reduced = torch.where(self.has_reduced[:, None, None], self.reduced_precision.to(x), pi.unsqueeze(1))
        evidence = reduced_log_evidence(mu, self.posterior_precision.to(x), eta, pi, f + other.unsqueeze(2), reduced)
        return evidence.masked_fill(~self.intention_mask, 0.0)

    def _other_dynamics(self, units: Mapping[str, Unit], beliefs: Beliefs, f: torch.Tensor) -> torch.Tensor:
        """``f_u(x) − Σ_m v_m f_m`` at the levels' entries ``(B, Lv, n)``: 0 for units whose dynamics are the levels' alone."""
        outside = [u for u in self.unit_names if not _is_levels_dynamics(units[u].dynamics, self)]
        if not outside:
            return torch.zeros_like(f[:, :, 0])
        full = {}
        for u in self.unit_names:  # one call of the unit's dynamics (not one per level)
            mu_x, mu_v = beliefs[u]
            full[u] = units[u].dynamics(mu_x[:, 0], mu_v) if u in outside else torch.zeros_like(mu_x[:, 0])
        mixture = torch.einsum("blm,blmi->bli", self.probs.to(f), f)  # what the levels' own dynamics gave
        keep = torch.tensor([self.unit_names[k] in outside for k in self.level_unit.tolist()], device=f.device)
        return torch.where(keep[None, :, None], self._gather(self._flat(full)) - mixture, torch.zeros_like(mixture))

    def check_evidence(self, evidence: torch.Tensor, step: int) -> None:
        """Raise :class:`DivergenceError` naming the levels whose evidence is NaN/Inf."""
        bad = ~torch.isfinite(evidence).flatten(2).all(-1).all(0)  # (Lv,)
        if bad.any():
            names = [self.names[i] for i in bad.nonzero()[:, 0].tolist()]
            raise DivergenceError(
                f"hybrid levels {names}: log-evidence at step {step} is NaN/Inf; the beliefs diverge or the precisions "
                "are extreme: try a smaller dt or smaller precisions"
            )

    def accumulate(self, evidence: torch.Tensor, dt: float) -> None:
        """``l ← l + Δt L`` (the integral of ``eq:log_ev``) for every level."""
        self.accumulated = self.accumulated + dt * evidence.detach()

    def advance(self) -> torch.Tensor:
        """Count one continuous step; ``(Lv,)`` bool, the levels whose window is complete (their count restarts)."""
        self.step_in_window += 1
        ended = self.step_in_window >= self.windows
        self.step_in_window.masked_fill_(ended, 0)
        return ended

    def compare(self, mask: torch.Tensor) -> None:
        """``v ← σ(ln H + l)`` (``eq:disc_v``) on the levels of ``mask`` ``(Lv,)``; their ``l`` is kept in :attr:`last_evidence`."""
        if not mask.any():
            return
        m = mask[None, :, None]
        self.last_evidence = torch.where(m, self.accumulated, self.last_evidence)
        self.probs = torch.where(m, torch.softmax(self.log_prior + self.accumulated, -1), self.probs)

    def clear(self, mask: torch.Tensor) -> None:
        """``l ← 0`` on the levels of ``mask`` ``(Lv,)`` (a level without a discrete model forgets each window)."""
        self.accumulated = torch.where(mask[None, :, None], 0.0, self.accumulated)

    def extra_repr(self) -> str:
        units = [self.unit_names[k] for k in self.level_unit.tolist()]
        return ", ".join(f"{n}: {u}[{s}] M={m}" for n, u, s, m in zip(self.names, units, self.sizes, self.counts, strict=True))


class LevelDynamics(nn.Module):
    """A unit's dynamics from the hybrid levels on it: ``Σ_m v⁽ⁱ⁾_m f⁽ⁱ⁾_m(x)`` on each level's entries, 0 elsewhere.

    It reads ``W``, ``b`` and ``v`` from the :class:`HybridLevels` it was made by (held by reference, not
    as a submodule: the agent holds the levels, so ``to``, ``state_dict`` and the compiled update reach
    them once). Call it as ``f(x (B, *S), v)``; the unit's own causes ``v`` are not read.
    """

    def __init__(self, levels: HybridLevels, unit: str):
        super().__init__()
        self.__dict__["levels"] = levels  # a reference, not a submodule
        self.unit = unit
        ids = [i for i, k in enumerate(levels.level_unit.tolist()) if levels.unit_names[k] == unit]
        self.register_buffer("level_ids", torch.tensor(ids))
        #: 2 when a level feeds its targets' velocity forward: the unit passes ``[x, x']`` (``Unit``'s ``dynamics.window``)
        self.window = 2 if any(levels.moves_with_target[i] for i in ids) else 1

    def forward(self, x: torch.Tensor, v: torch.Tensor | None = None) -> torch.Tensor:
        lv = self.levels
        ids = self.level_ids.to(lv.local_index.device)
        local, mask = lv.local_index[ids], lv.entry_mask[ids]  # (Lu, n)
        velocity = None
        if self.window == 2:  # x (B, 2, *S): the state and its motion, the motion read as given
            x, velocity = x[:, 0], x[:, 1].detach().reshape(x.shape[0], -1)[:, local]  # (B, Lu, n)
        flat = x.reshape(x.shape[0], -1)  # (B, n_u)
        xl = flat[:, local]  # (B, Lu, n)
        weights = lv.weights[ids].to(x)  # (Lu, M, n, n)
        if lv.has_targets:  # the targets enter the other entries' priors as given
            given = lv.given[ids].to(x).unsqueeze(1)
            w_x = torch.einsum("lmij,blj->blmi", weights * (1 - given), xl)
            w_x = w_x + torch.einsum("lmij,blj->blmi", weights * given, xl.detach())
        else:
            w_x = torch.einsum("lmij,blj->blmi", weights, xl)
        f = w_x + lv.biases[ids].to(x) - xl.unsqueeze(2)
        if velocity is not None:
            f = f + torch.einsum("lmij,blj->blmi", lv.velocity[ids].to(x), velocity)
        f = _cap(f, lv.max_speed[ids].to(x))  # padded entries stay 0
        eta = torch.einsum("blm,blmi->bli", lv.probs[:, ids].to(x), f)  # (B, Lu, n)
        # padded entries (index 0, mask False) add an exact 0; no boolean indexing, whose shape depends on values
        # (inductor cannot compile it)
        eta = torch.where(mask, eta, torch.zeros_like(eta))
        out = torch.zeros_like(flat).index_add(1, local.reshape(-1), eta.reshape(eta.shape[0], -1))
        return out.reshape(x.shape)

    def extra_repr(self) -> str:
        return f"unit={self.unit!r}, levels={[self.levels.names[i] for i in self.level_ids.tolist()]}"


def _cap(f: torch.Tensor, speed: torch.Tensor) -> torch.Tensor:
    """``f / max(1, ‖f‖ / s)`` for ``f (B, Lv, M, n)`` and ``s (Lv,)`` (``inf``: ``f`` itself, bit for bit).

    Written with ``‖f‖²`` and selections, so that every derivative is finite where ``f = 0`` (the norm's second
    derivative is not, and an implicit integrator takes the Hessian)."""
    square, limit = f.square().sum(-1, keepdim=True), speed[:, None, None].square()
    over = square > limit
    ratio = torch.where(over, limit / torch.where(over, square, 1.0), 1.0)  # finite on both branches (s may be inf)
    return f * ratio.sqrt()


def _is_levels_dynamics(dynamics, levels: HybridLevels) -> bool:
    """Whether ``dynamics`` is a :class:`LevelDynamics` of ``levels`` (so nothing else acts on the unit)."""
    return isinstance(dynamics, LevelDynamics) and dynamics.levels is levels


def _reads_velocity(dynamics, levels: HybridLevels, unit: str) -> int:
    """The ``window`` of the :class:`LevelDynamics` of ``levels`` for ``unit`` held in ``dynamics`` (2: it reads ``x'``)."""
    return max(m.window for m in dynamics.modules() if isinstance(m, LevelDynamics) and m.levels is levels and m.unit == unit)


def _contains(dynamics, levels: HybridLevels, unit: str) -> bool:
    """Whether ``dynamics`` is, or holds as a submodule, the :class:`LevelDynamics` of ``levels`` for ``unit``."""
    if not isinstance(dynamics, nn.Module):
        return False
    return any(isinstance(m, LevelDynamics) and m.levels is levels and m.unit == unit for m in dynamics.modules())


def _check_distribution(field: str, probs: torch.Tensor, shape: tuple[int], batch_size: int | None = None) -> None:
    """Raise unless ``probs`` is ``shape`` (or ``(B, *shape)``) of finite non-negative numbers summing to 1."""
    shapes = [shape] + ([(batch_size, *shape)] if batch_size is not None else [])
    if tuple(probs.shape) not in shapes:
        raise ValueError(f"{field} must have shape {' or '.join(map(str, shapes))}, got {tuple(probs.shape)}")
    if not torch.isfinite(probs).all() or (probs < 0).any():
        raise ValueError(f"{field} must hold finite probabilities >= 0, got {probs.tolist()}")
    total = probs.sum(-1)
    if ((total - 1).abs() > NORMALISATION_ATOL).any():
        raise ValueError(f"{field} must sum to 1 over the intentions, sums are {total.tolist()}")
