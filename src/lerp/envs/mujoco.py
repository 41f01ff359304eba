"""The MuJoCo family: the paper's five locomotion tasks in gymnasium's v5 versions.

Progress is the torso's x displacement since the reset (``qpos[0]``), so a policy that stands still until
the time limit shows as a long episode with about 0 m. Returns of MuJoCo v5 tasks are not directly
comparable with the paper's v2/v3 numbers (Ant-v5 and Humanoid-v5 have other observation sizes, 105 and
348); reports say so.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from lerp.envs.base import TaskFamily, TaskSpec
from lerp.envs.batch import Lean


def torso_x(raw: Any) -> float:
    """The torso's x position of an unwrapped MuJoCo environment: what progress measures."""
    return float(raw.data.qpos[0])


class ProgressInfo(gym.Wrapper):
    """Adds ``info["progress"]``: the torso's x displacement since the last reset."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._x0 = 0.0

    def _x(self) -> float:
        return torso_x(self.env.unwrapped)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._x0 = self._x()
        return obs, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, rew, term, trunc, info = self.env.step(action)
        info["progress"] = self._x() - self._x0
        return obs, rew, term, trunc, info


_QUIET = False


def _quiet_mujoco() -> None:
    """Route MuJoCo's warnings to stderr (its default handler also appends them to ``MUJOCO_LOG.TXT`` in
    the working folder) and drop the deprecation notice about 'settotalmass' in the stock XML files."""
    global _QUIET
    if _QUIET:
        return
    import mujoco

    def warn(msg: str) -> None:
        if "settotalmass" not in msg:
            print(f"MuJoCo warning: {msg}", file=sys.stderr)

    mujoco.set_mju_user_warning(warn)
    _QUIET = True


def make(spec: TaskSpec) -> gym.Env:
    _quiet_mujoco()
    return ProgressInfo(gym.make(spec.name))


# ---- the lean steps: gymnasium's v5 step of each task for a whole batch ----------------------------------
#
# Each environment's ``step`` (``half_cheetah_v5.py``, ``hopper_v5.py``, ...) sets the controls, steps the
# simulator ``frame_skip`` times and computes observation, reward and termination in Python, one environment
# at a time, through four wrappers. Here the simulator is stepped environment by environment (the physics is
# the same call, :func:`_advance`) and the rest is computed for all of them at once, in the same
# floating-point operations, so the numbers are gymnasium's bit for bit (tests/test_env_batch.py).
# ``mj_rnePostConstraint``, which gymnasium calls after every step, is left out for the planar tasks: it
# computes contact forces that their observations do not read and that no later step reads either. Ant-v5 and
# Humanoid-v5 read them, and keep it.

def _advance(raws: Sequence[Any], actions: np.ndarray, contact_forces: bool = False) -> None:
    """Step each environment's simulator as gymnasium's ``do_simulation`` does (with ``contact_forces``, then
    ``mj_rnePostConstraint`` too)."""
    import mujoco

    for raw, a in zip(raws, actions, strict=True):
        raw.data.ctrl[:] = a
        mujoco.mj_step(raw.model, raw.data, nstep=raw.frame_skip)
        if contact_forces:
            mujoco.mj_rnePostConstraint(raw.model, raw.data)


def _simulate(raws: Sequence[Any], actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_advance` for the planar tasks; (x before, x after, qpos, qvel) of all of them."""
    before = np.asarray([raw.data.qpos[0] for raw in raws], dtype=np.float64)
    _advance(raws, actions)
    qpos = np.stack([raw.data.qpos for raw in raws])
    qvel = np.stack([raw.data.qvel for raw in raws])
    return before, qpos[:, 0].copy(), qpos, qvel


_PLANAR_ATTRS = ("_forward_reward_weight", "_ctrl_cost_weight")
_HEALTHY_ATTRS = ("_healthy_reward", "_terminate_when_unhealthy", "_healthy_z_range")


def _fits(*attrs: str, **options: bool) -> Callable[[Any], bool]:
    """The check of :attr:`Lean.fits`: the attributes the step reads exist, x is left out of the observation,
    and ``options`` (e.g. Ant's contact forces in the observation) have the given values."""
    wanted = {"_exclude_current_positions_from_observation": True, **options}

    def fits(raw: Any) -> bool:
        return (all(hasattr(raw, a) for a in attrs) and all(getattr(raw, k, None) == v for k, v in wanted.items())
                and raw.spec is not None and raw.spec.kwargs == {})

    return fits


