"""The Atari family on real frames: preprocessing as stated, and score masks that hide the score.

For each game the same emulator state is rendered twice, once with the score's RAM bytes changed
(addresses from the AtariARI annotations, Anand et al. 2019; Kung Fu Master's and Enduro's found here as
the bytes that change whenever reward arrives and rarely otherwise): the two frames differ, only inside
the masked rows, so the masked inputs are equal."""

import numpy as np
import pytest

pytest.importorskip("ale_py")
pytest.importorskip("cv2")

from lerp.envs.atari import FAMILY, GAMES, MASKS, game_of, make, mask_frames  # noqa: E402

SCORE_RAM = {"Pong": (13, 14), "SpaceInvaders": (102, 104), "Qbert": (89, 90, 91), "Seaquest": (57, 58),
             "MsPacman": (120, 121, 122), "KungFuMaster": (25, 102), "Enduro": (43,)}


def spec(game):
    return FAMILY.tasks[f"ALE/{game}-v5"]


def test_preprocessing_is_as_stated():
    env = make(spec("Pong"))
    obs, info = env.reset(seed=0)
    assert obs.shape == (4, 84, 84) and obs.dtype == np.uint8
    total = 0.0
    rng = np.random.default_rng(0)
    for _ in range(300):
        obs, r, term, trunc, info = env.step(int(rng.integers(env.action_space.n)))
        total += r
        assert not term  # a Pong game lasts longer than 300 agent steps (1200 frames)
    assert info["progress"] == total and total < 0  # the score so far; random play concedes points
    assert env.unwrapped._frameskip == 1 and env.unwrapped.ale.getFloat("repeat_action_probability") == 0.0
    assert game_of("ALE/KungFuMaster-v5") == "KungFuMaster" and set(MASKS) == set(GAMES)


@pytest.mark.parametrize("game", sorted(SCORE_RAM))
def test_frames_that_differ_only_in_the_score_mask_to_the_same_input(game):
    env = make(spec(game))
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(60):  # Enduro: mostly accelerate (FIRE), so that cars are passed
        env.step(1 if game == "Enduro" and rng.random() < 0.8 else int(rng.integers(env.action_space.n)))
    ale = env.unwrapped.ale
    state = ale.cloneState()
    a = env.step(0)[0][-1]
    changed_rows = set()
    for k in range(1, 4):
        ale.restoreState(state)
        for addr in SCORE_RAM[game]:
            ale.setRAM(addr, (0x11 * k + int(ale.getRAM()[addr])) % 0xA0)  # a different (BCD-like) score
        b = env.step(0)[0][-1]
        rows = set(np.flatnonzero((a != b).any(1)).tolist())
        changed_rows |= rows
        np.testing.assert_array_equal(mask_frames(a, game), mask_frames(b, game))
    assert changed_rows, f"{game}: changing the score's RAM changed nothing on screen"
    masked = {r for start, stop in MASKS[game] for r in range(start, stop)}
    assert changed_rows <= masked, f"{game}: score rows {sorted(changed_rows - masked)} are not masked"


def test_mask_frames_zeroes_only_its_rows():
    stack = np.full((2, 4, 84, 84), 7, np.uint8)
    out = mask_frames(stack, "Seaquest")
    assert (out[..., :12, :] == 0).all() and (out[..., 68:, :] == 0).all() and (out[..., 12:68, :] == 7).all()
    assert (stack == 7).all()  # a copy
