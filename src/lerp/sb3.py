"""A run's trained policy as a Stable-Baselines3 policy object, without pickle.

lerp saves PPO's policy as its ``state_dict`` (safetensors) and a JSON file holding the architecture and the
VecNormalize observation statistics it was trained with (:class:`lerp.policies.PPOPolicy`). :func:`load_sb3_policy`
rebuilds it as a :class:`NormalizedActorCriticPolicy`: SB3's ``ActorCriticPolicy`` (the same modules and weights)
that normalises raw observations itself, clipped as VecNormalize did, in float64 as VecNormalize does. So
``policy.predict(obs, deterministic=True)`` on the environment's own observations gives the actions lerp's
``eval`` stage takes (tested), and the policy can be evaluated, or trained on, with no VecNormalize around the
environment (the statistics stay those of the end of training)::

    policy = lerp.load_sb3_policy("runs/hop")
    model = PPO(NormalizedActorCriticPolicy, env, policy_kwargs=policy.policy_kwargs)
    model.policy.load_state_dict(policy.state_dict())
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.type_aliases import PyTorchObs

from lerp.errors import LerpError


class _NormalizedObservations(BasePolicy):
    """Observation normalisation as the first step of SB3's ``BaseModel.extract_features``. It sits after
    ``ActorCriticPolicy`` in :class:`NormalizedActorCriticPolicy`'s method order, where every path to the features
    extractor passes (``forward``, ``evaluate_actions``, ``get_distribution``, ``predict_values`` and
    ``extract_features`` itself): the statistics apply once on each."""

    obs_mean: torch.Tensor | None
    obs_var: torch.Tensor | None
    clip_obs: float
    epsilon: float

    def extract_features(self, obs: PyTorchObs, features_extractor: Any = None) -> Any:
        if self.obs_mean is not None and self.obs_var is not None and isinstance(obs, torch.Tensor):
            x = obs.to(torch.float64)  # VecNormalize's arithmetic (numpy float64); the extractor casts to float32
            obs = ((x - self.obs_mean) / torch.sqrt(self.obs_var + self.epsilon)).clamp(-self.clip_obs, self.clip_obs)
        return super().extract_features(obs, features_extractor)


class NormalizedActorCriticPolicy(ActorCriticPolicy, _NormalizedObservations):
    """SB3's ``ActorCriticPolicy`` with VecNormalize's observation statistics applied inside: it takes raw
    observations. ``obs_mean``/``obs_var`` ``None``: no normalisation (a policy trained without ``norm_obs``). The
    statistics are buffers outside the ``state_dict`` (which stays a plain ``ActorCriticPolicy``'s) and part of the
    constructor's arguments (:attr:`policy_kwargs`)."""

    def __init__(self, *args: Any, obs_mean: Any = None, obs_var: Any = None, clip_obs: float = 10.0,
                 epsilon: float = 1e-8, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if (obs_mean is None) != (obs_var is None):
            raise LerpError("give both obs_mean and obs_var, or neither")
        self.clip_obs, self.epsilon = float(clip_obs), float(epsilon)
        for name, value in (("obs_mean", obs_mean), ("obs_var", obs_var)):
            tensor = None if value is None else torch.as_tensor(np.asarray(value, dtype=np.float64))
            if tensor is not None and tensor.shape != self.observation_space.shape:
                raise LerpError(f"{name} has shape {tuple(tensor.shape)}, the observations "
                                f"{self.observation_space.shape}")
            self.register_buffer(name, tensor, persistent=False)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(self._normalization())
        return data

    def _normalization(self) -> dict[str, Any]:
        as_list = lambda t: None if t is None else t.cpu().numpy().tolist()  # noqa: E731
        return {"obs_mean": as_list(self.obs_mean), "obs_var": as_list(self.obs_var), "clip_obs": self.clip_obs,
                "epsilon": self.epsilon}

    @property
    def policy_kwargs(self) -> dict[str, Any]:
        """What an SB3 algorithm needs to build this policy (``PPO(NormalizedActorCriticPolicy, env,
        policy_kwargs=...)``): the architecture and the observation statistics."""
        return {"net_arch": self.net_arch, "activation_fn": self.activation_fn,
                "features_extractor_class": self.features_extractor_class,
                "features_extractor_kwargs": self.features_extractor_kwargs, **self._normalization()}


def policy_folder(source: str | Path) -> Path:
    """The folder of the learner's policy in a run folder (its method's policy stage), or ``source`` itself where it
    holds a saved PPO policy (``policy.json``: the rl stage's folder, a demonstrator checkpoint)."""
    from lerp.pipeline.method import get_method
    from lerp.pipeline.reading import is_run, read_run

    path = Path(source)
    if path.is_file() and path.name in ("policy.json", "policy.safetensors"):
        path = path.parent
    if (path / "policy.json").is_file():
        return path
    if not is_run(path):
        raise LerpError(f"{path} is neither a run folder nor a policy folder (no policy.json)")
    run, cfg = read_run(path)
    stage = get_method(cfg.method).policy_stage
    if stage in (None, "bc"):
        raise LerpError(f"{path}: method {cfg.method}'s policy is {'BC' if stage else 'uniformly random'}, not a "
                        "PPO policy")
    return run.require(stage)


def load_sb3_policy(source: str | Path, device: str = "cpu") -> NormalizedActorCriticPolicy:
    """A run's trained learner (or a saved PPO policy folder) as an SB3 policy taking raw observations (module
    docstring), in evaluation mode on ``device``."""
    from stable_baselines3.common.torch_layers import NatureCNN

    from lerp.io import read_json
    from lerp.policies import PPOPolicy

    folder = policy_folder(source)
    saved = PPOPolicy.load(folder)
    meta = read_json(folder / "policy.json")
    arch = list(saved.net_arch)
    extractor: dict[str, Any] = ({"features_extractor_class": NatureCNN}
                                 if meta.get("policy_class") == "ActorCriticCnnPolicy" else {})
    plain = saved.policy
    policy = NormalizedActorCriticPolicy(plain.observation_space, plain.action_space, lambda _: 0.0,
                                         net_arch={"pi": arch, "vf": arch}, obs_mean=saved.obs_mean,
                                         obs_var=saved.obs_var, clip_obs=saved.clip_obs, epsilon=saved.epsilon,
                                         **extractor)
    policy.load_state_dict(plain.state_dict())
    return policy.to(device).eval()


__all__ = ["NormalizedActorCriticPolicy", "load_sb3_policy", "policy_folder"]
