"""lerp: learning noise-induced reward functions from suboptimal demonstrations.

Public API: :func:`preference_loss` (eqs. 11 and 14), :class:`RewardModel`, the trajectory format
(:mod:`lerp.data.trajectories`), configs (:func:`resolve`), the registries of tasks, methods and
objectives, and :func:`lerp.pipeline.run_all`.
"""

from lerp.config import Config, resolve
from lerp.data.pairs import make_pairs
from lerp.data.trajectories import Trajectory
from lerp.errors import LerpError
from lerp.rewards.model import RewardModel
from lerp.rewards.objectives import pair_weight, preference_loss

__all__ = ["Config", "LerpError", "RewardModel", "Trajectory", "make_pairs", "pair_weight",
           "preference_loss", "resolve"]
__version__ = "0.2.0"
