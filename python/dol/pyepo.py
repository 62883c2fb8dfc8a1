"""PyEPO interop: dol's families and maximisers as a PyEPO ``optModel``, so that PyEPO's losses
(SPO+, PFYL, DBB, DPO, …) train on them.

A family linear in its weights, ``f(S, w) = w · φ(S)``, is a linear program in PyEPO's sense once
the solution is the feature vector ``φ(S)`` and the cost vector is ``w``: :class:`SelectionModel`
maximises ``c · φ(S)`` over selections ``S`` of ``k`` items with one of dol's maximisers
(:func:`dol.decide`). PyEPO forms costs such as ``2ĉ − c`` that may be negative, and dol's
objectives need nonnegative weights: ``setObj`` clamps the cost at zero, as dol's own SPO+ and
PFYL trainers do (PyEPO's gradients then differ from :func:`dol.torch.spo_plus_loss` exactly on
the clamped entries, where dol passes no gradient). pyepo (and so torch) is imported here only.

    import pyepo, dol
    from dol.pyepo import SelectionModel
    model = SelectionModel(dol.DecayFamily(counts), k=3)
    spop = pyepo.func.SPOPlus(model)
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from pyepo import EPO
from pyepo.model.opt import optModel

from . import Family, decide


class SelectionModel(optModel):
    """The selection of ``k`` items of ``family`` that maximises ``c · φ(S)``, by ``how``
    (``"greedy"``: lazy greedy, as dol's trainers decide; ``"local-search"``; ``"exact"``). Its
    solution is ``φ(S)`` (length ``family.n_params``) and its objective ``c₊ · φ(S)``."""

    def __init__(self, family: Family, k: int, how: str = "greedy") -> None:
        self.family = family
        self.k = int(k)
        self.how = how
        self._cost: npt.NDArray[np.float64] = np.zeros(family.n_params)
        super().__init__()
        self.modelSense = EPO.MAXIMIZE

    def _getModel(self) -> tuple[Any, list[int]]:
        # No solver model: the variables are the coordinates of φ(S).
        return None, list(range(self.family.n_params))

    def setObj(self, c: Any) -> None:
        """The cost vector ``c`` (length ``n_params``), clamped at zero."""
        if hasattr(c, "detach"):
            c = c.detach().cpu().numpy()
        cost = np.asarray(c, dtype=np.float64).reshape(-1)
        if cost.shape != (self.family.n_params,):
            raise ValueError(f"c: has {cost.size} entries, the family has {self.family.n_params} parameters")
        self._cost = np.maximum(cost, 0.0)

    def solve(self) -> tuple[npt.NDArray[np.float64], float]:
        """``(φ(S), c₊ · φ(S))`` of the maximiser's selection under the current cost."""
        _, features, values = decide(self.family, self._cost, self.k, self.how)
        return features[0], float(values[0])
