"""packtree.EnvBatch: the same observations as the C++ engine, zero-copy views, the GIL released
while stepping, and errors that raise instead of crashing."""
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import packtree
from conftest import model_path

OBS_KEYS = [("node_offsets", np.int32), ("box_offsets", np.int32), ("cand_offsets", np.int32),
            ("box_features", np.float32), ("box_node", np.int32), ("cand_features", np.float32),
            ("cand_node", np.int32), ("cand_source", np.uint8), ("item_features", np.float32),
            ("item_node", np.int32), ("positions", np.float32)]


def rule_actions(observation, step):
    """obs_dump.cc's action rule: (7 b + 3 step) mod the slot's number of candidates."""
    counts = packtree.num_candidates(observation)
    slots = np.arange(len(counts))
    return ((7 * slots + 3 * step) % counts).astype(np.int32)


def run_rule(setting, num_envs, seed, steps, threads=1):
    env = packtree.EnvBatch(packtree.Setting(setting), num_envs, seed, threads)
    observation = env.reset()
    finished_ids, finished_uti = [], []
    for k in range(steps):
        observation, rewards, dones, finished = env.step(rule_actions(observation, k))
        finished_ids += list(finished["episode_id"])
        finished_uti += list(finished["utilization"])
    return env, observation, rewards, dones, finished_ids, finished_uti


def read_dump(folder, name, dtype, cols=None):
    a = np.fromfile(os.path.join(folder, name + ".bin"), dtype=dtype)
    return a.reshape(-1, cols) if cols else a


@pytest.mark.parametrize("setting", ["pct-s1", "pct-s2"])
def test_observations_equal_the_cpp_engine(setting, obs_dump, tmp_path):
    num_envs, seed, steps = 24, 5, 70  # 70 steps: every slot finishes episodes (auto-reset)
    ckpt = model_path("pct-s1.h5")
    args = [obs_dump, setting, str(num_envs), str(seed), str(steps), str(tmp_path)]
    subprocess.run(args + ([ckpt] if setting == "pct-s1" else []), check=True)
    env, obs, rewards, dones, ids, uti = run_rule(setting, num_envs, seed, steps)
    assert obs["box_features"].shape[0] > num_envs  # real content, not empty states
    for key, dtype in OBS_KEYS:
        expected = read_dump(tmp_path, key, dtype)
        np.testing.assert_array_equal(obs[key].reshape(-1), expected, err_msg=key)
    np.testing.assert_array_equal(rewards, read_dump(tmp_path, "rewards", np.float32))
    np.testing.assert_array_equal(dones, read_dump(tmp_path, "dones", np.uint8).astype(bool))
    assert len(ids) > num_envs
    np.testing.assert_array_equal(ids, read_dump(tmp_path, "finished_episode_id", np.int64))
    np.testing.assert_array_equal(uti, read_dump(tmp_path, "finished_utilization", np.float64))
    if setting == "pct-s1":
        # load_policy(...).act on the batch = NetworkPolicy::Decide on each slot alone.
        policy = packtree.load_policy(ckpt)
        expected = read_dump(tmp_path, "policy_actions", np.int32)
        np.testing.assert_array_equal(policy.act(obs), expected)


def test_results_do_not_depend_on_threads():
    one = run_rule("pct-s1", 32, 9, 40, threads=1)
    two = run_rule("pct-s1", 32, 9, 40, threads=2)
    for key, _ in OBS_KEYS:
        np.testing.assert_array_equal(one[1][key], two[1][key], err_msg=key)
    assert one[4] == two[4] and one[5] == two[5]


def test_observation_arrays_are_views_on_the_engine_buffers():
    env = packtree.EnvBatch(packtree.Setting("pct-s1"), 8, 1, 1)
    first = env.reset()
    observation, rewards, dones, _ = env.step(rule_actions(first, 0))
    for key in ["box_features", "cand_features", "cand_offsets", "item_features"]:
        assert observation[key].ctypes.data == env._buffer_address(key), key
        assert first[key].ctypes.data == observation[key].ctypes.data, key  # the same each step
        assert not observation[key].flags.writeable and not observation[key].flags.owndata
    assert rewards.ctypes.data == env._buffer_address("rewards")
    assert dones.ctypes.data == env._buffer_address("dones")
    assert np.shares_memory(first["cand_features"], observation["cand_features"])
    # The view sees the engine's next write (valid until the next step, as documented).
    before = observation["item_features"].copy()
    for k in range(1, 5):
        env.step(rule_actions(env.observation(), k))
    assert not np.array_equal(before, observation["item_features"])
    with pytest.raises(ValueError):
        observation["box_features"][0, 0] = 1.0


