"""Type stubs of the Rust core (crates/py). Arrays are numpy; every bad argument is a ValueError
naming it."""

import os
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
Floats = npt.NDArray[np.float64]
Ints = npt.NDArray[np.int64]

__version__: str

class DecayFamily:
    """The paper's family f(S, w) = Σ_i Σ_j w[i·|Γ|+j] g_γj(ψ_i(S)), ψ_i(S) = Σ_{t∈S} counts[t, i],
    g_γ(ψ) = (1 − γ^ψ)/(1 − γ) (ψ for γ = 1). Weights are part-major."""

    def __init__(self, counts: ArrayLike, gammas: Sequence[float] | None = None) -> None:
        """counts: (items, parts) non-negative whole numbers; gammas: default (0.001, 0.5, 1)."""
    @property
    def n_items(self) -> int: ...
    @property
    def n_parts(self) -> int: ...
    @property
    def n_params(self) -> int: ...
    @property
    def gammas(self) -> list[float]: ...
    def features(self, selection: Sequence[int]) -> Floats:
        """φ(S) of shape (n_params,), so that f(S, w) = w · φ(S)."""
    def value(self, selection: Sequence[int], w: ArrayLike) -> float:
        """f(S, w) for weights w ≥ 0 of length n_params."""

class FeatureBased:
    """f(S) = Σ_d w_d h(Σ_{t∈S} x[t, d]); h: "sqrt", "log1p", "linear", "geometric:γ", "saturate:c".
    As a family (dol_step, decide, the torch losses), the weights w_d are replaced by each row's."""

    def __init__(self, x: ArrayLike, concave: str = "sqrt", weights: ArrayLike | None = None) -> None: ...
    @property
    def n_items(self) -> int: ...
    @property
    def n_params(self) -> int:
        """The dimensions D: the length of a weight vector."""
    def value(self, selection: Sequence[int]) -> float: ...
    def features(self, selection: Sequence[int]) -> Floats: ...

class WeightedCoverage:
    """f(S) = Σ of weights[e] over the elements e covered by the items of S. As a family, the
    element weights are replaced by each row's."""

    def __init__(self, covers: Sequence[Sequence[int]], weights: ArrayLike) -> None: ...
    @property
    def n_items(self) -> int: ...
    @property
    def n_params(self) -> int:
        """The elements: the length of a weight vector."""
    def value(self, selection: Sequence[int]) -> float: ...
    def features(self, selection: Sequence[int]) -> Floats:
        """1 for each element S covers, so that f(S) = weights · φ(S)."""

class CoverageFamily:
    """Weighted coverages over n_elements elements with no weights of their own: item t covers
    covers[t], f(S, w) = Σ of w[e] over the elements S covers. World.landing_family() is one."""

    def __init__(self, covers: Sequence[Sequence[int]], n_elements: int) -> None: ...
    @property
    def n_items(self) -> int: ...
    @property
    def n_params(self) -> int: ...
    def features(self, selection: Sequence[int]) -> Floats: ...
    def value(self, selection: Sequence[int], w: ArrayLike) -> float: ...

Objective = DecayFamily | FeatureBased | WeightedCoverage
Family = DecayFamily | FeatureBased | WeightedCoverage | CoverageFamily
"""A family linear in its weights, f(S, w) = w · φ(S)."""
Families = Family | Sequence[Family]
"""One family for every row, or one per row (all of one class: checked when called)."""

def greedy(
    objective: Objective,
    k: int | None = None,
    *,
    w: ArrayLike | None = None,
    blocks: Sequence[Sequence[int]] | None = None,
    capacities: Sequence[int] | None = None,
    lazy: bool = False,
) -> tuple[list[int], float]:
    """Greedy (lazy greedy: the same selection) under |S| ≤ k or a partition matroid; w for a
    DecayFamily. Returns (items in the order chosen, value)."""

