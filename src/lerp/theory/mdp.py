"""The finite MDP of the theory lab (:mod:`lerp.theory.lab`) and of its exact ME-IRL (:mod:`lerp.theory.maxent`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MDP:
    """A finite MDP: P [S, A, S] transitions, R [S, A] rewards, d0 [S] start distribution."""

    P: np.ndarray
    R: np.ndarray
    d0: np.ndarray
    gamma: float
    name: str = "mdp"

    @property
    def n_states(self) -> int:
        return self.P.shape[0]

    @property
    def n_actions(self) -> int:
        return self.P.shape[1]
