"""The Atari family: the seven games of the paper's Table 1 through ale-py (ROMs bundled, nothing downloaded).

Semantics, the same for every method: ``ALE/<Game>-v5`` with ``frameskip=1`` and **no sticky actions**
(``repeat_action_probability=0``, as the NoFrameskip-v4 games the D-REX reference and the paper used), the
minimal action set, then gymnasium's ``AtariPreprocessing``: up to 30 no-op starts, frame skip 4 with a max
over the last two frames, 84x84 grayscale; then a stack of the last 4 frames (observations uint8
[4, 84, 84]). The full game is played: a lost life does not end the episode. ``info["progress"]`` is the
game score of the episode so far (the unclipped sum of rewards), which is also the return.

``MASKS`` are the rows of the 84x84 frame that show the score, lives and timers, zeroed in every frame
the reward network sees (:func:`mask_frames`) so that it cannot read the score off the screen. Published
rows (the D-REX reference) for Space Invaders, Pong, Enduro, Q*bert, Seaquest and Ms Pac-Man; Kung Fu Master's
(the top 23 rows: score, timer, lives and both energy bars) read off its frames here. They are checked on
real frames by the tests: the same emulator state with only the score's RAM bytes changed renders
differently only inside the masked rows.
"""

from __future__ import annotations

import re
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding

from lerp.envs.base import TaskFamily, TaskSpec
from lerp.errors import LerpError

GAMES = ("Enduro", "KungFuMaster", "Pong", "Qbert", "Seaquest", "SpaceInvaders", "MsPacman")

MASKS: dict[str, tuple[tuple[int, int], ...]] = {
    "SpaceInvaders": ((0, 10),),
    "Pong": ((0, 10),),
    "Enduro": ((70, 84),),
    "Qbert": ((0, 12),),
    "Seaquest": ((0, 12), (68, 84)),
    "MsPacman": ((69, 84),),
    "KungFuMaster": ((0, 23),),
}
"""Per game, [start, stop) row ranges of the 84x84 frame to zero (score, lives, timers)."""


def game_of(task: str) -> str:
    """``ALE/Pong-v5`` -> ``Pong``."""
    return task.removeprefix("ALE/").split("-")[0]


def mask_frames(obs: np.ndarray, game: str) -> np.ndarray:
    """A copy of frame stacks [..., 84, 84] with the game's score rows zeroed."""
    out = np.array(obs, copy=True)
    for start, stop in MASKS[game]:
        out[..., start:stop, :] = 0
    return out


class ScoreProgress(gym.Wrapper):
    """Adds ``info["progress"]``: the game score of the episode so far."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._score = 0.0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._score = 0.0
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, rew, term, trunc, info = self.env.step(action)
        self._score += float(rew)
        info["progress"] = self._score
        return obs, rew, term, trunc, info


class SoftSeededReset(gym.Wrapper):
    """``reset(seed=s)`` without reloading the ROM after the first one.

    ale-py reloads the game at every seeded reset (about 0.1-0.16 s here, as long as a few hundred agent
    steps) to reseed ALE's own generator, which only sticky actions use, and there are none here. This
    wrapper seeds the environment's numpy generator exactly as ale-py does (what the no-op starts draw
    from) and resets the game in place: the same episode as a fresh seeded reset, frame for frame (tested on
    all seven games, after other episodes in the same environment)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._loaded = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        if seed is None or not self._loaded:
            self._loaded = True
            return self.env.reset(seed=seed, options=options)
        np_seed, _ = np.random.SeedSequence(seed).generate_state(n_words=2)  # as AtariEnv.seed_game
        unwrapped: Any = self.env.unwrapped
        unwrapped._np_random, _ = seeding.np_random(int(np_seed))
        return self.env.reset(options=options)


def raw_env(game: str) -> gym.Env:
    """The game before preprocessing (frameskip 1, no sticky actions, minimal action set)."""
    try:
        import ale_py
    except ImportError:
        raise LerpError("Atari games need ale-py: pip install 'lerp[atari]'") from None
    gym.register_envs(ale_py)
    return gym.make(f"ALE/{game}-v5", frameskip=1, repeat_action_probability=0.0, full_action_space=False)


