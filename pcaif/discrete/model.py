"""The POMDP generative model of the discrete level (``eq:disc_gen``): likelihoods ``A``, transitions ``B``,
preferences ``C`` and the initial-state prior ``D``, validated on construction."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

__all__ = ["DiscreteModel", "EPS", "log_stable", "NORMALISATION_ATOL", "noisy_outcome"]

#: probabilities are clipped at this value before a logarithm (float64 machine epsilon, as in pymdp), so
#: that an impossible outcome costs ``ln EPS ≈ −36`` instead of ``−∞`` and mean-field updates stay finite
EPS = 2.220446049250313e-16
#: default tolerance of the normalisation checks (columns of ``A``, ``B`` and the vector ``D``)
NORMALISATION_ATOL = 1e-5


def log_stable(p: torch.Tensor) -> torch.Tensor:
    """``ln max(p, EPS)``, elementwise."""
    return torch.log(p.clamp_min(EPS))


def noisy_outcome(count: int, outcome: int, noise: float) -> torch.Tensor:
    """A column of a likelihood ``A`` ``(count,)``: ``outcome`` with probability ``1 − noise``, the other outcomes
    sharing ``noise`` equally (a sensor that reports the state but for ``noise``)."""
    p = torch.full((count,), noise / (count - 1))
    p[outcome] = 1 - noise
    return p


def _as_tensor(x, dtype, device) -> torch.Tensor:
    """``x`` as a tensor of ``dtype`` on ``device``, contiguous (an expanded view, stored as a buffer, could not be
    loaded into by ``load_state_dict``)."""
    t = torch.as_tensor(x, device=device)
    return (t.to(dtype) if dtype is not None else t).contiguous()


class DiscreteModel(nn.Module):
    r"""A factorised POMDP: ``p(s₁) = Cat(D)``, ``p(o_m|s) = Cat(A_m s)``, ``p(s_τ|s_{τ−1}, u) = Cat(B_u s_{τ−1})``.

    The hidden state has ``F`` factors ``s = (s¹, …, s^F)`` of sizes ``S_f``; each of the ``M`` outcome
    modalities depends on all factors. Every tensor may carry a leading model-batch dimension of 1 or of
    the agents' batch size ``B`` (a tensor without it is shared by all agents); tensors with different
    leading sizes broadcast against each other.

    Args:
        A: ``M`` likelihoods ``A_m`` of shape ``([B,] O_m, S_1, …, S_F)``, ``A_m[o, s…] = p(o | s)``;
            columns (the ``o`` axis) sum to 1.
        B: ``F`` transitions ``B_f`` of shape ``([B,] S_f, S_f, U_f)``, ``B_f[s', s, u] = p(s' | s, u)``;
            columns (the ``s'`` axis) sum to 1. An uncontrolled factor has ``U_f = 1``.
        C: ``M`` log-preferences ``C_m`` of shape ``([B,] O_m)``; ``p(o | C) = σ(C_m)`` (a softmax, so
            ``C`` is defined up to an additive constant). ``None``: flat preferences.
        D: ``F`` initial-state priors ``D_f`` of shape ``([B,] S_f)``, summing to 1. ``None``: uniform.
        pA: Dirichlet counts over ``A`` (same shapes); when given, ``A = pA / Σ_o pA`` and ``A`` must be ``None``.
        pD: Dirichlet counts over ``D``; when given, ``D = pD / Σ pD`` and ``D`` must be ``None``.
        atol: tolerance of the normalisation checks.
        dtype: floating dtype (default: torch's default dtype).

    Raises:
        ValueError: naming the matrix, the modality or factor index and, for a normalisation failure,
            the offending column sums.
    """

    def __init__(
        self,
        A: Sequence[torch.Tensor] | None,
        B: Sequence[torch.Tensor],
        C: Sequence[torch.Tensor] | None = None,
        D: Sequence[torch.Tensor] | None = None,
        *,
        pA: Sequence[torch.Tensor] | None = None,
        pD: Sequence[torch.Tensor] | None = None,
        atol: float = NORMALISATION_ATOL,
        dtype: torch.dtype | None = None,
        device: torch.device | str | None = None,
    ):
        super().__init__()
        dtype = dtype or torch.get_default_dtype()
        self.atol = atol
        B = [_as_tensor(b, dtype, device) for b in B]
        if not B:
            raise ValueError("B: at least one state factor is needed")
        self.num_factors = len(B)
        _check_transitions(B, atol)
        self.num_states = [int(b.shape[-3]) for b in B]
        self.num_controls = [int(b.shape[-1]) for b in B]
        A = _from_counts("A", A, pA, 1 + self.num_factors, dtype, device)
        _check_likelihoods(A, self.num_states, atol)
        self.num_obs = [int(a.shape[-1 - self.num_factors]) for a in A]
        self.num_modalities = len(A)
        C = [torch.zeros(o, dtype=dtype, device=device) for o in self.num_obs] if C is None else C
        C = [_as_tensor(c, dtype, device) for c in C]
        _check_preferences(C, self.num_obs)
        if D is None and pD is None:
            D = [torch.full((s,), 1.0 / s, dtype=dtype, device=device) for s in self.num_states]
        D = _from_counts("D", D, pD, 1, dtype, device)
        _check_priors(D, self.num_states, atol)
        self._register("A", [_batched(a, 1 + self.num_factors) for a in A])
        self._register("B", [_batched(b, 3) for b in B])
        self._register("C", [_batched(c, 1) for c in C])
        self._register("D", [_batched(d, 1) for d in D])
        self._register("pA", None if pA is None else [_batched(_as_tensor(p, dtype, device), 1 + self.num_factors) for p in pA])
        self._register("pD", None if pD is None else [_batched(_as_tensor(p, dtype, device), 1) for p in pD])
        _check_batch_sizes({name: self._list(name) for name in ("A", "B", "C", "D")})
        self.refresh()
        self.register_load_state_dict_post_hook(_refresh_after_load)

    # ------------------------------------------------------------------ storage
    def _register(self, name: str, tensors: list[torch.Tensor] | None) -> None:
        setattr(self, f"_n_{name}", 0 if tensors is None else len(tensors))
        for i, t in enumerate(tensors or []):
            self.register_buffer(f"{name}_{i}", t)

    def _list(self, name: str) -> list[torch.Tensor] | None:
        n = getattr(self, f"_n_{name}")
        return [getattr(self, f"{name}_{i}") for i in range(n)] if n else None

    @property
    def A(self) -> list[torch.Tensor]:
        """``M`` likelihoods ``(B_m, O_m, S_1, …, S_F)``, ``B_m ∈ {1, B}``."""
        return self._list("A")

    @property
    def B(self) -> list[torch.Tensor]:
        """``F`` transitions ``(B_m, S_f, S_f, U_f)``."""
        return self._list("B")

    @property
    def C(self) -> list[torch.Tensor]:
        """``M`` log-preferences ``(B_m, O_m)``."""
        return self._list("C")

    @property
    def D(self) -> list[torch.Tensor]:
        """``F`` initial-state priors ``(B_m, S_f)``."""
        return self._list("D")

    @property
    def pA(self) -> list[torch.Tensor] | None:
        """Dirichlet counts over ``A`` or ``None`` when ``A`` is not learned."""
        return self._list("pA")

    @property
    def pD(self) -> list[torch.Tensor] | None:
        """Dirichlet counts over ``D`` or ``None`` when ``D`` is not learned."""
        return self._list("pD")

    @property
    def dtype(self) -> torch.dtype:
        return self.B_0.dtype

    @property
    def num_joint_states(self) -> int:
        """``N = Π_f S_f``."""
        return math.prod(self.num_states)

    # ------------------------------------------------------------------ derived tensors
    def refresh(self) -> None:
        """Recompute the cached tensors the inference uses (after ``A``, ``C`` or ``D`` changed).

        Caches: ``log_A`` (per modality, ``ln max(A, EPS)``); ``A_flat`` ``(B_m, ΣO, N)``, every modality's
        likelihood over the joint state, stacked along the outcome axis; ``ambiguity`` ``(B_m, N)``,
        ``H_A = Σ_m −diag(A_mᵀ ln A_m)`` (``eq:exp``); ``log_C`` ``(B_m, ΣO)``, the stacked
        ``ln σ(C_m)``; ``B_T`` (per factor ``(B_m, U_f, S_f, S_f)``, one transition matrix per action);
        ``state_costs`` ``(B_m, N, 2)``, ``[H_A, A_flatᵀ ln σ(C)]``, so that risk and ambiguity of a state
        distribution ``s`` follow from ``Σ v ln v`` and one product ``s · state_costs``.
        """
        A, n = self.A, self.num_joint_states
        self._log_A = [log_stable(a) for a in A]
        batch = max(a.shape[0] for a in A)
        self._A_flat = torch.cat([a.expand(batch, *a.shape[1:]).reshape(batch, a.shape[1], n) for a in A], 1)
        self._ambiguity = sum(-(a * la).sum(1).reshape(a.shape[0], n) for a, la in zip(A, self._log_A, strict=True))
        c_batch = max(c.shape[0] for c in self.C)
        self._log_C = torch.cat([torch.log_softmax(c, -1).expand(c_batch, -1) for c in self.C], 1)
        self._B_T = [b.permute(0, 3, 1, 2).contiguous() for b in self.B]
        self._A_flat_T = self._A_flat.transpose(1, 2).contiguous()  # (B_m, N, ΣO)
        batch = max(batch, c_batch)
        preference = (self._A_flat_T @ self._log_C.unsqueeze(-1)).squeeze(-1)  # (B_m, N): A_flatᵀ ln σ(C)
        self._state_costs = torch.stack([self._ambiguity.expand(batch, n), preference.expand(batch, n)], -1)  # (B_m, N, 2)

    def set_A(self, A: Sequence[torch.Tensor], pA: Sequence[torch.Tensor] | None = None) -> None:
        """Replace the likelihoods (and their counts), e.g. after learning; shapes as in the constructor.

        Raises:
            ValueError: as the constructor, also for a number of modalities other than the model's, counts
                for a model built without ``pA``, or a batch size that does not fit ``B``, ``C``, ``D``;
                nothing is changed.
        """
        A = self._candidates("A", A, 1 + self.num_factors, self.num_modalities)
        _check_likelihoods(A, self.num_states, self.atol)
        pA = self._candidate_counts("A", pA, A)
        _check_batch_sizes({"A": A, "B": self.B, "C": self.C, "D": self.D})
        for m, a in enumerate(A):
            setattr(self, f"A_{m}", a)
        for m, p in enumerate(pA or []):
            setattr(self, f"pA_{m}", p)
        self.refresh()

    def set_D(self, D: Sequence[torch.Tensor], pD: Sequence[torch.Tensor] | None = None) -> None:
        """Replace the initial-state priors (and their counts).

        Raises:
            ValueError: as :meth:`set_A`, for ``D`` and ``pD``; nothing is changed.
        """
        D = self._candidates("D", D, 1, self.num_factors)
        _check_priors(D, self.num_states, self.atol)
        pD = self._candidate_counts("D", pD, D)
        _check_batch_sizes({"A": self.A, "B": self.B, "C": self.C, "D": D})
        for f, d in enumerate(D):
            setattr(self, f"D_{f}", d)
        for f, p in enumerate(pD or []):
            setattr(self, f"pD_{f}", p)

    def _candidates(self, name: str, tensors: Sequence[torch.Tensor], event_dims: int, count: int) -> list[torch.Tensor]:
        """``tensors`` in the model's dtype and device with their leading batch dimension; checks their number."""
        what = "modalities" if name.endswith("A") else "factors"
        if len(tensors) != count:
            raise ValueError(f"{name}: expected {count} {what}, got {len(tensors)}")
        return [_batched(_as_tensor(t, self.dtype, self.B_0.device), event_dims) for t in tensors]

    def _candidate_counts(self, name: str, counts, probs: list[torch.Tensor]) -> list[torch.Tensor] | None:
        """Dirichlet counts ``p<name>`` checked against the model and the new ``probs`` (one per tensor, same shapes)."""
        if counts is None:
            return None
        if getattr(self, f"_n_p{name}") == 0:
            raise ValueError(f"p{name}: the model has no Dirichlet counts over {name} (build it with p{name})")
        counts = self._candidates(f"p{name}", counts, probs[0].dim() - 1, len(probs))
        for i, (p, q) in enumerate(zip(counts, probs, strict=True)):
            _check_finite_nonnegative(f"p{name}[{i}]", p)
            if p.shape != q.shape:
                raise ValueError(f"p{name}[{i}]: expected the shape of {name}[{i}], {tuple(q.shape)}, got {tuple(p.shape)}")
        return counts

    def _apply(self, fn, recurse=True):
        out = super()._apply(fn, recurse)
        self.refresh()  # the caches are plain attributes: rebuild them on the new device or dtype
        return out

    def extra_repr(self) -> str:
        return f"states={self.num_states}, controls={self.num_controls}, outcomes={self.num_obs}"


# ---------------------------------------------------------------------- helpers and checks
def _batched(t: torch.Tensor, event_dims: int) -> torch.Tensor:
    """Give ``t`` a leading model-batch dimension of 1 if it has only its ``event_dims`` axes."""
    return t.unsqueeze(0) if t.dim() == event_dims else t


def _from_counts(name: str, probs, counts, event_dims: int, dtype, device) -> list[torch.Tensor]:
    """``probs`` as tensors, or the Dirichlet means of ``counts`` normalised along their first event axis."""
    if counts is None:
        if probs is None:
            raise ValueError(f"{name}: give either {name} or p{name}")
        return [_as_tensor(p, dtype, device) for p in probs]
    if probs is not None:
        raise ValueError(f"{name}: give either {name} or p{name} (the Dirichlet counts), not both")
    counts = [_as_tensor(p, dtype, device) for p in counts]
    for i, p in enumerate(counts):
        if not torch.isfinite(p).all() or (p < 0).any() or (p.sum(p.dim() - event_dims) <= 0).any():
            raise ValueError(f"p{name}[{i}]: Dirichlet counts must be finite and >= 0, with a positive sum in every column")
    return [p / p.sum(p.dim() - event_dims, keepdim=True) for p in counts]


def _check_finite_nonnegative(name: str, t: torch.Tensor) -> None:
    if not t.is_floating_point():
        raise ValueError(f"{name}: expected a floating tensor, got {t.dtype}")
    if not torch.isfinite(t).all():
        raise ValueError(f"{name}: contains NaN or Inf")
    if (t < 0).any():
        raise ValueError(f"{name}: has negative entries (min {t.min().item():.3g})")


def _check_columns(name: str, t: torch.Tensor, axis: int, atol: float) -> None:
    """Raise unless ``t`` sums to 1 along ``axis``, listing the offending column sums."""
    sums = t.sum(axis)
    bad = (sums - 1).abs() > atol
    if bad.any():
        idx = bad.nonzero()[:5]
        shown = ", ".join(f"column {tuple(i.tolist())}: {sums[tuple(i)].item():.6g}" for i in idx)
        more = f" (and {int(bad.sum()) - len(idx)} more)" if int(bad.sum()) > len(idx) else ""
        raise ValueError(f"{name}: columns must sum to 1 within {atol:g} along axis {axis}; {shown}{more}")


def _check_transitions(B: list[torch.Tensor], atol: float) -> None:
    for f, b in enumerate(B):
        name = f"B[{f}] (factor {f})"
        _check_finite_nonnegative(name, b)
        if b.dim() not in (3, 4) or b.shape[-3] != b.shape[-2]:
            raise ValueError(f"{name}: expected shape ([B,] S, S, U), got {tuple(b.shape)}")
        _check_columns(name, b, b.dim() - 3, atol)


def _check_likelihoods(A: list[torch.Tensor], num_states: list[int], atol: float) -> None:
    if not A:
        raise ValueError("A: at least one outcome modality is needed")
    F = len(num_states)
    for m, a in enumerate(A):
        name = f"A[{m}] (modality {m})"
        _check_finite_nonnegative(name, a)
        if a.dim() not in (F + 1, F + 2) or list(a.shape[-F:]) != num_states:
            raise ValueError(f"{name}: expected shape ([B,] O, {', '.join(map(str, num_states))}) from B, got {tuple(a.shape)}")
        _check_columns(name, a, a.dim() - 1 - F, atol)


def _check_preferences(C: list[torch.Tensor], num_obs: list[int]) -> None:
    if len(C) != len(num_obs):
        raise ValueError(f"C: expected {len(num_obs)} modalities, got {len(C)}")
    for m, c in enumerate(C):
        name = f"C[{m}] (modality {m})"
        if c.dim() not in (1, 2) or c.shape[-1] != num_obs[m]:
            raise ValueError(f"{name}: expected shape ([B,] {num_obs[m]}), got {tuple(c.shape)}")
        if not torch.isfinite(c).all():
            raise ValueError(f"{name}: log-preferences must be finite")


def _check_priors(D: list[torch.Tensor], num_states: list[int], atol: float) -> None:
    if len(D) != len(num_states):
        raise ValueError(f"D: expected {len(num_states)} factors, got {len(D)}")
    for f, d in enumerate(D):
        name = f"D[{f}] (factor {f})"
        _check_finite_nonnegative(name, d)
        if d.dim() not in (1, 2) or d.shape[-1] != num_states[f]:
            raise ValueError(f"{name}: expected shape ([B,] {num_states[f]}), got {tuple(d.shape)}")
        _check_columns(name, d, d.dim() - 1, atol)


def _check_batch_sizes(tensors: dict[str, list[torch.Tensor]]) -> None:
    """Raise unless the leading sizes of ``{name: tensors}`` are 1 or one common size, naming every batched tensor."""
    sizes = {f"{name}[{i}]": int(t.shape[0]) for name, ts in tensors.items() for i, t in enumerate(ts)}
    batched = {key: size for key, size in sizes.items() if size != 1}
    if len(set(batched.values())) > 1:
        shown = ", ".join(f"{key}: {size}" for key, size in batched.items())
        raise ValueError(f"A, B, C, D: leading batch sizes must be 1 or one common size, got {shown}")


def _refresh_after_load(model: DiscreteModel, incompatible_keys) -> None:
    """``load_state_dict`` post hook: rebuild the cached tensors from the loaded ``A``, ``B`` and ``C``."""
    model.refresh()
