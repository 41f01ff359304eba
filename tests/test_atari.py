"""The Atari family on real frames: preprocessing as stated, and score masks that hide the score.

For each game the same emulator state is rendered twice, once with the score's RAM bytes changed
(addresses from the AtariARI annotations, Anand et al. 2019; Kung Fu Master's and Enduro's found here as
the bytes that change whenever reward arrives and rarely otherwise): the two frames differ, only inside
the masked rows, so the masked inputs are equal."""

import numpy as np
import pytest

pytest.importorskip("ale_py")
pytest.importorskip("cv2")

import torch  # noqa: E402

from lerp.envs.atari import FAMILY, GAMES, MASKS, VectorGames, game_of, make, mask_frames, preprocessed  # noqa: E402
from lerp.rewards.model import RewardModel  # noqa: E402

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
    stack_a = env.step(0)[0]
    a = stack_a[-1]
    # the reward network of this game (untrained: any function of the unmasked pixels would do)
    torch.manual_seed(0)
    model = RewardModel(stack_a.shape, env.action_space.n, ensemble=1, frame_mask=spec(game).frame_mask)
    changed_rows = set()
    for k in range(1, 4):
        ale.restoreState(state)
        for addr in SCORE_RAM[game]:
            ale.setRAM(addr, (0x11 * k + int(ale.getRAM()[addr])) % 0xA0)  # a different (BCD-like) score
        stack_b = env.step(0)[0]
        b = stack_b[-1]
        rows = set(np.flatnonzero((a != b).any(1)).tolist())
        changed_rows |= rows
        np.testing.assert_array_equal(mask_frames(a, game), mask_frames(b, game))
        # (the env's frame stack is not part of the emulator state: compare stacks of the one frame)
        assert model.predict(np.stack([a] * 4)[None])[0] == model.predict(np.stack([b] * 4)[None])[0]
    assert changed_rows, f"{game}: changing the score's RAM changed nothing on screen"
    masked = {r for start, stop in MASKS[game] for r in range(start, stop)}
    assert changed_rows <= masked, f"{game}: score rows {sorted(changed_rows - masked)} are not masked"


def test_mask_frames_zeroes_only_its_rows():
    stack = np.full((2, 4, 84, 84), 7, np.uint8)
    out = mask_frames(stack, "Seaquest")
    assert (out[..., :12, :] == 0).all() and (out[..., 68:, :] == 0).all() and (out[..., 12:68, :] == 7).all()
    assert (stack == 7).all()  # a copy


def test_the_reward_model_of_image_stacks_masks_scales_and_reloads(tmp_path):
    """A CNN reward on uint8 stacks: the masked rows never change its output, other pixels do, and the
    saved model predicts the same after loading (through the public ``RewardModel.load(...).predict``)."""
    torch.manual_seed(0)
    model = RewardModel((4, 84, 84), 6, ensemble=2, frame_mask=((0, 10), (70, 84)))
    rng = np.random.default_rng(0)
    obs = rng.integers(0, 256, size=(5, 4, 84, 84), dtype=np.uint8)
    score = obs.copy()
    score[:, :, :10] = 0
    score[:, :, 70:] = 255
    np.testing.assert_array_equal(model.predict(obs), model.predict(score))
    other = obs.copy()
    other[:, :, 40:44] = 255 - other[:, :, 40:44]
    assert not np.allclose(model.predict(obs), model.predict(other))
    model.save(tmp_path)
    again = RewardModel.load(tmp_path)
    assert again.is_image and again.frame_mask == ((0, 10), (70, 84))
    np.testing.assert_allclose(again.predict(obs), model.predict(obs), rtol=1e-6)
    with pytest.raises(Exception, match="shape"):
        again.predict(obs[:, :3])
    # the RL hot path evaluates a CNN in the arithmetic it was trained in
    from lerp.rewards.model import fast_ensemble

    np.testing.assert_allclose(fast_ensemble(again)(obs), again.predict_members(obs), rtol=1e-5, atol=1e-6)
    import lerp.rewards.model as reward_model

    chunk, reward_model.IMAGE_CHUNK = reward_model.IMAGE_CHUNK, 2  # long inputs go through in chunks
    try:
        np.testing.assert_allclose(fast_ensemble(again)(obs), again.predict_members(obs), rtol=1e-5, atol=1e-6)
    finally:
        reward_model.IMAGE_CHUNK = chunk
    again.meta["precision"] = "bfloat16"
    fast = fast_ensemble(again)(obs)
    assert fast.dtype == np.float32 and not np.array_equal(fast, again.predict_members(obs))
    np.testing.assert_allclose(fast, again.predict_members(obs), rtol=0.05, atol=0.01)