def rom_id(game: str) -> str:
    """ale-py's ROM name of a game: ``MsPacman`` -> ``ms_pacman``."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", game).lower()


class VectorGames:
    """``n`` games stepped together in ale-py's C++ vector environment (``AtariVectorEnv``, one thread), played
    as :func:`make` plays one: frame skip 4 with a max over the last two frames, 84x84 grayscale, up to 30
    no-op starts, no sticky actions, the minimal action set, full games, unclipped score. The stack of 4 is
    built here as gymnasium's ``FrameStackObservation`` builds it (the reset frame repeated, then sliding by
    one frame), so the frames are those of :func:`make` under the same actions (tested with no-op starts
    off; the no-op count itself is drawn by ALE's generator, seeded by ``reset``'s seed). This is what
    :func:`lerp.data.rollouts.collect` steps on Atari (``benchmarks/atari_rollouts.py``).

    ``start(seed)`` begins a game in every slot (slot k seeded with ``seed + k``, which reloads the ROM: about
    0.16 s a game here); ``reset(k)`` begins the slot's next game from its own generator (a few ms), so a
    slot's games are a function of the seed it started from. ``step`` steps all slots, finished ones
    included (the caller ignores those until it resets them)."""

    def __init__(self, game: str, n: int, noop_max: int = 30) -> None:
        try:
            from ale_py.vector_env import AtariVectorEnv, AutoresetMode
        except ImportError:
            raise LerpError("Atari games need ale-py: pip install 'lerp[atari]'") from None
        self.num = n
        self.env = AtariVectorEnv(rom_id(game), n, num_threads=1, repeat_action_probability=0.0,
                                  full_action_space=False, autoreset_mode=AutoresetMode.NEXT_STEP, img_height=84,
                                  img_width=84, grayscale=True, stack_num=1, frameskip=4, maxpool=True,
                                  noop_max=noop_max, episodic_life=False, reward_clipping=False,
                                  use_fire_reset=False, max_num_frames_per_episode=108_000)
        self.stacks = np.zeros((n, 4, 84, 84), dtype=np.uint8)
        self.score = np.zeros(n)

    def start(self, seed: int) -> np.ndarray:
        """A new game in every slot, slot k seeded with ``seed + k``; their first stacks [n, 4, 84, 84]."""
        obs, _ = self.env.reset(seed=seed)
        self.stacks = np.repeat(obs[:, -1:], 4, axis=1)
        self.score[:] = 0.0
        return self.stacks.copy()

    def reset(self, k: int) -> np.ndarray:
        """The next game in slot ``k`` (from the slot's own generator); its first stack [4, 84, 84]."""
        mask = np.zeros(self.num, dtype=bool)
        mask[k] = True
        obs, _ = self.env.reset(options={"reset_mask": mask})
        self.stacks[k] = obs[k, -1]
        self.score[k] = 0.0
        return self.stacks[k].copy()

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One agent step of every slot: stacks [n, 4, 84, 84], rewards, terminated, truncated, and the score
        of each game so far (``info["progress"]`` of :func:`make`)."""
        obs, rew, term, trunc, _ = self.env.step(np.asarray(actions, dtype=np.int64))
        self.stacks = np.concatenate([self.stacks[:, 1:], obs[:, -1:]], axis=1)
        self.score += rew
        return self.stacks, np.asarray(rew, np.float64), np.asarray(term), np.asarray(trunc), self.score.copy()


def make_games(spec: TaskSpec, n: int) -> VectorGames:
    return VectorGames(game_of(spec.name), n)


def episodic_life(env: gym.Env) -> gym.Env:
    """``env`` whose episode ends at a lost life and whose ``reset`` then goes on with the same game (one no-op
    step), a real reset only after the game is over: Stable-Baselines3's ``EpisodicLifeEnv``, the wrapper the
    reference's PPO trained under (DeepMind's for DQN). ``info["progress"]`` stays the game's score so far."""
    from stable_baselines3.common.atari_wrappers import EpisodicLifeEnv

    return EpisodicLifeEnv(env)


def make(spec: TaskSpec) -> gym.Env:
    return preprocessed(game_of(spec.name))


def preprocessed(game: str, noop_max: int = 30) -> gym.Env:
    """One game as every stage sees it (the module's docstring), with ``info["progress"]``."""
    try:
        import cv2  # noqa: F401 - AtariPreprocessing resizes with OpenCV
    except ImportError:
        raise LerpError("Atari preprocessing needs OpenCV: pip install 'lerp[atari]'") from None
    from gymnasium.wrappers import AtariPreprocessing, FrameStackObservation

    env = AtariPreprocessing(SoftSeededReset(raw_env(game)), noop_max=noop_max, frame_skip=4, screen_size=84,
                             terminal_on_life_loss=False, grayscale_obs=True, scale_obs=False)
    return ScoreProgress(FrameStackObservation(env, 4))


