"""SB3's PPO against SBX's (the SB3 team's JAX port, jit-compiled updates) on HalfCheetah-v5, same settings.

The quick preset's PPO (8 envs x 256 steps, minibatch 256, 10 epochs, 64x64 MLPs, VecNormalize) on the true
reward, one thread each (JAX pinned to one with XLA_FLAGS), 2048 warm-up steps (the jit) not timed. Prints
steps/s of each and ``ratio: X`` (SBX / SB3). SBX is not a dependency of lerp: run it in an environment with
``pip install sbx-rl`` (results/benchmarks.md: 1.13x on the AVX-512 machine, not adopted).

    python benchmarks/ppo_alternatives.py [--steps 61440]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")

import torch  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import VecNormalize  # noqa: E402


def steps_per_second(which: str, steps: int) -> float:
    env = VecNormalize(make_vec_env("HalfCheetah-v5", n_envs=8, seed=0))
    kw = dict(n_steps=256, batch_size=256, n_epochs=10, learning_rate=3e-4, gamma=0.99, gae_lambda=0.95,
              clip_range=0.2, policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64])), seed=0, verbose=0)
    if which == "sb3":
        from stable_baselines3 import PPO
        model = PPO("MlpPolicy", env, device="cpu", **kw)  # type: ignore[arg-type]
    else:
        from sbx import PPO as SbxPPO  # type: ignore[import-not-found]
        model = SbxPPO("MlpPolicy", env, **kw)
    model.learn(2048)
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=61440)
    args = parser.parse_args()
    torch.set_num_threads(1)
    try:
        import sbx  # type: ignore[import-not-found]  # noqa: F401
    except ImportError:
        raise SystemExit("lerp: error: this benchmark needs SBX: pip install sbx-rl") from None
    sb3 = steps_per_second("sb3", args.steps)
    jax = steps_per_second("sbx", args.steps)
    print(f"SB3 PPO: {sb3:.0f} steps/s")
    print(f"SBX PPO: {jax:.0f} steps/s")
    print(f"ratio: {jax / sb3:.3f}")


if __name__ == "__main__":
    main()
