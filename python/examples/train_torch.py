"""Train the paper's predictor in PyTorch through the Rust smoothed greedy, on a data folder.

    cargo run --release -- generate --data out/data && cargo run --release -- fit --data out/data
    python python/examples/train_torch.py --data out/data
    cargo run --release -- evaluate --data out/data --weights out/data/torch_w.npy

The network is the paper's (one hidden layer of 64 ReLU units, a softplus output), trained by
Adam on the DOL loss ``-E[w_true · φ(S)]`` (``dol.torch.dol_loss``), warm-started by a few epochs
of MSE on the fitted weights, as ``dol train`` does. It writes the test contexts' predicted
weights, which ``dol evaluate --weights`` scores through the same fresh rollouts as every method,
and prints the same score recomputed here from the exported landings and tours.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from dol.data import DataFolder
from dol.torch import dol_loss


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="out/data")
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--mse-epochs", type=int, default=30)
    ap.add_argument("--epsilon", type=float, default=0.1)
    ap.add_argument("--out", default=None, help="default: DATA/torch_w.npy")
    args = ap.parse_args()
    d = DataFolder(args.data)
    torch.manual_seed(0)
    z, w = d.load("train_z"), d.load("train_w")
    mean, sd = z.mean(axis=0), np.where(z.std(axis=0) > 0, z.std(axis=0), 1.0)
    zs = torch.tensor((z - mean) / sd, dtype=torch.float64)
    wt = torch.tensor(w, dtype=torch.float64)
    net = torch.nn.Sequential(
        torch.nn.Linear(z.shape[1], 64), torch.nn.ReLU(), torch.nn.Linear(64, w.shape[1]), torch.nn.Softplus()
    ).double()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    step = 0
    for epoch in range(args.mse_epochs + args.epochs):
        order = torch.randperm(len(zs))
        total = 0.0
        for batch in order.split(40):
            opt.zero_grad()
            w_hat = net(zs[batch])
            if epoch < args.mse_epochs:
                loss = ((w_hat - wt[batch]) ** 2).mean()
            else:
                loss = dol_loss(w_hat, d.family, d.n_g, w_true=wt[batch], epsilon=args.epsilon, seed=step).mean()
            loss.backward()
            opt.step()
            step += 1
            total += float(loss) * len(batch)
        what = "MSE" if epoch < args.mse_epochs else "DOL loss −E[f]"
        if epoch % 10 == 9 or epoch == args.mse_epochs + args.epochs - 1:
            print(f"epoch {epoch + 1}: {what} {total / len(zs):.4f}")
    zt = torch.tensor((d.load("test_z") - mean) / sd, dtype=torch.float64)
    predicted = net(zt).detach().numpy()
    out = Path(args.out) if args.out else d.path / "torch_w.npy"
    np.save(out, predicted)
    score = d.score_weights(predicted)
    print(f"test contexts: {score.mean():.3f} ± {score.std(ddof=1):.3f} UAVs recharged (fresh rollouts, computed in Python)")
    print(f"wrote {out}; score it with: dol evaluate --data {d.path} --weights {out}")


if __name__ == "__main__":
    main()