ATARI_PPO: dict[str, Any] = {"n_envs": 8, "n_steps": 128, "batch_size": 256, "n_epochs": 4, "learning_rate": 2.5e-4,
                             "clip_range": 0.1, "ent_coef": 0.01, "net_arch": (), "norm_obs": False,
                             "precision": "auto"}
"""PPO on Atari as the D-REX reference (and RL Zoo): 8 envs x 128 steps, 4 minibatches, 4 epochs, lr 2.5e-4
decayed, clip 0.1, entropy 0.01; the Nature CNN with linear heads; no observation normalisation. In its
gradient steps the CNN runs in bfloat16 where the CPU does it natively, the heads, distribution and losses in
float32 (:class:`lerp.algorithms.ppo.AutocastPPO`; ``benchmarks/ppo_precision.py``). With the heads in bfloat16
too, Pong's CNN died within 51k steps (``results/atari-budget``)."""

CHECKPOINT_SCORE = {"checkpoint_every": 5120, "checkpoint_episodes": 8, "checkpoint_max_steps": 27_000}
"""How the quick and paper presets score the demonstrator's checkpoints: 8 full games (a lost life does not
end one) every 5120 PPO steps. Three games over their first 1000 agent steps (the first quick preset) let Kung
Fu Master demonstrators from 2350 to 5165 through a target of 1500 (``results/atari-quick.md``): a noisy
test, on a game PPO passes within 10k steps."""

ATARI_PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    "smoke": {
        "ppo": {**ATARI_PPO, "n_envs": 2, "n_steps": 128, "batch_size": 128, "n_epochs": 1},
        "demonstrator": {"checkpoint_max_steps": 100},  # the smoke episodes' length (a game of Pong is ~800)
        "demos": {"deterministic": False},
        "bc": {"learning_rate": 1e-4, "batch_size": 32, "weight_decay": 0.0, "max_epochs": 2, "patience": 1},
        "pairs": {"progress_prior": True, "min_eta_gap": 0.05},
        "reward": {"learning_rate": 1e-4, "batch_size": 4, "max_updates": 10, "eval_every": 5},
        "rl": {"reward_norm": "sigmoid-fixed"},
    },
    "quick": {
        "ppo": ATARI_PPO,
        "demonstrator": CHECKPOINT_SCORE,
        "demos": {"episodes": 20, "deterministic": False},
        "bc": {"learning_rate": 1e-4, "batch_size": 32, "weight_decay": 0.0, "max_epochs": 12, "patience": 2,
               "sample": True},
        "rollouts": {"noise_levels": (0.05, 0.25, 0.5, 0.75, 0.95), "episodes_per_level": 10,
                     "heldout_per_level": 2, "max_steps": 2500},
        "pairs": {"pairs_per_member": 2000, "val_pairs": 200, "test_pairs": 300, "snippet_len": 40,
                  "progress_prior": True, "min_eta_gap": 0.05},
        "reward": {"learning_rate": 1e-4, "batch_size": 8, "max_updates": 500, "eval_every": 50, "patience": 3},
        "rl": {"reward_norm": "sigmoid-fixed", "curve_every": 50_000, "curve_episodes": 3},
    },
    "paper": {
        "ppo": ATARI_PPO,
        "demonstrator": CHECKPOINT_SCORE,
        "demos": {"episodes": 20, "deterministic": False},
        "bc": {"learning_rate": 1e-4, "batch_size": 32, "weight_decay": 0.0, "sample": True},
        "rollouts": {"noise_levels": (0.05, 0.25, 0.5, 0.75, 0.95), "episodes_per_level": 20,
                     "heldout_per_level": 3},
        # the D-REX Atari reference's snippet rule: a span of 50-200 steps drawn per pair, every 4th stack of it
        # (13-50 stacks); not measured here (the quick preset's 40 consecutive stacks are: results/atari-quick.md)
        "pairs": {"pairs_per_member": 5000, "snippet_len": 13, "snippet_len_max": 50, "snippet_stride": 4,
                  "progress_prior": True, "min_eta_gap": 0.05},
        "reward": {"learning_rate": 1e-4, "batch_size": 16},
        "rl": {"reward_norm": "sigmoid-fixed", "curve_every": 1_000_000},
        "eval": {"episodes": 30},
    },
}
"""What the Atari family sets per preset on top of the generic presets (``lerp.config``): the reference's
PPO, stochastic demonstrators (20 episodes), BC as the reference's classifier (Adam 1e-4, batch 32), the
paper's noise levels {0.05, 0.25, 0.50, 0.75, 0.95}, 15000 pairs at the paper preset (3 members x 5000)
with the progress prior, the CNN reward trained on minibatches of 16 pairs, and in RL the sigmoid of each
member's output standardised on its training data (``sigmoid-fixed``). D-REX's sigmoid of the raw output was
the preset before: on Kung Fu Master's three quick seeds, with the same rewards, the learner scored 4440, 1770
and 5990 against 4350, 950 and 2730 (results/atari-quick.md)."""