def test_views_keep_the_memory_alive_after_close():
    env = packtree.EnvBatch(packtree.Setting("pct-s1"), 4, 1, 1)
    observation = env.reset()
    expected = observation["cand_features"].copy()
    env.close()
    del env
    np.testing.assert_array_equal(observation["cand_features"], expected)


def test_the_gil_is_released_while_stepping():
    env = packtree.EnvBatch(packtree.Setting("pct-s2"), 4096, 1, 1)
    observation = env.reset()
    counter = [0]
    stop = threading.Event()

    def count():
        while not stop.is_set():
            counter[0] += 1
            time.sleep(0)  # gives the GIL back at once when the main thread wants it

    # With a switch interval longer than the test, the counting thread can only run while the
    # main thread has released the GIL (it never forces a switch), so `during` stays 0 exactly
    # unless step() releases it. A few steps, in case the machine is too busy to wake it at once.
    interval = sys.getswitchinterval()
    sys.setswitchinterval(30.0)
    thread = threading.Thread(target=count)
    thread.start()
    during = 0
    try:
        for k in range(10):
            actions = rule_actions(observation, k)
            before = counter[0]
            observation, _, _, _ = env.step(actions)
            during += counter[0] - before
            if during > 100:
                break
    finally:
        stop.set()
        sys.setswitchinterval(interval)
        thread.join()
    assert during > 0, "no Python code ran while the batch stepped: the GIL was held"


def test_bad_actions_raise_and_step_nothing():
    env = packtree.EnvBatch(packtree.Setting("pct-s1"), 4, 1, 1)
    observation = env.reset()
    good = rule_actions(observation, 0)
    with pytest.raises(packtree.InvalidArgumentError, match=r"actions must have shape \(4,\)"):
        env.step(good[:3])
    with pytest.raises(ValueError, match=r"shape \(4,\), not \(2, 2\)"):
        env.step(good.reshape(2, 2))
    with pytest.raises(packtree.InvalidArgumentError, match="actions must be integers"):
        env.step(good.astype(np.float64))
    bad = good.copy()
    bad[2] = packtree.num_candidates(observation)[2]
    with pytest.raises(packtree.OutOfRangeError,
                       match=r"actions\[2\] = %d is outside slot 2's %d candidates" %
                       (bad[2], bad[2])):
        env.step(bad)
    bad[2] = -1
    with pytest.raises(IndexError):
        env.step(bad)
    assert env.total_steps == 0  # nothing stepped
    env.step(good)
    assert env.total_steps == 4


def test_calls_in_the_wrong_state_raise():
    env = packtree.EnvBatch(packtree.Setting("pct-s1"), 2)
    with pytest.raises(packtree.FailedPreconditionError, match="before reset"):
        env.step(np.zeros(2, np.int32))
    env.reset()
    env.close()
    assert env.closed
    with pytest.raises(packtree.FailedPreconditionError, match=r"EnvBatch.step after close\(\)"):
        env.step(np.zeros(2, np.int32))
    with pytest.raises(packtree.Error):
        env.reset()
    with pytest.raises(packtree.InvalidArgumentError, match="num_envs must be positive"):
        packtree.EnvBatch(packtree.Setting("pct-s1"), 0)
    with pytest.raises(packtree.InvalidArgumentError, match="threads must be >= 0"):
        packtree.EnvBatch(packtree.Setting("pct-s1"), 1, 1, -1)
    with packtree.EnvBatch(packtree.Setting("pct-s1"), 1) as env:
        env.reset()
    assert env.closed


