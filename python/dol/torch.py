"""A PyTorch layer over the Rust smoothed greedy: ``dol_loss`` is differentiable in ``w_hat``.

The forward pass draws ``samples`` smoothed-greedy selections per row of ``w_hat`` and returns
``-mean Q`` per row (``Q = w_true · φ(S)``, or a callable's values); the backward pass is the
score-function gradient with the leave-one-out baseline, computed by the Rust core
(:meth:`dol.SmoothedGreedy.dol_step`). torch is imported here only: ``import dol`` never needs it.

    import torch, dol
    from dol.torch import dol_loss
    family = dol.DecayFamily(counts)                 # (tours, parts)
    w_hat = net(z)                                  # (B, P), non-negative (e.g. softplus)
    loss = dol_loss(w_hat, family, k=3, w_true=w_true).mean()
    loss.backward()
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
import numpy.typing as npt
import torch

from . import DecayFamily, SmoothedGreedy


class _DolLoss(torch.autograd.Function):
    @staticmethod
    def forward(  # type: ignore[override, unused-ignore]
        ctx: Any,
        w_hat: torch.Tensor,
        family: DecayFamily,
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
    family: DecayFamily,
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
    Use a new ``seed`` per step for fresh samples. The defaults (``epsilon = 0.2``, 10 samples)
    are the Rust trainer's (``TrainConfig``).
    """
    if (w_true is None) == (value is None):
        raise ValueError("w_true: give exactly one of w_true and value")
    if isinstance(w_true, torch.Tensor):
        w_true = w_true.detach().cpu().double().numpy()
    sg = sampler if sampler is not None else SmoothedGreedy(epsilon)
    return _DolLoss.apply(w_hat, family, k, w_true, value, sg, samples, seed)