TARGETS: dict[str, float | None] = {"KungFuMaster": 2000.0, "SpaceInvaders": 250.0, "Qbert": 300.0,
                                    "MsPacman": 500.0, "Enduro": 85.0, "Pong": 0.0, "Seaquest": 400.0}
"""Per game, the demonstrator's freeze level: the mean score of a checkpoint (stochastic policy,
:data:`CHECKPOINT_SCORE`: 8 full games) at which PPO on the true score stops, a clearly suboptimal level read off
PPO's checkpoints here (seed 0, 25.6k steps apart, scored over their first 1000 agent steps,
``results/atari-quick.md``): Kung Fu Master scored 2100 at 25.6k steps and 3133 at 154k (PPO keeps climbing: the game
where the method can show its effect soonest); its weak full games last 1200-1900 agent steps and score about 1.3
times their first 1000 steps, hence 2000 here (1500 over the first 1000 steps before). Ms Pac-Man 243-657 over 154k
steps; Space Invaders and Q*bert stayed near random for 200k steps and passed theirs at about 230k and 256k. With the
CNN alone in bfloat16 they plateau at under twice random play's score from about 77k and 51k steps on
(``results/atari-budget``): their quick presets freeze them past the plateau (:data:`SLOW_GAMES`) and confirm their
checkpoints (:data:`CONFIRMED_GAMES`). Seaquest (seed 0, 8 full games a checkpoint every 25.6k steps,
``results/atari-quick.md``): 240 at 25.6k steps, 437 at 51.2k, then a plateau of 280-505 up to 300k (random play
scores about 70, the D-REX reference's demonstrators 524), hence 400. These curves were measured with PPO's heads and
distribution in bfloat16 too, the scope that killed Pong's CNN (``results/atari-budget``), and are not measured
again. Enduro and Pong: their targets are the reference demonstrators' levels (Enduro 85.5, Pong 3.7): 85 and 0;
their quick presets freeze at 10 and -10 (:data:`SLOW_GAMES`)."""


SLOW_GAMES: dict[str, dict[str, Any]] = {
    "Pong": {"target": -10.0, "demonstrator_steps": 1_500_000, "checkpoint_every": 25_600, "rl_steps": 1_500_000},
    "Enduro": {"target": 10.0, "demonstrator_steps": 2_000_000, "checkpoint_every": 25_600, "rl_steps": 2_000_000},
    "Qbert": {"target": 500.0, "demonstrator_steps": 1_000_000, "checkpoint_every": 25_600, "rl_steps": 1_000_000},
    "SpaceInvaders": {"target": 300.0, "demonstrator_steps": 2_000_000, "checkpoint_every": 25_600,
                      "rl_steps": 2_000_000},
}
"""Games whose quick preset is longer than the others' (a demonstrator of at most 300k PPO steps frozen at the game's
:data:`TARGETS` level, checkpoints every 5120 steps, a learner of 500k steps), set from PPO's curve on the true score
here (``results/atari-budget``: seed 0, 2M steps, a checkpoint every 51.2k steps scored over 8 full games).

Pong: random play's -20.8 to -19.8 up to 563k steps, then -19.1 at 614k, -14.1 at 768k, -8.6 at 1.02M, 1.6 at 1.28M
and 17.9 at 2M. Its quick demonstrator is frozen at -10 (a game lost 21-11: ten points above random play, far
below a par player) within 1.5M steps. Enduro: 0 (not one car passed) at every checkpoint to 1.23M steps, 0.8 at
1.28M, 11.0 at 1.64M, 21.2 at 1.79M, then 63-92 from 1.84M to 2M. Its quick demonstrator is frozen at 10 within 2M
steps. The learner starts from random play, so each game's learner gets the demonstrator's budget: the 500k steps
of the other games end before PPO on the true score leaves random play. Checkpoints every 25.6k steps: a game of
either lasts a few thousand agent steps here, and 8 of them every 5120 steps would cost as much as the training.
In PPO steps a quick run of Pong is about 2.5M (4.5 times Kung Fu Master's 0.55M), of Enduro about 3.6M:
at the 400-450 steps/s of PPO here, about 2 and 3 hours, not measured as whole runs yet.

Q*bert: a plateau of 259-331 within the 300k steps of the other games (under random play's 165 plus its margin of
148.8: its random games' scores spread widely), then 494 at 307k steps, 394-397 at 358-409k and 559-628 at
460-614k (the 2M-step run, unfinished). Its quick demonstrator is frozen at 500 within 1M steps, confirmed over 16
more games (:data:`CONFIRMED_GAMES`), and its learner gets 1M steps: about 1.6M PPO steps a run.

Space Invaders: a plateau of 236-284 from 76.8k steps within 300k (mean 260.6 over 10 checkpoints), climbing slowly
after it: 192-361 over the 18 checkpoints from 1.18M steps to 2M (mean 296.9), 7 of them at 300 or more. A
demonstrator of the plateau records demonstrations about one margin above random play (the data checks' margin:
:mod:`lerp.data.quality`): on the Table 1 sweep's seed 0 a checkpoint confirmed at 259.0 over 24 games recorded
demonstrations of 226.5, under random play's 156.0 plus its margin of 101.3; on seed 1 one confirmed at 252.1 recorded
212.8, over random play's 135.0 plus 62.9. So its quick demonstrator is frozen at 300 within 2M steps, confirmed over
16 more games (:data:`CONFIRMED_GAMES`), and its learner gets 2M steps: up to 4M PPO steps a run, as Enduro's."""


