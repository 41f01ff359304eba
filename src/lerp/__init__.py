"""lerp: learning noise-induced reward functions from suboptimal demonstrations.

Public API: :func:`preference_loss` (eqs. 11 and 14), :class:`RewardModel`, the trajectory format
(:mod:`lerp.trajectories`), configs (:func:`resolve`) and one function per pipeline stage
(:mod:`lerp.pipeline`).
"""

from lerp.config import Config, resolve
from lerp.errors import LerpError
from lerp.preferences import make_pairs, pair_weight, preference_loss
from lerp.reward import RewardModel
from lerp.trajectories import Trajectory

__all__ = ["Config", "LerpError", "RewardModel", "Trajectory", "make_pairs", "pair_weight",
           "preference_loss", "resolve"]
__version__ = "0.1.0"