def maximize(
    objective: Objective,
    k: int | None = None,
    *,
    w: ArrayLike | None = None,
    blocks: Sequence[Sequence[int]] | None = None,
    capacities: Sequence[int] | None = None,
    how: str = "exact",
) -> tuple[list[int], float]:
    """The best selection by how: "exact" (branch and bound over every feasible selection),
    "local-search" (greedy, then best-improvement swaps) or "greedy". Returns (items, value)."""

def stochastic(
    objective: Objective, k: int, *, w: ArrayLike | None = None, delta: float = 0.1, seed: int = 0
) -> tuple[list[int], float]:
    """Stochastic greedy with sample error delta."""

class SmoothedGreedy:
    """The smoothed greedy (Sakaue 2021) under a cardinality constraint, on any Family."""

    def __init__(self, epsilon: float, regularizer: str = "entropy") -> None:
        """epsilon > 0; regularizer "entropy" (softmax) or "quadratic" (sparsemax)."""
    @property
    def epsilon(self) -> float: ...
    def sample(
        self, family: Family, w: ArrayLike, k: int, n: int = 10, seed: int = 0
    ) -> tuple[Ints, Floats, Floats, Floats]:
        """n samples: (items (n, k), ln p (n,), ∇_w ln p (n, P), φ(S) (n, P))."""
    def distribution(self, family: Family, w: ArrayLike, k: int) -> tuple[Ints, Floats]:
        """Every sequence of positive probability and its probability (at most 10⁶ sequences)."""
    def expected_value(
        self, family: Family, w_hat: ArrayLike, w_true: ArrayLike, k: int
    ) -> tuple[float, Floats]:
        """Exact E[f(S, w_true)] for S ~ smoothed greedy under w_hat, and its gradient in w_hat."""
    def dol_step(
        self,
        family: Families,
        w_hat: ArrayLike,
        k: int,
        *,
        w_true: ArrayLike | None = None,
        value: Callable[[int, Ints], ArrayLike] | None = None,
        samples: int = 10,
        seed: int = 0,
    ) -> tuple[Floats, Floats]:
        """One batched DOL step on w_hat (B, P): (loss (B,) = −mean Q, ∂loss/∂ŵ (B, P)), with
        Q = w_true[b] · φ(S) or value(b, selections (samples, k)). family: one for every row, or a
        list of B (one instance per row, any sizes: row b reads the first families[b].n_params
        columns, P the largest, and the rest get a zero gradient). Row b uses ChaCha8 stream b of
        seed: the result does not depend on the thread count."""

class Context:
    """UAV circles and a wind."""

    def features(self) -> Floats:
        """z = [C_x¹, C_y¹, r¹, …, C_xⁿ, C_yⁿ, rⁿ, a, b, ω_o]."""
    def circles(self) -> Floats:
        """(n_uavs, 3): centre x, centre y, radius (m)."""

class Rollouts:
    """Landings of one context's rollouts."""

    def landing_vertex(self) -> Ints:
        """(rollouts, uavs), −1 where a UAV did not land."""
    def landing_time_s(self) -> Floats: ...

