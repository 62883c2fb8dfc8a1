"""``python -m dol.bench [--peer DIR] [--items N --k K]``: one batched DOL step, ours and the peer's.

The step: for each of B = 40 instances, 10 smoothed-greedy samples of k of n items (the paper's
size by default: k = 3 of n = 30; ``--items 1000 --k 10`` for a large world) on the
paper's objective family (9 parts × Γ = {0.001, 0.5, 1}: 27 parameters), their values under the
true weights, and the score-function gradient with a baseline. Ours is
:meth:`dol.SmoothedGreedy.dol_step` (Rust, the GIL released). The peer is the PyTorch smoothed
greedy of neonnnnn/differentiable-greedy (``DIR``: a checkout of it, in an environment with torch):
its ``SmoothedGreedySelector`` and ``Cardinality``, on the same family written as its
``BaseUtility``, inside its REINFORCE loss (``ReinforceLoss`` when its ``lightning`` import works, a
line-for-line copy of its forward otherwise), forward and backward. Both run at ε = 0.2 (the
peer's default). A second line runs the same step with one family object per row (an instance
per row, as in most decision-focused datasets) beside the single family. The last line gives our
median and the peer's and their ratio.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from typing import TYPE_CHECKING, Callable

import numpy as np
import numpy.typing as npt

import dol

if TYPE_CHECKING:
    import torch

B, SAMPLES, PARTS, EPSILON = 40, 10, 9, 0.2
GAMMAS = (0.001, 0.5, 1.0)
# Items and cardinality: the paper's size unless --items/--k say otherwise.
N, K = 30, 3


def instance(seed: int = 0) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    rng = np.random.default_rng(seed)
    counts = rng.integers(0, 6, size=(N, PARTS))
    p = PARTS * len(GAMMAS)
    return counts, rng.uniform(0, 1, (B, p)), rng.uniform(0, 1, (B, p))


def median_ms(step: Callable[[int], object], reps: int) -> float:
    step(-1)  # warm-up
    times = []
    for r in range(reps):
        t0 = time.perf_counter()
        step(r)
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def ours(reps: int) -> float:
    counts, w_hat, w_true = instance()
    family = dol.DecayFamily(counts, GAMMAS)
    sg = dol.SmoothedGreedy(EPSILON)
    return median_ms(
        lambda r: sg.dol_step(family, w_hat, K, w_true=w_true, samples=SAMPLES, seed=r + 1), reps
    )


def ours_per_row(reps: int) -> tuple[float, float]:
    """The same step with one family object per row (B families of the same size, each of its
    own counts) beside the single family, measured alternately: (single, per-row) medians."""
    counts, w_hat, w_true = instance()
    single = dol.DecayFamily(counts, GAMMAS)
    rng = np.random.default_rng(1)
    rows = [dol.DecayFamily(rng.integers(0, 6, size=counts.shape), GAMMAS) for _ in range(B)]
    sg = dol.SmoothedGreedy(EPSILON)
    times: tuple[list[float], list[float]] = ([], [])
    for r in range(-1, reps):
        both: tuple[dol.Families, dol.Families] = (single, rows)
        for which, family in enumerate(both):
            t0 = time.perf_counter()
            sg.dol_step(family, w_hat, K, w_true=w_true, samples=SAMPLES, seed=r + 1)
            if r >= 0:
                times[which].append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times[0]), 1e3 * statistics.median(times[1])


def peer(directory: str, reps: int) -> tuple[float, str]:
    sys.path.insert(0, directory)
    import torch
    from src.constraint.cardinality import Cardinality
    from src.selector.smoothed_greedy import SmoothedGreedySelector
    from src.utility.base import BaseUtility

    counts, w_hat, w_true = instance()
    c = torch.tensor(counts, dtype=torch.float64)
    gammas = torch.tensor(GAMMAS, dtype=torch.float64)

    def basis(psi: torch.Tensor) -> torch.Tensor:
        # g_γ(ψ) = (1 − γ^ψ) / (1 − γ), and ψ for γ = 1: shape (..., parts, |Γ|).
        x = psi.unsqueeze(-1)
        geometric = (1 - gammas**x) / torch.where(gammas < 1, 1 - gammas, torch.ones_like(gammas))
        return torch.where(gammas < 1, geometric, x)

    class DecayUtility(BaseUtility):
        """The paper's family as the peer's utility: f(X) = Σ_ij w_ij g_γj(ψ_i(X))."""

        def set_params(self, theta: torch.Tensor) -> None:
            self.w = theta.reshape(len(theta), PARTS, len(GAMMAS)).to(torch.float64)

        def get_n_items(self) -> int:
            return N

        def forward(self, X: torch.Tensor) -> torch.Tensor:
            psi = X.to(torch.float64) @ c
            return (self.w * basis(psi)).sum(dim=(1, 2))

        def compute_marginal_gain(self, X: torch.Tensor, candidates: object) -> torch.Tensor:
            psi = X.to(torch.float64) @ c  # (B, parts)
            now = (self.w * basis(psi)).sum(dim=(1, 2))
            after = psi[:, None, :] + c[None, :, :]  # (B, n, parts)
            new = (self.w[:, None] * basis(after)).sum(dim=(2, 3))
            return (new - now[:, None]).to(torch.float32)

    utility = DecayUtility()
    constraint = Cardinality(K)
    # The same objective: the peer's utility and ours agree on a selection.
    family = dol.DecayFamily(counts, GAMMAS)
    utility.set_params(torch.tensor(w_true))
    x = torch.zeros(B, N)
    chosen = sorted({0, N // 2, N - 1})
    x[:, chosen] = 1
    assert abs(float(utility(x)[0]) - family.value(chosen, w_true[0])) < 1e-9

    try:
        from src.method.smoothed_greedy import ReinforceLoss

        loss_fn = ReinforceLoss(utility, constraint, SAMPLES, EPSILON)
        how = "its ReinforceLoss"
    except ImportError:
        selector = SmoothedGreedySelector(utility, constraint, epsilon=EPSILON)

        def loss_fn(theta_hat: torch.Tensor, theta_true: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            # ReinforceLoss.forward of the peer, line for line.
            rewards, log_probs = [], []
            selector.train()
            for _ in range(SAMPLES):
                utility.set_params(theta_hat)
                X, log_prob = selector(theta_hat)
                with torch.no_grad():
                    utility.set_params(theta_true)
                    rewards.append(utility(X))
                log_probs.append(log_prob)
            r, lp = torch.stack(rewards), torch.stack(log_probs)
            return -torch.mean((r - r.mean(dim=0, keepdim=True)) * lp), r.mean()

        how = "a copy of its ReinforceLoss.forward (its lightning import failed)"

    theta_true = torch.tensor(w_true, dtype=torch.float32)

    def step(r: int) -> None:
        torch.manual_seed(r + 1)
        theta_hat = torch.tensor(w_hat, dtype=torch.float32, requires_grad=True)
        loss, _ = loss_fn(theta_hat, theta_true)
        loss.backward()

    torch.set_num_threads(max(1, torch.get_num_threads()))
    return median_ms(step, reps), how


def main(argv: list[str] | None = None) -> None:
    global N, K
    parser = argparse.ArgumentParser(prog="python -m dol.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--peer", help="a checkout of neonnnnn/differentiable-greedy (needs torch)")
    parser.add_argument("--reps", type=int, default=50)
    parser.add_argument("--items", type=int, default=N, help="items per instance (default: the paper's 30)")
    parser.add_argument("--k", type=int, default=K, help="cardinality (default: the paper's 3)")
    args = parser.parse_args(argv)
    if not (args.items >= 1 and 1 <= args.k <= args.items and args.reps >= 1):
        parser.error("need --items ≥ 1, 1 ≤ --k ≤ --items and --reps ≥ 1")
    N, K = args.items, args.k
    print(f"one DOL step: B = {B}, {SAMPLES} samples, n = {N}, {PARTS * len(GAMMAS)} params, k = {K}, ε = {EPSILON}")
    mine = ours(args.reps)
    print(f"dol (Rust core, from Python): {mine:.3f} ms per step (median of {args.reps})")
    single, per_row = ours_per_row(args.reps)
    print(
        f"one family per row ({B} DecayFamily objects of n = {N}): {per_row:.3f} ms per step, "
        f"{per_row / single:.2f}× the single family's {single:.3f} ms (measured alternately)"
    )
    if args.peer is None:
        print(f"dol_step {mine:.3f} ms; no peer given (--peer DIR): ours alone")
        return
    theirs, how = peer(args.peer, max(3, args.reps // 5))
    print(f"peer (PyTorch smoothed greedy, {how}): {theirs:.3f} ms per step")
    print(f"dol_step {mine:.3f} ms; peer {theirs:.3f} ms; dol is {theirs / mine:.0f}× faster")


if __name__ == "__main__":
    main()
