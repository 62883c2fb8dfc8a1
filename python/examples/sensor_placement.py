"""Sensor placement, a problem that is not about UAVs: dol's losses in a PyTorch model where
every sample is its own instance.

    python python/examples/sensor_placement.py            # 5 seeds, about a minute
    python python/examples/sensor_placement.py --seeds 1  # quicker

Each instance is a town of its own: 20–30 candidate sites and 30–50 demand points in the unit
square; a site covers the points within 0.25 of it, and placing k = 4 sensors covers the demand of
the points any of them covers (a weighted coverage, ``dol.WeightedCoverage``: one family per
instance, of its own size). The demand of a point is unknown when deciding; it depends on the
point's 5 observed features through a degree-4 polynomial with multiplicative noise (PyEPO's
misspecification), and the predictor is linear (a softplus of ``x · θ``, shared by all points),
so it cannot fit the demand exactly: what it gets wrong matters only where it changes a decision.

Four predictors, trained on the same 400 instances with Adam (same steps and rate), each kept at
its best epoch by the validation instances' regret:

- two-stage: mean squared error of the demand;
- DOL: ``dol.torch.dol_loss``, ``-E[Q(S)]`` under the smoothed greedy, ``Q`` the true demand covered;
- SPO+: ``dol.torch.spo_plus_loss``;
- PFYL: ``dol.torch.pfyl_loss``.

The decision-focused ones start from the two-stage predictor, as ``dol train`` does. Each is
scored on 300 test instances by the normalised regret of its greedy decision,
``Σ (opt − got) / Σ opt``, where ``opt`` is the exact optimum under the true demand
(``dol.decide(..., how="exact")``) and ``got`` the true demand its decision covers; the table gives
the mean over seeds with a 95 % interval, and each method's paired difference from two-stage.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import torch

import dol
from dol.torch import dol_loss, pfyl_loss, spo_plus_loss

K, FEATURES, RADIUS, DEGREE = 4, 5, 0.25, 4
TRAIN, VAL, TEST = 400, 100, 300


def town(rng: np.random.Generator, beta: np.ndarray) -> dict:
    """One instance: its coverage family, its points' features and their true demand."""
    n_sites, n_points = int(rng.integers(20, 31)), int(rng.integers(30, 51))
    points, sites = rng.uniform(0, 1, (n_points, 2)), rng.uniform(0, 1, (n_sites, 2))
    covers = [np.nonzero(np.linalg.norm(points - s, axis=1) < RADIUS)[0].tolist() for s in sites]
    x = rng.normal(0, 1, (n_points, FEATURES))
    demand = ((x @ beta) / math.sqrt(FEATURES) + 3) ** DEGREE / 3 ** (DEGREE - 1)
    demand = demand * rng.uniform(0.5, 1.5, n_points)
    return {
        "family": dol.WeightedCoverage(covers, np.ones(n_points)),
        "x": torch.tensor(x),
        "w": demand / 10.0,  # about 1 per point
    }


class Linear(torch.nn.Module):
    """ŵ = softplus(x · θ + b) per point, one θ for every point of every town."""

    def __init__(self) -> None:
        super().__init__()
        self.layer = torch.nn.Linear(FEATURES, 1, dtype=torch.float64)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.nn.functional.softplus(self.layer(x)).squeeze(-1)


def padded(model: Linear, towns: list[dict]) -> tuple[torch.Tensor, np.ndarray]:
    """The predicted demand of each town (B, P), and its true demand, padded to the widest."""
    p = max(t["family"].n_params for t in towns)
    w_hat = torch.zeros(len(towns), p, dtype=torch.float64)
    w_true = np.zeros((len(towns), p))
    for b, t in enumerate(towns):
        n = t["family"].n_params
        w_hat[b, :n] = model(t["x"])
        w_true[b, :n] = t["w"]
    return w_hat, w_true


def regret(model: Linear, towns: list[dict], optimum: np.ndarray) -> float:
    """Σ (opt − got) / Σ opt of the greedy decisions under the model's predicted demand."""
    with torch.no_grad():
        w_hat, w_true = padded(model, towns)
    # φ(S) of a coverage is 1 on the points S covers, whatever the weights: got = w_true · φ(S).
    _, phi, _ = dol.decide([t["family"] for t in towns], w_hat.numpy(), K)
    got = (w_true * phi).sum(-1)
    return float((optimum.sum() - got.sum()) / optimum.sum())