@pytest.mark.parametrize("dtype", [torch.uint8, torch.float32])
def test_image_stacks_are_scaled_once_in_place_to_the_numbers_of_the_written_out_arithmetic(dtype):
    """The reward's members read stacks scaled as ``(x - mean) / std * keep``; the model scales each batch once, in
    place on its own copy, for every member: the same outputs bit for bit, and the caller's stacks untouched (a
    float32 input too, which ``.float()`` would not have copied)."""
    torch.manual_seed(0)
    model = RewardModel((4, 84, 84), 6, ensemble=3, frame_mask=((0, 10),))
    x = torch.randint(0, 256, (6, 4, 84, 84), dtype=torch.uint8).to(dtype)
    before = x.clone()
    with torch.no_grad():
        by_hand = (x.float() - model.in_mean) / model.in_std * model.pixel_keep
        assert torch.equal(model.scaled_images(x), by_hand)
        expected = torch.stack([member(by_hand).reshape(-1) for member in model.members])
        assert torch.equal(model(x), expected)
        assert torch.equal(model.member_forward(x, 1), expected[1])
    assert torch.equal(x, before)


@pytest.mark.parametrize("name,members", [("drex", 3), ("drex", 1), ("nature", 2)])
def test_fused_cnns_compute_what_their_members_compute_one_by_one(name, members):
    """The RL hot path's fused ensemble: the same outputs as each member's own forward pass, member by
    member (a member's output does not depend on the other members' weights)."""
    from lerp.nets.cnn import CNNS, FusedCNNs

    torch.manual_seed(0)
    nets = [CNNS[name](4, 2).eval() for _ in range(members)]
    x = torch.rand(5, 4, 84, 84)
    fused = FusedCNNs(nets).eval()
    with torch.no_grad():
        out = fused(x)
        want = torch.stack([net(x) for net in nets])
        assert out.shape == (members, 5, 2)
        torch.testing.assert_close(out, want, rtol=1e-5, atol=1e-6)
        if members > 1:  # members differ, so a mix-up of their channels would show
            assert not torch.allclose(want[0], want[1])
            nets[1].features[0].weight.mul_(2.0)
            torch.testing.assert_close(FusedCNNs(nets)(x)[0], out[0], rtol=1e-5, atol=1e-6)


