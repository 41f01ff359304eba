"""A decaying pull of the learner's actor toward the policy it was cloned from (kickstarting).

Fine-tuning a cloned actor with PPO can lose the cloned behaviour in the first updates, before the critic knows
anything. Kickstarting (Schmitt et al. 2018, "Kickstarting Deep Reinforcement Learning") adds to the RL loss the
cross-entropy of a teacher's action distribution to the student's, with a weight that decays to zero; DAPG
(Rajeswaran et al. 2018) decays a behaviour-cloning term the same way. Here the teacher is the actor as
:class:`~lerp.algorithms.ppo.ActorInit` left it (BC's mean action, the initial log std), frozen, and PPO's loss
becomes

    L_PPO + w_t * KL(pi_BC(. | s) || pi(. | s)),    w_t = w * max(0, 1 - t / T),

t the steps taken so far, T the decay horizon, s a minibatch of the rollout's states. For diagonal Gaussians with
means mu_B, mu and log stds l_B, l the KL is sum_i [l_i - l_B,i + (exp(2 l_B,i) + (mu_B,i - mu_i)^2) /
(2 exp(2 l_i)) - 1/2] (the cross-entropy minus the teacher's fixed entropy: the same gradient).

SB3's PPO has no place for another loss term, so the term's gradient is added where every PPO gradient step ends:
a pre-hook on the policy's optimiser (``torch.optim.Optimizer.register_step_pre_hook``) backpropagates it onto the
gradients PPO left, on a minibatch of the rollout's states the size of PPO's, and clips the sum to PPO's gradient
norm. Each step's minibatch is drawn from a generator seeded by the run seed, the step count and the step's place
in the update, so a run resumed from a snapshot (which holds the optimiser) draws as an uninterrupted one. The
teacher reads raw observations through the observation statistics it was cloned under (VecNormalize's move as
PPO runs).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.vec_env import VecNormalize


class BCAnchor:
    """The frozen teacher and the weight schedule of the decaying KL toward the cloned actor; :meth:`attach` adds it
    to ``model``'s PPO loss (and sets ``model.bc_anchor`` to it)."""

    def __init__(self, model: Any, venv: VecNormalize, weight: float, steps: int, seed: int) -> None:
        if weight <= 0 or steps <= 0:
            raise ValueError(f"the anchor needs a positive weight and horizon, not {weight} and {steps}")
        self.model, self.venv = model, venv
        self.weight, self.steps, self.seed = weight, steps, seed
        policy = model.policy
        self.features = copy.deepcopy(policy.pi_features_extractor).requires_grad_(False)
        self.actor = copy.deepcopy(policy.mlp_extractor.policy_net).requires_grad_(False)
        self.head = copy.deepcopy(policy.action_net).requires_grad_(False)
        self.log_std = policy.log_std.detach().clone()
        self.space, self.normalize_images = policy.observation_space, policy.normalize_images
        rms: Any = venv.obs_rms
        self.obs_mean = np.array(rms.mean, np.float64) if venv.norm_obs else None
        self.obs_var = np.array(rms.var, np.float64) if venv.norm_obs else None
        self._rollout: tuple[int, torch.Tensor, torch.Tensor] | None = None  # (timesteps, states, teacher means)
        self._step_in_update = 0
        self.history: list[dict[str, float]] = []  # per update: timesteps, weight, mean KL over its steps

    def attach(self) -> BCAnchor:
        self.model.policy.optimizer.register_step_pre_hook(lambda *_: self._add_gradient())
        self.model.bc_anchor = self
        return self

    def weight_at(self, timesteps: int) -> float:
        """w_t: the weight after ``timesteps`` steps (zero from the horizon on)."""
        return self.weight * max(0.0, 1.0 - timesteps / self.steps)

    def teacher_mean(self, obs: np.ndarray) -> torch.Tensor:
        """The teacher's mean action at ``obs``, observations as PPO saw them (normalised by VecNormalize's current
        statistics): taken back to raw ones, then normalised as they were when the actor was cloned."""
        x = obs
        if self.obs_mean is not None and self.obs_var is not None:
            raw: Any = self.venv.unnormalize_obs(obs)
            x = np.clip((raw - self.obs_mean) / np.sqrt(self.obs_var + self.venv.epsilon),
                        -self.venv.clip_obs, self.venv.clip_obs)
        with torch.no_grad():
            t = torch.as_tensor(np.asarray(x, np.float32), device=self.log_std.device)
            features = self.features(preprocess_obs(t, self.space, normalize_images=self.normalize_images))
            return self.head(self.actor(features))

    def kl(self, policy: Any, obs: torch.Tensor, teacher_mean: torch.Tensor) -> torch.Tensor:
        """Mean over ``obs`` of KL(teacher || actor), summed over action dimensions."""
        features = policy.extract_features(obs, policy.pi_features_extractor)
        mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
        log_std, teacher_log_std = policy.log_std, self.log_std.to(obs.device)
        per_dim = (log_std - teacher_log_std
                   + (torch.exp(2 * teacher_log_std) + (teacher_mean - mean) ** 2) / (2 * torch.exp(2 * log_std))
                   - 0.5)
        return per_dim.sum(-1).mean()

    def _add_gradient(self) -> None:
        model = self.model
        policy = model.policy
        w = self.weight_at(model.num_timesteps)
        if w <= 0 or not policy.log_std.requires_grad:  # past the horizon, or the actor held (HoldActor)
            return
        if self._rollout is None or self._rollout[0] != model.num_timesteps:  # the first step of an update
            buffer = model.rollout_buffer
            obs = buffer.observations.reshape(-1, *buffer.obs_shape)
            self._rollout = (model.num_timesteps, torch.as_tensor(obs, dtype=torch.float32, device=policy.device),
                             self.teacher_mean(obs).to(policy.device))
            self._step_in_update = 0
            self.history.append({"timesteps": model.num_timesteps, "weight": w, "kl": 0.0, "steps": 0})
        _, states, teacher = self._rollout
        rng = np.random.default_rng([self.seed, model.num_timesteps, self._step_in_update])
        self._step_in_update += 1
        idx = torch.as_tensor(rng.integers(0, len(states), size=min(model.batch_size, len(states))),
                              device=states.device)
        with torch.enable_grad():
            loss = self.kl(policy, states[idx], teacher[idx])
            (w * loss).backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), model.max_grad_norm)
        model.logger.record_mean("train/bc_anchor_kl", float(loss.detach()))
        last = self.history[-1]
        last["kl"] += (float(loss.detach()) - last["kl"]) / (last["steps"] + 1)
        last["steps"] += 1