def _lean(clip_qvel: bool, healthy: Callable[[Any, np.ndarray, np.ndarray], np.ndarray] | None,
          reads: tuple[str, ...] = ()) -> Lean:
    """The lean step of a planar v5 task: observation (qpos without x, qvel clipped to +-10 where the task
    clips it), reward ``w_f * x_velocity [+ healthy_reward * healthy] - w_c * sum(a^2)`` and, with
    ``healthy``, termination when unhealthy (the tasks' defaults, read off the environment: ``reads`` names
    what ``healthy`` reads beside them)."""

    def step(raws: Sequence[Any], actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        raw = raws[0]
        before, after, qpos, qvel = _simulate(raws, actions)
        x_velocity = (after - before) / raw.dt
        velocity = np.clip(qvel, -10, 10) if clip_qvel else qvel
        obs = np.concatenate((qpos[:, 1:], velocity), axis=1)
        forward = raw._forward_reward_weight * x_velocity
        ctrl_cost = raw._ctrl_cost_weight * np.sum(np.square(actions), axis=1)
        if healthy is None:
            return obs, forward - ctrl_cost, np.zeros(len(raws), dtype=bool), after
        ok = healthy(raw, qpos, qvel)
        rew = (forward + ok * raw._healthy_reward) - ctrl_cost
        term = ~ok if raw._terminate_when_unhealthy else np.zeros(len(raws), dtype=bool)
        return obs, rew, term, after

    attrs = (*_PLANAR_ATTRS, *(_HEALTHY_ATTRS if healthy is not None else ()), *reads)
    return Lean(step=step, position=torso_x, fits=_fits(*attrs))


def _upright(raw: Any, qpos: np.ndarray) -> np.ndarray:
    """Hopper's and Walker2d's healthy height and torso angle (``min < z < max``, ``min < angle < max``)."""
    (z_lo, z_hi), (a_lo, a_hi) = raw._healthy_z_range, raw._healthy_angle_range
    z, angle = qpos[:, 1], qpos[:, 2]
    return (z_lo < z) & (z < z_hi) & (a_lo < angle) & (angle < a_hi)


def _hopper_healthy(raw: Any, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    lo, hi = raw._healthy_state_range
    state = np.concatenate((qpos, qvel), axis=1)[:, 2:]
    return np.all(np.logical_and(lo < state, state < hi), axis=1) & _upright(raw, qpos)


def _ant_step(raws: Sequence[Any], actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Ant-v5's step (``ant_v5.py``, its defaults): the torso's xy velocity, the contact forces clipped into
    the observation and the contact cost, healthy while the state is finite and ``min <= z <= max``. Unlike
    the planar tasks it needs ``mj_rnePostConstraint`` (the contact forces ``cfrc_ext``)."""
    raw = raws[0]
    body = raw._main_body
    before = np.stack([r.data.xpos[body, :2].copy() for r in raws])
    _advance(raws, actions, contact_forces=True)
    after = np.stack([r.data.xpos[body, :2] for r in raws])
    qpos = np.stack([r.data.qpos for r in raws])
    qvel = np.stack([r.data.qvel for r in raws])
    lo, hi = raw._contact_force_range
    forces = np.clip(np.stack([r.data.cfrc_ext for r in raws]), lo, hi)  # [N, bodies, 6]
    x_velocity = ((after - before) / raw.dt)[:, 0]
    obs = np.concatenate((qpos[:, 2:], qvel, forces[:, 1:].reshape(len(raws), -1)), axis=1)
    z_lo, z_hi = raw._healthy_z_range
    z = qpos[:, 2]
    ok = (np.isfinite(np.concatenate((qpos, qvel), axis=1)).all(axis=1) & (z_lo <= z) & (z <= z_hi))
    ctrl_cost = raw._ctrl_cost_weight * np.sum(np.square(actions), axis=1)
    contact_cost = raw._contact_cost_weight * np.sum(np.square(forces).reshape(len(raws), -1), axis=1)
    rew = (x_velocity * raw._forward_reward_weight + ok * raw._healthy_reward) - (ctrl_cost + contact_cost)
    term = ~ok if raw._terminate_when_unhealthy else np.zeros(len(raws), dtype=bool)
    return obs, rew, term, qpos[:, 0].copy()


def _humanoid_step(raws: Sequence[Any], actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                      np.ndarray]:
    """Humanoid-v5's step (``humanoid_v5.py``, its defaults): the centre of mass's x velocity (gymnasium's
    ``mass_center``, environment by environment), the body inertias, velocities, actuator and contact forces in
    the observation, the control cost on the controls as the simulator holds them and the clipped contact
    cost, healthy while ``min < z < max``."""
    from gymnasium.envs.mujoco.humanoid_v5 import mass_center

    raw = raws[0]
    n = len(raws)
    before = np.stack([mass_center(r.model, r.data) for r in raws])
    _advance(raws, actions, contact_forces=True)
    after = np.stack([mass_center(r.model, r.data) for r in raws])
    d = [r.data for r in raws]
    qpos = np.stack([x.qpos for x in d])
    cfrc = np.stack([x.cfrc_ext for x in d])
    obs = np.concatenate((qpos[:, 2:], np.stack([x.qvel for x in d]),
                          np.stack([x.cinert[1:] for x in d]).reshape(n, -1),
                          np.stack([x.cvel[1:] for x in d]).reshape(n, -1),
                          np.stack([x.qfrc_actuator[6:] for x in d]), cfrc[:, 1:].reshape(n, -1)), axis=1)
    x_velocity = ((after - before) / raw.dt)[:, 0]
    z_lo, z_hi = raw._healthy_z_range
    ok = (z_lo < qpos[:, 2]) & (qpos[:, 2] < z_hi)
    ctrl_cost = raw._ctrl_cost_weight * np.sum(np.square(np.stack([x.ctrl for x in d])), axis=1)
    lo, hi = raw._contact_cost_range
    contact_cost = np.clip(raw._contact_cost_weight * np.sum(np.square(cfrc).reshape(n, -1), axis=1), lo, hi)
    rew = (raw._forward_reward_weight * x_velocity + ok * raw._healthy_reward) - (ctrl_cost + contact_cost)
    term = ~ok if raw._terminate_when_unhealthy else np.zeros(n, dtype=bool)
    return obs, rew, term, qpos[:, 0].copy()


LEAN = {
    "Humanoid-v5": Lean(step=_humanoid_step, position=torso_x,
                        fits=_fits(*_PLANAR_ATTRS, *_HEALTHY_ATTRS, "_contact_cost_range", "_contact_cost_weight",
                                   _include_cinert_in_observation=True, _include_cvel_in_observation=True,
                                   _include_qfrc_actuator_in_observation=True,
                                   _include_cfrc_ext_in_observation=True)),
    "Ant-v5": Lean(step=_ant_step, position=torso_x,
                   fits=_fits(*_PLANAR_ATTRS, *_HEALTHY_ATTRS, "_main_body", "_contact_force_range",
                              "_contact_cost_weight", _include_cfrc_ext_in_observation=True)),
    "HalfCheetah-v5": _lean(clip_qvel=False, healthy=None),
    "Hopper-v5": _lean(clip_qvel=True, healthy=_hopper_healthy,
                       reads=("_healthy_angle_range", "_healthy_state_range")),
    "Walker2d-v5": _lean(clip_qvel=True, healthy=lambda raw, qpos, qvel: _upright(raw, qpos),
                         reads=("_healthy_angle_range",)),
}


V5_NOTE = ("MuJoCo v5 observations differ from the paper's v2/v3 for this task; returns are not directly "
           "comparable with the paper's.")


def _spec(name: str, ctrl: float, target: float, demo_steps: int, terminates: bool = True, note: str = "",
          quick: dict[str, dict[str, Any]] | None = None) -> TaskSpec:
    # The learner starts from BC where an episode ends at a fall: from a random policy PPO settles in falling
    # early there (Hopper-v5 3 of 9 seeds beat their demonstrations from scratch, 9 of 9 from BC; Walker2d-v5
    # 1 of 9 against 6 of 9), while on HalfCheetah-v5 the BC start was no better (4 of 9 either way; docs/findings.md).
    return TaskSpec(name, "mujoco", ctrl, target, {"smoke": 2048, "quick": demo_steps, "paper": demo_steps},
                    {"smoke": 2048, "quick": 600_000, "paper": 10_000_000}, terminates=terminates, note=note,
                    learner_init="bc" if terminates else "scratch", preset_overrides={"quick": quick or {}})


ANT_QUICK: dict[str, dict[str, Any]] = {
    "reward": {"ignore_obs": "5:13,27:105"},
    "rl": {"learner_log_std": -2.0},
}
"""Ant-v5 at the quick preset: the learned reward reads no joint angles (entries 5-12) and no contact forces
(27-104), and the learner's Gaussian starts at log std -2. With Ant-v5's whole observation the reward pays for
pressing the legs into the ground (contact forces, which Ant-v2/v3 under mujoco-py 2.x read as zeros) and then
for posture, and every learner stands or presses: 0 of 9 seeds beat their demonstrations (-509 +- 226); with
these settings 4 of 9 walk past them (1052 +- 529, paired +1561 [+1216, +1900]), and D-REX's on 6 of 9
(1126 +- 528; results/levers/ant-learner-levers). A mask on what the reward reads, as Atari's frame mask hides
the score."""


FAMILY = TaskFamily(
    name="mujoco",
    tasks={s.name: s for s in [
        _spec("HalfCheetah-v5", 0.1, 500, 400_000, terminates=False),
        _spec("Hopper-v5", 0.001, 700, 400_000),
        _spec("Walker2d-v5", 0.001, 600, 500_000),
        _spec("Ant-v5", 0.001, 1200, 1_000_000, note=V5_NOTE, quick=ANT_QUICK),
        _spec("Humanoid-v5", 0.001, 400, 1_000_000, note=V5_NOTE),
    ]},
    make=make,
    progress_label="forward progress (m)",
    lean=LEAN,
)
