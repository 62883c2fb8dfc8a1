"""Reading a data folder of ``dol generate`` / ``dol fit`` and scoring decisions without the CLI.

Everything here is numpy on the exported files (``layout.json`` describes them): the tours' vertex
lists (``tours.json``), the test contexts' fresh landings (``test_eval_landing_vertex.npy`` and
``test_eval_landing_time_s.npy``) and the objective family (``counts.npy`` with the Γ of
``layout.json``). A landing is counted by the world the folder was made in
(:meth:`dol.World.recharged`), under its ``recharge.mode``: ``dol evaluate --weights FILE.npy``
scores the same weights through the same rollouts, and the two agree in coverage and in timed
mode (tested).

The folder is checked by the CLI's own checks before anything is read (``_core.check_data_folder``:
every file listed in ``manifest.json``, labelled by the step that writes it and unchanged, and the
road files it was made from unchanged): a file edited, replaced or copied in after ``dol`` wrote
it, or an edited road network, is a ``ValueError`` naming it.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from . import DecayFamily, World, _core, greedy


class DataFolder:
    """The arrays and layouts of one data folder."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        _core.check_data_folder(self.path)
        self._manifest = json.loads((self.path / "manifest.json").read_text())
        self.layout = json.loads(self._read("layout.json"))
        self.tours = json.loads(self._read("tours.json"))
        self.n_g: int = self.layout["selections"]["n_g"]
        self.family = DecayFamily(self.load("counts"), self.layout["w"]["gammas"])
        self._world: World | None = None

    def _read(self, name: str) -> bytes:
        """The bytes of ``name``, after checking them against the manifest."""
        entry = self._manifest.get("files", {}).get(name)
        path = self.path / name
        if entry is None or "/" in name or name in (".", ".."):
            raise ValueError(f"name: {path} is not listed in {self.path / 'manifest.json'}")
        if path.is_symlink() or not path.is_file():
            raise ValueError(f"name: {path} is missing or not a regular file")
        data = path.read_bytes()
        if hashlib.sha256(data).hexdigest() != entry.get("sha256"):
            raise ValueError(
                f"name: {path} was changed after `dol {entry.get('step')}` wrote it "
                f"(its SHA-256 is not the one {self.path / 'manifest.json'} lists)"
            )
        return data

    def load(self, name: str) -> np.ndarray:
        """``name.npy`` of the folder (e.g. ``"train_z"``, ``"test_eval_landing_vertex"``),
        checked against the manifest."""
        import io

        array: np.ndarray = np.load(io.BytesIO(self._read(f"{name}.npy")), allow_pickle=False)
        return array

    def decide(self, w: np.ndarray) -> list[int]:
        """Greedy on weights ``w``: the decision a predictor's weights lead to."""
        return greedy(self.family, self.n_g, w=w)[0]

    @property
    def world(self) -> World:
        """The world the folder was made in (its ``config.toml``), built once."""
        if self._world is None:
            self._world = World.from_data_folder(self.path)
        return self._world

    def recharged(
        self, landing_vertex: np.ndarray, selection: list[int], landing_time_s: np.ndarray | None = None
    ) -> float:
        """Expected UAVs recharged by the tours ``selection`` over ``(rollouts, uavs)`` landings
        (vertex, −1 where stranded; time in seconds), counted as ``dol evaluate`` counts them under
        the folder's ``recharge.mode``. The times may be left out in coverage mode only."""
        if landing_time_s is None:
            if self.layout["landings"].get("recharge_mode", "coverage") != "coverage":
                raise ValueError("landing_time_s: needed under timed recharging (when the UGV passes matters)")
            landing_time_s = np.zeros(np.shape(landing_vertex))
        return self.world.recharged(landing_vertex, landing_time_s, selection)

    def score_weights(self, weights: np.ndarray) -> np.ndarray:
        """The expected number recharged on each test context (fresh rollouts) by greedy on each
        row of ``weights`` (test contexts × params)."""
        landings = self.load("test_eval_landing_vertex")
        weights = np.asarray(weights, dtype=float)
        if weights.ndim != 2 or weights.shape[0] != landings.shape[0]:
            raise ValueError(
                f"weights: shape {weights.shape}, expected ({landings.shape[0]} test contexts, {self.family.n_params})"
            )
        times = self.load("test_eval_landing_time_s")
        return np.array([self.recharged(landings[i], self.decide(w), times[i]) for i, w in enumerate(weights)])

    def score_selections(self, selections: np.ndarray) -> np.ndarray:
        """The same for decisions given directly (test contexts × n_g distinct tour indices), as
        ``dol evaluate --selections`` checks them."""
        landings = self.load("test_eval_landing_vertex")
        sel = np.asarray(selections)
        n_tours = len(self.tours)
        if sel.ndim != 2 or sel.shape != (landings.shape[0], self.n_g):
            raise ValueError(
                f"selections: shape {sel.shape}, expected ({landings.shape[0]} test contexts, {self.n_g})"
            )
        for i, row in enumerate(sel):
            items = []
            for v in row:
                if not float(v).is_integer() or not 0 <= v < n_tours or int(v) in items:
                    raise ValueError(
                        f"selections: row {i} holds {v}, not a distinct tour index in 0..{n_tours}"
                    )
                items.append(int(v))
        times = self.load("test_eval_landing_time_s")
        return np.array([self.recharged(landings[i], [int(t) for t in s], times[i]) for i, s in enumerate(sel)])
