"""Reading a data folder of ``dol generate`` / ``dol fit`` and scoring decisions without the CLI.

Everything here is numpy on the exported files (``layout.json`` describes them): the tours' vertex
lists (``tours.json``), the test contexts' fresh landings (``test_eval_landing_vertex.npy``) and
the objective family (``counts.npy`` with the Γ of ``layout.json``). ``dol evaluate --weights
FILE.npy`` scores the same weights through the same rollouts; the two agree (tested).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import DecayFamily, greedy


class DataFolder:
    """The arrays and layouts of one data folder."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.layout = json.loads((self.path / "layout.json").read_text())
        self.tours = json.loads((self.path / "tours.json").read_text())
        self.n_g: int = self.layout["selections"]["n_g"]
        self.family = DecayFamily(self.load("counts"), self.layout["w"]["gammas"])

    def load(self, name: str) -> np.ndarray:
        """``name.npy`` of the folder (e.g. ``"train_z"``, ``"test_eval_landing_vertex"``)."""
        return np.load(self.path / f"{name}.npy")

    def decide(self, w: np.ndarray) -> list[int]:
        """Greedy on weights ``w``: the decision a predictor's weights lead to."""
        return greedy(self.family, self.n_g, w=w)[0]

    def recharged(self, landing_vertex: np.ndarray, selection: list[int]) -> float:
        """Expected UAVs recharged by the tours ``selection`` over ``(rollouts, uavs)`` landing
        vertices: a landing is recharged when a chosen tour visits its vertex (−1: never landed)."""
        covered = set()
        for t in selection:
            covered.update(self.tours[t]["vertices"])
        hit = np.isin(landing_vertex, sorted(covered)) & (landing_vertex >= 0)
        return float(hit.sum(axis=1).mean())

    def score_weights(self, weights: np.ndarray) -> np.ndarray:
        """The expected number recharged on each test context (fresh rollouts) by greedy on each
        row of ``weights`` (test contexts × params)."""
        landings = self.load("test_eval_landing_vertex")
        return np.array([self.recharged(landings[i], self.decide(w)) for i, w in enumerate(weights)])

    def score_selections(self, selections: np.ndarray) -> np.ndarray:
        """The same for decisions given directly (test contexts × n_g tour indices)."""
        landings = self.load("test_eval_landing_vertex")
        return np.array([self.recharged(landings[i], list(s)) for i, s in enumerate(selections)])
