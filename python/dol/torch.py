"""The decision-focused losses as PyTorch functions, each differentiable in ``w_hat`` and each
on any family linear in its weights (``dol.Family``), one for the batch or one per row:

- :func:`dol_loss`: ``-E[Q(S)]`` under the smoothed greedy (the paper's DOL, or model-free DOL
  with a callable ``Q``), its gradient by the score function (:meth:`dol.SmoothedGreedy.dol_step`);
- :func:`spo_plus_loss`: SPO+ (Elmachtoub & Grigas 2022) for maximisation;
- :func:`pfyl_loss`: the perturbed Fenchel–Young loss (Berthet et al. 2020).

SPO+ and PFYL decide through :func:`dol.decide` (greedy by default, as the Rust trainers do) and
clamp the weights they form at zero, as the trainers do (the objectives need nonnegative
weights); their gradients equal the trainers' on the same inputs (``dol.trainer_gradient``, tested).
torch is imported here only: ``import dol`` never needs it.

    import torch, dol
    from dol.torch import dol_loss
    family = dol.DecayFamily(counts)                 # (tours, parts)
    w_hat = net(z)                                  # (B, P), non-negative (e.g. softplus)
    loss = dol_loss(w_hat, family, k=3, w_true=w_true).mean()
    loss.backward()
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Callable

import numpy as np
import numpy.typing as npt
import torch

from . import Families, SmoothedGreedy, decide, standard_normal


class _DolLoss(torch.autograd.Function):
    @staticmethod
    def forward(  # type: ignore[override, unused-ignore]
        ctx: Any,
        w_hat: torch.Tensor,
        family: Families,
        k: int,
        w_true: npt.ArrayLike | None,
        value: Callable[[int, npt.NDArray[np.int64]], npt.ArrayLike] | None,
        sampler: SmoothedGreedy,
        samples: int,
        seed: int,
    ) -> torch.Tensor:
        loss, grad = sampler.dol_step(
            family,
            w_hat.detach().cpu().double().numpy(),
            k,
            w_true=None if w_true is None else np.asarray(w_true, dtype=np.float64),
            value=value,
            samples=samples,
            seed=seed,
        )
        ctx.save_for_backward(torch.from_numpy(grad).to(dtype=w_hat.dtype, device=w_hat.device))
        return torch.from_numpy(loss).to(dtype=w_hat.dtype, device=w_hat.device)

    @staticmethod
    def backward(ctx: Any, grad_output: torch.Tensor) -> tuple[Any, ...]:  # type: ignore[override, unused-ignore]
        (grad,) = ctx.saved_tensors
        return grad_output[:, None] * grad, None, None, None, None, None, None, None


def dol_loss(
    w_hat: torch.Tensor,
    family: Families,
    k: int,
    *,
    w_true: object | None = None,
    value: Callable[[int, npt.NDArray[np.int64]], npt.ArrayLike] | None = None,
    epsilon: float = 0.2,
    samples: int = 10,
    seed: int = 0,
    sampler: SmoothedGreedy | None = None,
) -> torch.Tensor:
    """The decision loss ``-E[Q(S)]`` per row of ``w_hat`` (shape ``(B,)``), ``S`` drawn by the
    smoothed greedy under ``w_hat``, differentiable in ``w_hat`` through the score function.

    Give ``w_true`` (``(B, P)``: ``Q = w_true · φ(S)``, the paper's DOL) or ``value(b, selections)``
    (model-free DOL: any simulator's value of the ``(samples, k)`` selections of row ``b``).
    ``family`` is one family, or a list of B (one instance per row; rows of fewer parameters
    than P read their first ``n_params`` columns). Use a new ``seed`` per step for fresh samples. The defaults (``epsilon = 0.2``, 10 samples)
    are the Rust trainer's (``TrainConfig``).
    """
    if (w_true is None) == (value is None):
        raise ValueError("w_true: give exactly one of w_true and value")
    if isinstance(w_true, torch.Tensor):
        w_true = w_true.detach().cpu().double().numpy()
    sg = sampler if sampler is not None else SmoothedGreedy(epsilon)
    loss: torch.Tensor = _DolLoss.apply(w_hat, family, k, w_true, value, sg, samples, seed)
    return loss


def _numpy(x: object) -> npt.NDArray[np.float64]:
    if isinstance(x, torch.Tensor):
        return np.asarray(x.detach().cpu().double().numpy(), dtype=np.float64)
    return np.asarray(x, dtype=np.float64)


def _features(family: Families, w: npt.NDArray[np.float64], k: int, how: str) -> npt.NDArray[np.float64]:
    return decide(family, w, k, how)[1]


def _n_params(family: Families, rows: int) -> list[int]:
    if isinstance(family, Sequence):
        return [f.n_params for f in family]
    return [family.n_params] * rows


def spo_plus_loss(
    w_hat: torch.Tensor,
    family: Families,
    k: int,
    w_true: object,
    *,
    how: str = "greedy",
) -> torch.Tensor:
    """SPO+ for maximisation, per row of ``w_hat`` (shape ``(B,)``):
    ``max_S (2ŵ − w)₊·φ(S) − 2ŵ·φ(S*(w)) + w·φ(S*(w))``, with ``S*`` the maximiser ``how``'s
    decision and ``(·)₊`` the clamp at zero. Its gradient is
    ``2·1{2ŵ − w > 0} ⊙ φ(S((2ŵ − w)₊)) − 2 φ(S*(w))``, the Rust SPO+ trainer's.
    """
    w = torch.as_tensor(_numpy(w_true), dtype=w_hat.dtype, device=w_hat.device)
    if w.shape != w_hat.shape:
        raise ValueError(f"w_true: has shape {tuple(w.shape)}, w_hat has {tuple(w_hat.shape)}")
    target = torch.as_tensor(_features(family, _numpy(w), k, how), dtype=w_hat.dtype, device=w_hat.device)
    shifted = torch.relu(2 * w_hat - w)
    chosen = torch.as_tensor(_features(family, _numpy(shifted), k, how), dtype=w_hat.dtype, device=w_hat.device)
    return (shifted * chosen).sum(-1) - 2 * (w_hat * target).sum(-1) + (w * target).sum(-1)


def pfyl_loss(
    w_hat: torch.Tensor,
    family: Families,
    k: int,
    w_true: object,
    *,
    sigma: float = 0.5,
    samples: int = 10,
    seed: int = 0,
    how: str = "greedy",
) -> torch.Tensor:
    """The perturbed Fenchel–Young loss per row of ``w_hat`` (shape ``(B,)``):
    ``mean_s (ŵ + σZ_s)₊·φ(S((ŵ + σZ_s)₊)) − ŵ·φ(S*(w))``, its gradient
    ``mean_s 1{ŵ + σZ_s > 0} ⊙ φ(S((ŵ + σZ_s)₊)) − φ(S*(w))``, the Rust PFYL trainer's. ``sigma``
    is absolute. Row ``b``'s draws ``Z`` come from ChaCha8 stream ``b`` of ``seed``, exactly the
    trainer's for an example of that stream (``dol.standard_normal``): use a new ``seed`` per step.
    """
    if not sigma >= 0:
        raise ValueError(f"sigma: {sigma} must be >= 0")
    w = _numpy(w_true)
    if w.shape != tuple(w_hat.shape):
        raise ValueError(f"w_true: has shape {w.shape}, w_hat has {tuple(w_hat.shape)}")
    rows, p = w_hat.shape
    target = torch.as_tensor(_features(family, w, k, how), dtype=w_hat.dtype, device=w_hat.device)
    noise = np.zeros((rows, samples, p))
    for b, n in enumerate(_n_params(family, rows)):
        noise[b, :, :n] = standard_normal(seed, b, samples, n)
    z = torch.as_tensor(noise, dtype=w_hat.dtype, device=w_hat.device)
    perturbed = torch.relu(w_hat[:, None, :] + sigma * z)
    flat = _numpy(perturbed).reshape(rows * samples, p)
    each: Families
    if isinstance(family, Sequence):
        each = [f for f in family for _ in range(samples)]
    else:
        each = family
    chosen = torch.as_tensor(
        _features(each, flat, k, how).reshape(rows, samples, p), dtype=w_hat.dtype, device=w_hat.device
    )
    return (perturbed * chosen).sum(-1).mean(-1) - (w_hat * target).sum(-1)