def train(
    method: str,
    start: Linear | None,
    towns: list[dict],
    val: list[dict],
    val_opt: np.ndarray,
    seed: int,
    epochs: int,
) -> Linear:
    torch.manual_seed(seed)
    model = Linear()
    if start is not None:
        model.load_state_dict(start.state_dict())
    optimiser = torch.optim.Adam(model.parameters(), lr=0.02)
    rng = np.random.default_rng(seed)
    kept = lambda: {k: v.clone() for k, v in model.state_dict().items()}  # noqa: E731
    best, best_state = (regret(model, val, val_opt) if start is not None else math.inf), kept()
    step = 0
    for _ in range(epochs):
        order = rng.permutation(len(towns))
        for at in range(0, len(towns), 40):
            batch = [towns[i] for i in order[at : at + 40]]
            families = [t["family"] for t in batch]
            w_hat, w_true = padded(model, batch)
            step += 1
            if method == "two-stage":
                loss = ((w_hat - torch.tensor(w_true)) ** 2).sum(-1) / w_hat.shape[1]
            elif method == "DOL":
                loss = dol_loss(w_hat, families, K, w_true=w_true, samples=10, seed=1000 * seed + step)
            elif method == "SPO+":
                loss = spo_plus_loss(w_hat, families, K, w_true)
            else:
                loss = pfyl_loss(w_hat, families, K, w_true, sigma=0.5, samples=10, seed=1000 * seed + step)
            optimiser.zero_grad()
            loss.mean().backward()
            optimiser.step()
        now = regret(model, val, val_opt)
        if now < best:
            best, best_state = now, kept()
    model.load_state_dict(best_state)
    return model


def optimum(towns: list[dict]) -> np.ndarray:
    families = [t["family"] for t in towns]
    p = max(f.n_params for f in families)
    w = np.zeros((len(towns), p))
    for b, t in enumerate(towns):
        w[b, : len(t["w"])] = t["w"]
    return dol.decide(families, w, K, "exact")[2]


def interval(values: list[float]) -> tuple[float, float]:
    m = float(np.mean(values))
    if len(values) < 2:
        return m, float("nan")
    # Student t quantiles (97.5 %) for 2–10 seeds.
    t = {2: 12.706, 3: 4.303, 4: 3.182, 5: 2.776, 6: 2.571, 7: 2.447, 8: 2.365, 9: 2.306, 10: 2.262}
    return m, t.get(len(values), 1.96) * float(np.std(values, ddof=1)) / math.sqrt(len(values))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--epochs", type=int, default=20)
    args = ap.parse_args()
    methods = ["two-stage", "DOL", "SPO+", "PFYL"]
    results: dict[str, list[float]] = {m: [] for m in methods}
    t0 = time.perf_counter()
    for seed in range(args.seeds):
        rng = np.random.default_rng(seed)
        beta = rng.binomial(1, 0.5, FEATURES).astype(float) * 2 - 1
        towns = [town(rng, beta) for _ in range(TRAIN + VAL + TEST)]
        tr, va, te = towns[:TRAIN], towns[TRAIN : TRAIN + VAL], towns[TRAIN + VAL :]
        va_opt, te_opt = optimum(va), optimum(te)
        two_stage = train("two-stage", None, tr, va, va_opt, seed, args.epochs)
        for m in methods:
            model = two_stage if m == "two-stage" else train(m, two_stage, tr, va, va_opt, seed, args.epochs)
            results[m].append(regret(model, te, te_opt))
        print(f"seed {seed}: " + ", ".join(f"{m} {results[m][-1]:.4f}" for m in methods), flush=True)
    print(f"\nnormalised regret on {TEST} test towns (lower is better), {args.seeds} seeds, {time.perf_counter() - t0:.0f} s:")
    print("| method | regret | 95 % CI | − two-stage (paired) |\n|---|---|---|---|")
    for m in methods:
        mean, half = interval(results[m])
        d, dh = interval([a - b for a, b in zip(results[m], results["two-stage"])])
        paired = "" if m == "two-stage" else f"{d:+.4f} ± {dh:.4f}"
        print(f"| {m} | {mean:.4f} | ± {half:.4f} | {paired} |")


if __name__ == "__main__":
    main()