CONFIRMED_GAMES: dict[str, int] = {"SpaceInvaders": 16, "Qbert": 16}
"""Games whose quick demonstrator scores a checkpoint that reaches the target over this many more full games before
it freezes (``demonstrator.confirm_episodes``): those whose scores spread so widely over games that one lucky
first score can freeze a policy that plays below the target. Space Invaders (``results/atari-budget``, seed 0):
with a target of 250 and no confirmation, a checkpoint at 15k steps that scored 303 over its 8 games recorded
demonstrations of 172.8, within the margin (47.0) of random play's 144.5; with the confirmation, three checkpoints
whose 8 games scored 254-303 scored 175-231 over their 16 more. Q*bert: its target of 500 is passed early in PPO's
climb from its plateau (:data:`SLOW_GAMES`)."""


def _presets(game: str) -> dict[str, dict[str, dict[str, Any]]]:
    """:data:`ATARI_PRESETS` with the game's own quick settings (:data:`SLOW_GAMES`, :data:`CONFIRMED_GAMES`)."""
    presets = {preset: {section: dict(values) for section, values in sections.items()}
               for preset, sections in ATARI_PRESETS.items()}
    if game in CONFIRMED_GAMES:
        presets["quick"]["demonstrator"]["confirm_episodes"] = CONFIRMED_GAMES[game]
    slow = SLOW_GAMES.get(game, {})
    if "target" in slow:
        presets["quick"]["demonstrator"]["target_return"] = slow["target"]
    if "checkpoint_every" in slow:
        presets["quick"]["demonstrator"]["checkpoint_every"] = slow["checkpoint_every"]
    return presets


def _spec(game: str) -> TaskSpec:
    slow = SLOW_GAMES.get(game, {})
    return TaskSpec(f"ALE/{game}-v5", "atari", ctrl_cost=0.0, demonstrator_target=TARGETS[game],
                    demonstrator_steps={"smoke": 1024, "quick": slow.get("demonstrator_steps", 300_000),
                                        "paper": 10_000_000},
                    rl_steps={"smoke": 1024, "quick": slow.get("rl_steps", 500_000), "paper": 12_500_000},
                    terminates=True, max_steps=27_000, preset_overrides=_presets(game), frame_mask=MASKS[game],
                    note="Atari: ALE v5 without sticky actions, full games (a lost life does not end an episode); "
                         "score and lives masked from the reward network; the demonstrator's checkpoints are "
                         "scored over 8 full games (quick and paper presets).")


FAMILY = TaskFamily(name="atari", tasks={s.name: s for s in map(_spec, GAMES)}, make=make, make_games=make_games,
                    progress_label="game score", progress_is_return=True, image_observations=True,
                    episodic_life=episodic_life)