def test_pong_runs_every_stage_at_the_smoke_preset(tmp_path):
    """``lerp run`` on an Atari game: the demonstrator, BC (the Nature CNN), noise rollouts, pairs, the CNN
    reward with the score mask, PPO with the CNN policy on it, evaluation on the true score."""
    import json

    from lerp.cli import main

    out = tmp_path / "pong"
    assert main(["run", "--task", "ALE/Pong-v5", "--preset", "smoke", "--seed", "0", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["rl"]["episodes"] == 2 and report["progress_label"] == "game score"
    assert report["learner"]["policy"] == "CnnPolicy"
    assert report["demos"]["mean"] == report["demos"]["mean_progress"]  # the score is the return
    meta = json.loads((out / "reward" / "model.json").read_text())
    assert meta["network"] == "drex-cnn" and meta["frame_mask"] == [[0, 10]]
    policy = json.loads((out / "rl" / "policy.json").read_text())
    assert policy["policy_class"] == "ActorCriticCnnPolicy" and policy["obs_mean"] is None
    bc = json.loads((out / "bc" / "policy.json").read_text())
    assert bc["obs_std"] == [255.0]
    assert json.loads((out / "bc" / "training.json").read_text())["loss"] == "cross-entropy"


@pytest.mark.slow
@pytest.mark.parametrize("game", GAMES)
def test_every_game_runs_at_the_smoke_preset(tmp_path, game):
    from lerp.cli import main

    assert main(["run", "--task", f"ALE/{game}-v5", "--preset", "smoke", "--seed", "1",
                 "--out", str(tmp_path / game)]) == 0
    assert (tmp_path / game / "report.json").exists()


@pytest.mark.slow  # minutes on a 2-core AVX2 machine
def test_gail_airl_and_giril_run_on_frames_and_ssrr_is_refused_up_front(tmp_path):
    """The baselines on an Atari game: GAIL's and AIRL's state-only CNN discriminators with the score masked
    (and AIRL's CNN potential), GIRIL's convolutional VAE; SSRR, whose regression reward is an MLP here, is
    refused before anything runs."""
    import json

    from lerp.cli import main

    base = tmp_path / "lerp"
    assert main(["run", "--task", "ALE/Pong-v5", "--preset", "smoke", "--out", str(base), "--until", "pairs"]) == 0
    for method in ("gail", "airl"):
        out = tmp_path / method
        assert main(["run", "--task", "ALE/Pong-v5", "--method", method, "--preset", "smoke", "--out", str(out),
                     "--reuse", str(base)]) == 0
        meta = json.loads((out / method / "model.json").read_text())
        assert meta["network"] == "drex-cnn" and meta["frame_mask"] == [[0, 10]] and not meta["use_actions"]
        assert json.loads((out / "report.json").read_text())["rl"]["episodes"] == 2
    assert (tmp_path / "airl" / "airl" / "potential.safetensors").exists()
    out = tmp_path / "giril"
    assert main(["run", "--task", "ALE/Pong-v5", "--method", "giril", "--preset", "smoke", "--out", str(out),
                 "--reuse", str(base)]) == 0
    meta = json.loads((out / "giril" / "cvae.json").read_text())
    assert meta["network"] == "frame-cvae" and meta["frame_mask"] == [[0, 10]]
    assert main(["run", "--task", "ALE/Pong-v5", "--method", "ssrr", "--preset", "smoke",
                 "--out", str(tmp_path / "ssrr")]) == 2
    assert not (tmp_path / "ssrr").exists()


def test_giril_on_frames_is_more_surprised_by_frames_unlike_the_demonstrations():
    from lerp.rewards.giril import train_cvae

    rng = np.random.default_rng(0)
    frames = np.zeros((200, 4, 84, 84), np.uint8)
    frames[:, :, 40:50, 30:60] = 200  # a still scene
    acts = rng.integers(0, 3, size=200)
    space = FAMILY.tasks["ALE/Pong-v5"]  # only for the action space below
    from gymnasium import spaces as gspaces

    model, _ = train_cvae(frames, acts, frames, gspaces.Discrete(3), (), updates=60, batch_size=16,
                          learning_rate=1e-3, kl_weight=1.0, action_weight=1.0, seed=0, show_progress=False,
                          frame_mask=space.frame_mask)
    feats = np.eye(3, dtype=np.float32)[acts[:20]]
    unlike = rng.integers(0, 256, size=(20, 4, 84, 84), dtype=np.uint8)
    surprise = model.intrinsic(frames[:20], feats, unlike).mean()
    assert surprise > 3 * model.intrinsic(frames[:20], feats, frames[:20]).mean()


@pytest.mark.parametrize("game", GAMES)
def test_a_seeded_reset_without_reloading_the_rom_replays_the_same_episode(game):
    """SoftSeededReset: after other episodes in the same environment, reset(seed=7) gives frame for frame
    the episode of a fresh environment's reset(seed=7) (the same no-op start, the same game)."""
    def episode(env, seed):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        out = [obs]
        for _ in range(200):
            obs, _, term, _, _ = env.step(int(rng.integers(env.action_space.n)))
            out.append(obs)
            if term:
                break
        return np.array(out)

    fresh = episode(make(spec(game)), 7)
    used = make(spec(game))
    episode(used, 3)
    episode(used, 5)
    np.testing.assert_array_equal(episode(used, 7), fresh)


@pytest.mark.slow
def test_every_method_that_takes_frames_runs_on_pong_at_the_smoke_preset(tmp_path):
    import json

    from lerp.cli import main
    from lerp.methods import methods

    base = tmp_path / "base"
    assert main(["run", "--task", "ALE/Pong-v5", "--preset", "smoke", "--out", str(base), "--until", "pairs"]) == 0
    for name, m in methods().items():
        out = tmp_path / name
        rc = main(["run", "--task", "ALE/Pong-v5", "--method", name, "--preset", "smoke", "--out", str(out),
                   "--reuse", str(base)])
        assert rc == (2 if m.vector_only else 0), name
        if not m.vector_only:
            assert json.loads((out / "report.json").read_text())["rl"]["episodes"] == 2, name


@pytest.mark.parametrize("game", GAMES)
def test_the_vector_games_play_frame_for_frame_as_the_python_wrappers(game):
    """VectorGames (ale-py's C++ vector environment, what collect steps on Atari) against ``make``'s
    gymnasium wrappers, both without no-op starts so the same actions give the same game: every stack,
    reward, end and score is equal, in the first game of a slot and in the next one after a reset."""
    env, games = preprocessed(game, noop_max=0), VectorGames(game, 2, noop_max=0)
    first = games.start(seed=11)
    for episode in range(2):
        obs, _ = env.reset(seed=11)
        got = first[1] if episode == 0 else games.reset(1)
        np.testing.assert_array_equal(got, obs)
        rng = np.random.default_rng(episode)
        for _ in range(2000):
            a = int(rng.integers(env.action_space.n))
            obs, rew, term, trunc, info = env.step(a)
            stacks, rews, terms, truncs, progress = games.step(np.array([0, a]))
            np.testing.assert_array_equal(stacks[1], obs)
            assert (rews[1], terms[1], truncs[1], progress[1]) == (rew, term, trunc, info["progress"])
            if term:
                break


def test_collect_on_atari_is_a_function_of_its_arguments():
    """Through the vector games: the same call gives the same episodes (after other calls on the same slots),
    episodes keep their noise labels in order, and another seed gives other episodes."""
    from lerp.data.rollouts import collect
    from lerp.policies import RandomPolicy

    task = "ALE/Pong-v5"
    policy = RandomPolicy(make(spec("Pong")).action_space)
    etas = [0.0, 0.0, 1.0, 1.0, 0.5, 0.5]

    def run(seed):
        return collect(task, policy, 6, seed, max_steps=60, eta=etas, batch=4, noise=True)

    a = run(3)
    run(4)
    b = run(3)
    assert [t.eta for t in a] == etas
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.obs, y.obs)
        np.testing.assert_array_equal(x.acts, y.acts)
        assert len(x) == 60 and x.obs.shape == (61, 4, 84, 84)
    assert not np.array_equal(a[0].obs, run(5)[0].obs)


def test_collect_on_atari_stores_the_stacks_its_policy_acted_on():
    """The vector path keeps each episode as its frames (the stacks are trusted to slide, not checked) and
    gives the policy the live slots' latest stacks: every stack a policy was shown is the one stored at that
    step of that episode, through slots that finish and start their next episode."""
    from lerp.data.rollouts import collect
    from lerp.policies import RandomPolicy

    class Recording(RandomPolicy):
        def act(self, obs, rng):
            seen.append(obs.copy())
            return super().act(obs, rng)

    seen: list[np.ndarray] = []
    policy = Recording(make(spec("Pong")).action_space)
    trajs = collect("ALE/Pong-v5", policy, 5, 0, max_steps=40, batch=3, noise=False)
    # replay the slot schedule: episodes 0-2 start in slots 0-2; a slot that ends starts the next episode
    step_of = {i: 0 for i in range(3)}
    slot_episode = [0, 1, 2]
    nxt = 3
    for batch in seen:
        live = [k for k in range(3) if slot_episode[k] >= 0]
        assert len(batch) == len(live)
        for row, k in enumerate(live):
            i = slot_episode[k]
            np.testing.assert_array_equal(batch[row], trajs[i].obs[step_of[i]])
            step_of[i] += 1
            if step_of[i] == len(trajs[i]):
                slot_episode[k] = nxt if nxt < 5 else -1
                if nxt < 5:
                    step_of[nxt] = 0
                nxt += 1
    assert all(step_of[i] == len(trajs[i]) for i in range(5))


def test_a_cnn_policy_is_saved_with_its_shared_cnn_once_and_loads_back_exactly(tmp_path):
    """SB3's CNN policy names its one CNN three times (``features_extractor``, ``pi_`` and ``vf_features_extractor``):
    a checkpoint and a snapshot store it once and load every name back, bit for bit; a checkpoint written with the
    three copies (as lerp 0.2.0 did) loads too; and the frame space's bounds are one number each in the JSON."""
    import json

    from safetensors.torch import load_file, save_file

    from lerp.algorithms import snapshot
    from lerp.algorithms.ppo import make_ppo, make_venv
    from lerp.config import PPOConfig
    from lerp.policies import PPOPolicy

    cfg = PPOConfig(n_envs=1, n_steps=32, batch_size=32, n_epochs=1, net_arch=(), norm_obs=False)
    ppo = make_ppo(cfg, make_venv("ALE/Pong-v5", cfg, seed=0), seed=0, tensorboard=None)
    state = ppo.policy.state_dict()
    assert torch.equal(state["pi_features_extractor.cnn.0.weight"], state["features_extractor.cnn.0.weight"])
    PPOPolicy.save_from(tmp_path / "ckpt", ppo, ppo.get_env(), ())
    stored = load_file(str(tmp_path / "ckpt" / "policy.safetensors"))
    assert not any(k.startswith(("pi_features", "vf_features")) for k in stored)
    naive = sum(v.numel() for v in state.values())
    assert sum(v.numel() for v in stored.values()) < naive / 2.5
    meta = json.loads((tmp_path / "ckpt" / "policy.json").read_text())
    assert meta["obs_space"]["low"] == 0.0 and meta["obs_space"]["high"] == 255.0
    loaded = PPOPolicy.load(tmp_path / "ckpt").policy.state_dict()
    assert loaded.keys() == state.keys() and all(torch.equal(loaded[k], v) for k, v in state.items())
    # the older layout: every name stored, no aliases in the JSON
    save_file({k: v.clone() for k, v in state.items()}, str(tmp_path / "ckpt" / "policy.safetensors"))
    del meta["aliases"]
    (tmp_path / "ckpt" / "policy.json").write_text(json.dumps(meta))
    loaded = PPOPolicy.load(tmp_path / "ckpt").policy.state_dict()
    assert all(torch.equal(loaded[k], v) for k, v in state.items())
    # a snapshot: the CNN once, every name back in a fresh model
    snapshot.save(tmp_path / "snap", ppo, ppo.get_env(), "fp", {}, [])
    weights = load_file(str(tmp_path / "snap" / "weights.safetensors"))
    assert "policy.features_extractor.cnn.0.weight" in weights
    assert not any(k.startswith(("policy.pi_features", "policy.vf_features")) for k in weights)
    other = make_ppo(cfg, make_venv("ALE/Pong-v5", cfg, seed=1), seed=1, tensorboard=None)
    snapshot.load(tmp_path / "snap", other, other.get_env())
    assert all(torch.equal(other.policy.state_dict()[k], v) for k, v in state.items())
    assert other.policy.pi_features_extractor is other.policy.features_extractor  # still one module


def test_a_slow_game_has_its_own_quick_budget_and_the_others_keep_theirs():
    """Pong's, Enduro's, Q*bert's and Space Invaders' quick presets (``SLOW_GAMES``): a longer demonstrator frozen at
    its own level, checkpoints further apart, a longer learner; their paper presets and every other game's quick
    preset are the family's."""
    from lerp.config import resolve
    from lerp.envs.atari import SLOW_GAMES, TARGETS

    assert set(SLOW_GAMES) == {"Pong", "Enduro", "Qbert", "SpaceInvaders"}
    for game, slow in SLOW_GAMES.items():
        quick = resolve(f"ALE/{game}-v5", "quick")
        assert (quick.demonstrator.steps, quick.demonstrator.target_return, quick.demonstrator.checkpoint_every,
                quick.rl.steps) == (slow["demonstrator_steps"], slow["target"], slow["checkpoint_every"],
                                    slow["rl_steps"])
        paper = resolve(f"ALE/{game}-v5", "paper")
        assert paper.demonstrator.target_return == TARGETS[game] and paper.demonstrator.checkpoint_every == 5120
    kfm = resolve("ALE/KungFuMaster-v5", "quick")
    assert (kfm.demonstrator.steps, kfm.demonstrator.target_return, kfm.demonstrator.checkpoint_every,
            kfm.rl.steps, kfm.demonstrator.confirm_episodes) == (300_000, TARGETS["KungFuMaster"], 5120, 500_000, 0)


def test_a_confirmed_game_scores_a_checkpoint_again_at_the_quick_preset_only():
    """``CONFIRMED_GAMES``: Space Invaders' quick demonstrator confirms a checkpoint reaching its target; its paper
    preset and the other games' quick presets do not (their stages' fingerprints are unchanged)."""
    from lerp.config import fingerprint_view, resolve
    from lerp.envs.atari import CONFIRMED_GAMES

    assert CONFIRMED_GAMES == {"SpaceInvaders": 16, "Qbert": 16}
    si = resolve("ALE/SpaceInvaders-v5", "quick").demonstrator
    assert si.confirm_episodes == 16 and fingerprint_view(si)["confirm_episodes"] == 16
    assert resolve("ALE/SpaceInvaders-v5", "paper").demonstrator.confirm_episodes == 0
    kfm = resolve("ALE/KungFuMaster-v5", "quick").demonstrator
    assert "confirm_episodes" not in fingerprint_view(kfm)


def _si_smoke_run(monkeypatch, out, setting, *args):
    """``lerp run`` at the smoke preset on Space Invaders with ``args``, spying on ``make_venv``: the value of its
    keyword ``setting`` in each PPO's call, in order."""
    import lerp.algorithms.ppo as ppo_module
    from lerp.cli import main

    seen: list = []
    real = ppo_module.make_venv
    monkeypatch.setattr(ppo_module, "make_venv", lambda *a, **k: seen.append(k[setting]) or real(*a, **k))
    assert main(["run", "--task", "ALE/SpaceInvaders-v5", "--preset", "smoke", *args, "--out", str(out)]) == 0
    return seen


def test_episodic_life_ends_a_training_episode_at_a_lost_life_and_the_game_goes_on(tmp_path, monkeypatch, capsys):
    """``demonstrator.episodic_life``: PPO's training environments end an episode at each lost life and the next
    reset goes on with the same game (a life fewer, the score kept), a new game only after a game over; the
    demonstrator stage trains on such environments; a task without lives refuses the option with one line."""
    import json

    from lerp.algorithms.ppo import make_venv
    from lerp.cli import main
    from lerp.config import PPOConfig

    venv = make_venv("ALE/SpaceInvaders-v5", PPOConfig(n_envs=1, norm_obs=False), 0, episodic_life=True)
    venv.reset()
    ale = venv.venv.venv.envs[0].unwrapped.ale
    rng = np.random.default_rng(0)
    lives, score, kinds = ale.lives(), 0.0, []
    for _ in range(4000):
        _, _, done, info = venv.step(rng.integers(0, 6, size=1))
        if done[0]:
            now, progress = ale.lives(), info[0]["progress"]
            if now == lives - 1:  # a lost life: the same game goes on, its score kept
                assert progress >= score
                kinds.append("life")
            else:  # game over: a new game with every life
                assert lives == 1 and now == 3
                kinds.append("game")
            lives, score = now, progress
        if "game" in kinds and kinds.count("life") >= 3:
            break
    assert kinds[:3] == ["life", "life", "game"] and kinds.count("life") >= 3, kinds
    venv.close()

    out = tmp_path / "si"
    seen = _si_smoke_run(monkeypatch, out, "episodic_life", "--until", "demonstrator", "--episodic-life", "true")
    assert seen == [True]
    assert json.loads((out / "config.json").read_text())["demonstrator"]["episodic_life"] is True

    capsys.readouterr()
    assert main(["run", "--task", "Hopper-v5", "--preset", "smoke", "--episodic-life", "true",
                 "--out", str(tmp_path / "hopper")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lerp: error: demonstrator.episodic_life") and "no lives" in err[0]


def test_clip_reward_trains_the_demonstrator_on_the_sign_of_the_score(tmp_path, monkeypatch):
    """``demonstrator.clip_reward``: PPO's rewards are the sign of each step's true reward (Space Invaders pays 5
    to 30 an alien) while ``info`` keeps the true reward and the episode's true return; the demonstrator stage
    trains on such environments, and the setting enters the stage's fingerprint only when on."""
    import json

    from lerp.algorithms.ppo import make_venv
    from lerp.config import PPOConfig, fingerprint_view, resolve

    venv = make_venv("ALE/SpaceInvaders-v5", PPOConfig(n_envs=2, norm_obs=False, norm_reward=False), 0,
                     clip_reward=True)
    venv.reset()
    rng = np.random.default_rng(0)
    seen, true_sum, ppo_sum, ended = [], np.zeros(2), np.zeros(2), []
    for _ in range(3000):
        _, rews, dones, infos = venv.step(rng.integers(0, 6, size=2))
        true = np.array([info["true_reward"] for info in infos])
        assert np.array_equal(rews, np.sign(true)), (rews, true)
        seen.extend(true[true != 0])
        true_sum += true
        ppo_sum += rews
        for k in np.flatnonzero(dones):
            ended.append((infos[k]["episode"]["true_r"], true_sum[k], infos[k]["episode"]["r"], ppo_sum[k]))
            true_sum[k] = ppo_sum[k] = 0
        if ended:
            break
    venv.close()
    assert max(seen) > 1  # the score itself, not already clipped
    true_r, true_total, ppo_r, ppo_total = ended[0]
    assert true_r == true_total > ppo_r == ppo_total > 0

    out = tmp_path / "si"
    assert _si_smoke_run(monkeypatch, out, "clip_reward", "--until", "demonstrator", "--clip-reward", "true") == [True]
    assert json.loads((out / "config.json").read_text())["demonstrator"]["clip_reward"] is True
    assert "clip_reward" not in fingerprint_view(resolve("ALE/SpaceInvaders-v5", "quick").demonstrator)


def test_the_learner_ends_its_training_episodes_at_a_lost_life_on_request(tmp_path, monkeypatch, capsys):
    """``rl.learner_episodic_life``: the learner's PPO trains on environments that end an episode at a lost life
    (the demonstrator's do not), its learning curve and evaluation still full games; the setting is in the rl
    stage's fingerprint only when on (a run without it keeps its fingerprint); a task without lives refuses it."""
    import json

    from lerp.cli import main
    from lerp.config import resolve
    from lerp.pipeline.registry import get_stage
    from lerp.pipeline.stage import RunOptions

    out = tmp_path / "si"
    # the demonstrator's PPO, then the learner's
    assert _si_smoke_run(monkeypatch, out, "episodic_life", "--learner-episodic-life", "true") == [False, True]
    assert json.loads((out / "rl" / "config.json").read_text())["config"]["rl"]["learner_episodic_life"] is True
    report = json.loads((out / "report.json").read_text())
    assert report["rl"]["mean_length"] > 0 and report["curve"]
    cfg = resolve("ALE/SpaceInvaders-v5", "smoke")
    on = resolve("ALE/SpaceInvaders-v5", "smoke", overrides={"rl": {"learner_episodic_life": True}})
    assert "learner_episodic_life" not in get_stage("rl").record(cfg, RunOptions())[0]["rl"]
    assert get_stage("rl").record(on, RunOptions())[0]["rl"]["learner_episodic_life"] is True
    capsys.readouterr()
    assert main(["run", "--task", "Hopper-v5", "--preset", "smoke", "--learner-episodic-life", "true",
                 "--out", str(tmp_path / "hopper")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lerp: error: rl.learner_episodic_life") and "no lives" in err[0]