class World:
    """The world of setting (n_a, n_g) of an experiment config (TOML text, a file, or None for the
    bundled paper scenario)."""

    def __init__(self, config: str | None = None, setting: tuple[int, int] = (10, 3)) -> None:
        """config: a path when a file of that name exists (or one line ending in .toml), else TOML
        text; from_file and from_toml say which without guessing."""
    @staticmethod
    def from_file(path: str | os.PathLike[str], setting: tuple[int, int] = (10, 3)) -> World:
        """The world of an experiment config file; its road CSV paths are relative to it."""
    @staticmethod
    def from_toml(text: str, setting: tuple[int, int] = (10, 3)) -> World:
        """The world of an experiment config given as TOML text."""
    @staticmethod
    def from_osm(
        path: str | os.PathLike[str],
        setting: tuple[int, int] = (10, 3),
        config: str | None = None,
        depot: int | None = None,
        highways: Sequence[str] | None = None,
        bbox: Sequence[float] | None = None,
    ) -> World:
        """The world on an OpenStreetMap extract's road network (.osm.pbf or .osm), read as `dol
        import-osm` reads it: config as World(config=...), depot an OSM node id (default: the
        vertex nearest the centre), highways the drivable classes, bbox (lon_min, lat_min,
        lon_max, lat_max) a crop."""
    @staticmethod
    def from_data_folder(path: str | os.PathLike[str]) -> World:
        """The world a data folder of `dol generate` was made in (its config.toml)."""
    def timed_landing_family(self, horizon_s: float) -> tuple[CoverageFamily, list[Floats]]:
        """The timed landing family (events of vertex x interval of landing time up to horizon_s,
        each tour covering those it serves) and each vertex's cuts of time."""
    def timed_landing_weights(self, rollouts: Rollouts, horizon_s: float) -> Floats:
        """Per event of timed_landing_family(horizon_s), the expected UAVs landing in it."""
    def recharged(self, landing_vertex: ArrayLike, landing_time_s: ArrayLike, selection: Sequence[int]) -> float:
        """Expected UAVs recharged by `selection` over (rollouts, uavs) landings (vertex, −1 where
        stranded; time in s), under this world's recharge.mode, as `dol evaluate` counts them."""
    @property
    def n_vertices(self) -> int: ...
    @property
    def n_tours(self) -> int: ...
    @property
    def n_g(self) -> int: ...
    def vertex_xy(self) -> Floats: ...
    def vertex_part(self) -> Ints: ...
    def tour_vertices(self) -> list[Ints]: ...
    def counts(self) -> Ints: ...
    def family(self) -> DecayFamily: ...
    def landing_family(self) -> CoverageFamily:
        """The tours covering the road vertices they visit (n_params = n_vertices)."""
    def landing_weights(self, rollouts: Rollouts) -> Floats:
        """Expected UAVs landing at each road vertex over one context's rollouts: the landing
        family's true weights (in coverage mode its value is the expected number recharged)."""
    def contexts(self, seed: int) -> tuple[list[Context], list[Context], list[Context]]:
        """(train, val, test) contexts of a cell, as `dol generate` draws them."""
    def simulate(self, context: Context, rollouts: int, seed: int = 0, index: int = 0) -> Rollouts: ...
    def expected_recharged(self, rollouts: Rollouts, selection: Sequence[int]) -> float: ...

def split_offset(split: str) -> int:
    """The stream index of a split's first context (0, 2²⁰, 2²¹ for train, val, test)."""

def decide(family: Families, w: ArrayLike, k: int, how: str = "greedy") -> tuple[Ints, Floats, Floats]:
    """The maximiser's selection of k items for each row of w (B, P) or w (P,): (items (B, k),
    φ(S) (B, P), values (B,)). how: "greedy" (lazy greedy, as the trainers decide),
    "local-search" or "exact". Rows run on Rust threads without the GIL."""

def standard_normal(seed: int, stream: int, samples: int, n: int) -> Floats:
    """(samples, n) standard normal draws from ChaCha8 stream `stream` of `seed`: the Rust PFYL
    trainer's perturbations for an example drawn with that stream."""

def trainer_gradient(
    method: str,
    family: Family,
    w_hat: ArrayLike,
    w_true: ArrayLike,
    k: int,
    *,
    samples: int = 10,
    sigma: float = 0.5,
    epsilon: float = 0.2,
    seed: int = 0,
    stream: int = 0,
) -> Floats:
    """The Rust trainers' ∂L/∂ŵ of one example for method "spo+", "pfyl", "dol" or "two-stage"
    (PFYL's perturbation scale sigma is absolute): the reference of dol.torch's losses."""

def fit_weights(features: ArrayLike, values: ArrayLike, ridge: float = 0.01) -> tuple[Floats, float]:
    """The nonnegative ridge fit of `dol fit`: (w, R²)."""

def check_data_folder(path: str | os.PathLike[str]) -> str:
    """Checks a data folder of `dol generate` as the CLI's steps do (every file listed, labelled
    by its writer and unchanged; the road files unchanged); returns its path."""