def test_close_from_another_thread_while_stepping():
    env = packtree.EnvBatch(packtree.Setting("pct-s2"), 2048, 1, 1)
    observation = env.reset()
    outcome = []

    def step_until_closed():
        obs = observation
        try:
            for k in range(10000):
                obs, _, _, _ = env.step(rule_actions(obs, k))
        except packtree.Error as e:
            outcome.append(e)

    thread = threading.Thread(target=step_until_closed)
    thread.start()
    time.sleep(0.2)
    env.close()  # frees nothing the stepping thread still uses (it holds its own reference)
    thread.join()
    assert len(outcome) == 1 and isinstance(outcome[0], packtree.FailedPreconditionError)
    assert str(outcome[0]) == "EnvBatch.step after close()"


def test_online_slots_fed_the_generated_items_play_the_generated_episodes():
    # Episode e of an online batch is seeded as episode e of a generated one, so feeding each
    # slot the items of GenerateSequence(seed, e) reproduces the generated batch step for step,
    # through the episode ends (a slot whose item has no candidate ends and awaits again).
    setting, num_envs, seed = packtree.Setting("pct-s1"), 6, 3
    generated = packtree.EnvBatch(setting, num_envs, seed, 1)
    online = packtree.EnvBatch(setting, num_envs, seed, 1, online=True)
    expected = generated.reset()
    assert online.reset() is None
    sequences = {}

    def item(e, k):
        if e not in sequences:
            columns = packtree.generate_sequence(setting, seed, e)
            sequences[e] = np.stack([columns["l"], columns["w"], columns["h"],
                                     columns["density"]], axis=1)
        return sequences[e][k]

    episode = np.arange(num_envs)  # the episode each online slot plays, and its next item
    index = np.zeros(num_envs, np.int64)
    ended = 0
    for k in range(60):
        awaiting = np.ones(num_envs, bool)
        while awaiting.any():
            items = np.stack([item(episode[b], index[b]) for b in range(num_envs)])
            before = awaiting
            awaiting, _, finished = online.arrive(items)
            index[before] += 1
            for b in np.flatnonzero(before & awaiting):  # no candidate: the episode ended
                episode[b] += num_envs
                index[b] = 0
                ended += 1
        np.testing.assert_array_equal(online.episode_ids(), generated.episode_ids())
        observation = online.observation()
        for key, _ in OBS_KEYS:
            np.testing.assert_array_equal(observation[key], expected[key], err_msg=key)
        actions = rule_actions(expected, k)
        expected, rewards, _, _ = generated.step(actions)
        none, online_rewards, _, _ = online.step(actions)
        assert none is None
        np.testing.assert_array_equal(online_rewards, rewards)
    assert ended > num_envs  # the comparison went through episode ends


def test_online_errors():
    online = packtree.EnvBatch(packtree.Setting("pct-s1"), 2, online=True)
    with pytest.raises(packtree.FailedPreconditionError, match="arrive before reset"):
        online.arrive(np.ones((2, 3), np.int32))
    online.reset()
    with pytest.raises(packtree.FailedPreconditionError, match="2 slots await an item"):
        online.observation()
    with pytest.raises(packtree.FailedPreconditionError, match="slot 0 awaits an item"):
        online.step(np.zeros(2, np.int32))
    with pytest.raises(packtree.InvalidArgumentError, match=r"shape \(2, 3\)"):
        online.arrive(np.ones((2, 2), np.int32))
    with pytest.raises(packtree.InvalidArgumentError,
                       match=r"items\[1\]: item 0 \(11x1x1\) is larger than the bin 10x10x10"):
        online.arrive(np.array([[1, 1, 1], [11, 1, 1]]))
    with pytest.raises(packtree.InvalidArgumentError, match=r"items\[0\]: the sides must be"):
        online.arrive(np.array([[1.5, 1, 1], [1, 1, 1]]))
    awaiting, _, _ = online.arrive(np.array([[2, 2, 2], [3, 3, 3]]))  # nothing moved before
    assert not awaiting.any()
    assert online.observation()["item_features"].shape == (2, 4)
    generated = packtree.EnvBatch(packtree.Setting("pct-s1"), 2)
    generated.reset()
    with pytest.raises(packtree.FailedPreconditionError, match="arrive on a generated batch"):
        generated.arrive(np.ones((2, 3), np.int32))
