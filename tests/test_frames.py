"""Frame stacks stored as their frames: the same observations back, a quarter of the bytes, and a fallback
that never changes data that is not a sliding window."""

import numpy as np
import pytest

from lerp.data import trajectories as tj
from lerp.data.frames import ObsBuffer, stack, unstack
from lerp.data.trajectories import Trajectory
from lerp.rewards.training import SnippetIndex


def episode(rng, steps, k=4, hw=(6, 5)):
    """A frame-stacked episode as the Atari wrappers produce it (the reset stack repeats the first frame)."""
    frames = rng.integers(0, 256, size=(steps + 1, *hw), dtype=np.uint8)
    frames = np.concatenate([np.repeat(frames[:1], k - 1, axis=0), frames])
    return np.stack([frames[t:t + k] for t in range(steps + 1)])


def test_stacks_round_trip_through_their_frames():
    obs = episode(np.random.default_rng(0), 9)
    frames = unstack(obs)
    assert frames is not None and frames.shape == (13, 6, 5)
    back = stack(frames, 4)
    np.testing.assert_array_equal(back, obs)
    assert not back.flags.writeable and np.shares_memory(back, frames)
    broken = obs.copy()
    broken[5, 0, 0, 0] ^= 1  # no longer a sliding window: refused, not "fixed"
    assert unstack(broken) is None
    assert unstack(obs.astype(np.float32)) is None


def test_obs_buffer_keeps_frames_and_falls_back_to_whole_stacks():
    obs = episode(np.random.default_rng(1), 7)
    buf = ObsBuffer(obs[0])
    for o in obs[1:]:
        buf.append(o)
    np.testing.assert_array_equal(buf.array(), obs)
    odd = obs.copy()
    odd[4] = odd[4][::-1]  # one stack out of order
    buf = ObsBuffer(odd[0])
    for o in odd[1:]:
        buf.append(o)
    np.testing.assert_array_equal(buf.array(), odd)
    vec = ObsBuffer(np.zeros(3, np.float32))
    vec.append(np.ones(3, np.float32))
    np.testing.assert_array_equal(vec.array(), [[0, 0, 0], [1, 1, 1]])


def test_trajectory_files_store_each_frame_once(tmp_path):
    rng = np.random.default_rng(2)
    trajs = [Trajectory(obs=episode(rng, n), acts=rng.integers(0, 6, size=n), rews=rng.normal(size=n), eta=e)
             for n, e in ((12, 0.05), (5, 0.5))]
    tj.save(tmp_path / "a.npz", trajs, {"task": "test"})
    arrays = tj.read_npz(tmp_path / "a.npz")
    assert "obs" not in arrays and arrays["frames"].shape == (12 + 5 + 2 * 4, 6, 5) and int(arrays["stack"]) == 4
    back = tj.load(tmp_path / "a.npz")
    for t, b in zip(trajs, back, strict=True):
        np.testing.assert_array_equal(b.obs, t.obs)
        np.testing.assert_array_equal(b.acts, t.acts)
    # not sliding windows: stored whole, as before
    odd = [Trajectory(obs=rng.integers(0, 256, size=(4, 4, 6, 5), dtype=np.uint8), acts=np.zeros(3, np.int64),
                      rews=np.zeros(3))]
    tj.save(tmp_path / "b.npz", odd, {"task": "test"})
    assert "obs" in tj.read_npz(tmp_path / "b.npz")
    np.testing.assert_array_equal(tj.load(tmp_path / "b.npz")[0].obs, odd[0].obs)
    # frames that do not add up to the episodes: one clear error
    arrays["frames"] = arrays["frames"][:-1]
    np.savez(tmp_path / "c.npz", **arrays)
    with pytest.raises(Exception, match="frames"):
        tj.load(tmp_path / "c.npz")


def test_snippet_index_gathers_the_same_stacks_from_frames():
    rng = np.random.default_rng(3)
    trajs = [Trajectory(obs=episode(rng, n), acts=np.zeros(n, np.int64), rews=np.zeros(n)) for n in (8, 3, 6)]
    index = SnippetIndex(trajs, use_actions=False)
    assert index.frames is not None and index.frames.numel() < sum(t.obs[1:].size for t in trajs)
    flat = np.concatenate([t.obs[1:] for t in trajs])  # transition t's input: the stack it led to
    idx = np.array([[0, 7], [8, 10], [16, 11]])
    np.testing.assert_array_equal(index.rows(idx).numpy(), flat[idx])
