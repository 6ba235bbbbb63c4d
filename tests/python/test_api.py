"""Settings, the single-episode Env, evaluate, load_policy, CSV and replay files from Python,
against the packtree command line where it computes the same thing."""
import json
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

import packtree
from conftest import model_path


def test_settings_presets_and_overrides():
    assert "pct-s1" in packtree.presets() and "pct-s2" in packtree.presets()
    s = packtree.Setting("pct-s1", overrides={"scheme": "ev", "capacity.max_candidates": 50})
    assert (s.name, s.scheme, s.max_candidates) == ("pct-s1", "ev", 50)
    assert s.overrides == ["scheme=ev", "capacity.max_candidates=50"]
    assert packtree.Setting("pct-s1", ["scheme=ev"]).scheme == "ev"
    assert s.bin == (10, 10, 10) and "pct-s1" in s.describe()


@pytest.mark.parametrize("python_call,cli_args", [
    (lambda: packtree.Setting("no-such-preset"), ["eval", "--setting", "no-such-preset"]),
    (lambda: packtree.Setting("pct-s1", {"no.such.key": 1}),
     ["eval", "--setting", "pct-s1", "--set", "no.such.key=1"]),
    (lambda: packtree.evaluate("pct-s1", "heuristic:nope", count=1),
     ["eval", "--setting", "pct-s1", "--policy", "heuristic:nope", "--count", "1"]),
    (lambda: packtree.evaluate("pct-s1", sequences="/nonexistent/seqs.csv"),
     ["eval", "--setting", "pct-s1", "--sequences", "/nonexistent/seqs.csv"]),
    (lambda: packtree.load_policy("/nonexistent/model.h5"),
     ["eval", "--setting", "pct-s1", "--policy", "/nonexistent/model.h5"]),
])
def test_errors_carry_the_cli_message(python_call, cli_args, cli):
    code, _, err = cli(*cli_args)
    assert code == 1
    with pytest.raises(packtree.Error) as raised:
        python_call()
    assert "packtree: " + str(raised.value) == err.strip().splitlines()[-1]


def test_error_classes_are_builtin_subclasses():
    with pytest.raises(FileNotFoundError):
        packtree.Setting("no-such-preset")
    with pytest.raises(ValueError):
        packtree.Setting("pct-s1", {"scheme": "zigzag"})
    with pytest.raises(ValueError, match="overrides must be a dict"):
        packtree.Setting("pct-s1", "scheme=ev")


def test_env_plays_the_episodes_of_slot_zero():
    setting = packtree.Setting("pct-s1")
    env = packtree.Env(setting, seed=3)
    batch = packtree.EnvBatch(setting, 1, 3, 1)
    batch_obs = batch.reset()
    results = []
    for episode in range(2):
        observation, info = env.reset()
        assert info["episode_id"] == episode
        done, total = False, 0.0
        while not done:
            action = int(packtree.num_candidates(observation)[0]) - 1  # the last candidate
            np.testing.assert_array_equal(observation["cand_features"], batch_obs["cand_features"])
            observation, reward, done, truncated, info = env.step(action)
            assert not truncated
            batch_obs, rewards, dones, finished = batch.step(np.array([action], np.int32))
            assert (reward, done) == (rewards[0], dones[0])
            total += reward
        assert observation is None and info["episode_id"] == episode
        assert info["utilization"] == finished["utilization"][0] > 0
        assert info["episode_return"] == pytest.approx(total, rel=1e-5)
        results.append(info["utilization"])
    with pytest.raises(packtree.FailedPreconditionError):
        env.step(0)  # the episode ended: reset() first


def test_evaluate_returns_what_packtree_eval_json_prints(cli_json):
    for policy in ["heuristic:first-fit", model_path("pct-s1.h5")]:
        args = ["eval", "--setting", "pct-s1", "--policy", policy, "--count", "12", "--seed", "4",
                "--threads", "1", "--set", "scheme=ev"]
        expected = cli_json(*args)
        with warnings.catch_warnings(record=True) as notes:
            warnings.simplefilter("always")
            got = packtree.evaluate(packtree.Setting("pct-s1", {"scheme": "ev"}), policy,
                                    count=12, seed=4, threads=1)
        notes = [str(n.message) for n in notes]
        if policy.endswith(".h5"):  # the CLI's notes on stderr, as warnings
            assert any("was trained with capacity.max_candidates=50" in n for n in notes), notes
        else:
            assert notes == []
        assert set(got) == set(expected)
        for key in ["wall_seconds", "ms_per_item"]:  # timings
            got.pop(key), expected.pop(key)
        assert got == expected


def test_evaluate_on_files_round_trips_placements(tmp_path, cli):
    seqs = tmp_path / "seqs.csv"
    code, _, err = cli("dataset", "--setting", "pct-s1", "--count", "3", "--seed", "2", "--out",
                       str(seqs))
    assert code == 0, err
    columns = packtree.read_sequences(str(seqs))
    first = packtree.generate_sequence(packtree.Setting("pct-s1"), 2, 0)
    n0 = len(first["l"])
    for key in ["l", "w", "h"]:
        np.testing.assert_array_equal(columns[key][:n0], first[key])
    copy = tmp_path / "copy.csv"
    packtree.write_sequences(str(copy), columns)
    assert copy.read_text() == seqs.read_text()
    dump = tmp_path / "placements.csv"
    result = packtree.evaluate("pct-s1", "heuristic:first-fit", sequences=str(copy),
                               dump=str(dump), threads=1)
    assert result["episodes"] == 3 and result["sequences"] == str(copy)
    placements = packtree.read_placements(str(dump))
    assert len(placements["x"]) == pytest.approx(3 * result["num"])
    again = tmp_path / "again.csv"
    packtree.write_placements(str(again), placements)
    assert again.read_text() == dump.read_text()


def test_csv_errors_name_the_file_and_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("seq,idx,l,w,h\n0,0,1,2,3\n0,5,1,2,3\n")
    with pytest.raises(packtree.Error, match=r"bad.csv:3"):
        packtree.read_sequences(str(bad))
    with pytest.raises(packtree.InvalidArgumentError, match="row 1: seq 0 has idx 2, expected 1"):
        packtree.write_sequences(str(tmp_path / "out.csv"),
                                 {"seq": [0, 0], "idx": [0, 2], "l": [1, 1], "w": [1, 1],
                                  "h": [1, 1]})
    assert not (tmp_path / "out.csv").exists()
    with pytest.raises(packtree.InvalidArgumentError, match="column 'h' must be 1-D with 1 rows"):
        packtree.write_placements(str(tmp_path / "p.csv"),
                                  {"seq": [0], "idx": [0], "x": [0], "y": [0], "z": [0],
                                   "l": [1], "w": [1], "h": [1, 2]})


def test_policy_checks_its_observation():
    policy = packtree.load_policy(model_path("pct-s1.h5"))
    assert policy.setting.name == "pct-s1"
    env = packtree.EnvBatch(policy.setting, 3, 1, 1)
    observation = env.reset()
    log_probs, values = policy.forward(observation)
    assert log_probs.shape == (observation["cand_features"].shape[0],) and values.shape == (3,)
    broken = dict(observation)
    broken["cand_node"] = observation["cand_node"] + 10**6
    with pytest.raises(packtree.InvalidArgumentError, match=r"cand_node'\]\[0\] = \d+ is not a node"):
        policy.act(broken)
    broken = dict(observation)
    broken["cand_features"] = np.zeros((len(observation["cand_node"]), 11), np.float32)
    with pytest.raises(packtree.InvalidArgumentError, match="needs 10 columns"):
        policy.act(broken)
    wide = packtree.EnvBatch(packtree.Setting("pct-s1", {"scheme": "fc", "capacity.max_candidates": 100}),
                            3)
    wide_obs = wide.reset()
    assert policy.setting.max_candidates == 50 and packtree.num_candidates(wide_obs).max() > 50
    with pytest.raises(packtree.InvalidArgumentError, match="over the policy's setting"):
        policy.act(wide_obs)
    wide_policy = packtree.load_policy(model_path("pct-s1.h5"), wide.setting)
    assert wide_policy.act(wide_obs).shape == (3,)
    broken = dict(observation)
    del broken["positions"]
    with pytest.raises(packtree.InvalidArgumentError, match="observation has no 'positions'"):
        policy.act(broken)


@pytest.fixture(scope="module")
def replay_file(tmp_path_factory, cli):
    out = tmp_path_factory.mktemp("train")
    code, _, err = cli("train", "--setting", "pct-s1", "--steps", "512", "--out", str(out),
                       "--test-count", "0", "--set", "num_envs=8", "--set", "horizon=16",
                       "--set", "threads=1", "--set", "val_sequences=8")
    assert code == 0, err
    path = out / "replay.h5"
    assert path.exists(), err
    return str(path)


def test_replay_reads_the_same_with_h5py(replay_file):
    h5py = pytest.importorskip("h5py")
    replay = packtree.read_replay(replay_file)
    assert len(replay["action"]) > 0 and len(replay["cand_x"]) > len(replay["action"])
    assert json.loads(replay["config_json"])["setting"] == "pct-s1"
    assert len(replay["episodes"]["utilization"]) > 0  # finished episodes are recorded
    with h5py.File(replay_file, "r") as f:  # the layout of docs/replay_format.md
        for dataset, key in [("transitions/action", "action"), ("transitions/reward", "reward"),
                             ("transitions/placement", "placement"),
                             ("transitions/item_size", "item"), ("boxes/x", "box_x"),
                             ("boxes/density", "box_density"), ("candidates/gap", "cand_gap"),
                             ("episodes/utilization", None)]:
            if key is None:
                np.testing.assert_array_equal(f[dataset][:len(replay["episodes"]["utilization"])],
                                              replay["episodes"]["utilization"])
                continue
            rows = len(replay[key])
            assert f[dataset].shape[0] >= rows > 0, dataset
            np.testing.assert_array_equal(f[dataset][:rows], replay[key], err_msg=dataset)


def test_a_wrong_interpreter_gets_a_clear_message(tmp_path):
    # Any interpreter whose standard library is not the build's is refused by name; simulated
    # here by pointing the recorded build interpreter elsewhere in a copy of the package.
    import shutil
    package = os.path.dirname(packtree.__file__)
    copy = tmp_path / "packtree"
    shutil.copytree(package, copy)
    info = copy / "_build_info.py"
    info.write_text(info.read_text().replace(packtree._build_info.PYTHON_STDLIB, "/elsewhere/lib"))
    p = subprocess.run([sys.executable, "-c", "import packtree"], cwd=tmp_path,
                       capture_output=True, text=True, env={"PYTHONPATH": str(tmp_path)})
    assert p.returncode != 0
    assert "ImportError: packtree was built for" in p.stderr and "/elsewhere/lib" in p.stderr


def test_cmake_install_gives_an_importable_package(tmp_path):
    from conftest import BINARY_DIR
    subprocess.run(["cmake", "--install", BINARY_DIR, "--prefix", str(tmp_path)], check=True,
                   capture_output=True)
    site = tmp_path / packtree._build_info.INSTALL_DIR
    p = subprocess.run([sys.executable, "-c", "import packtree; print(packtree.__file__)"],
                       cwd=tmp_path, capture_output=True, text=True,
                       env={"PYTHONPATH": str(site)})
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == str(site / "packtree" / "__init__.py")


def test_another_installed_interpreter_is_refused_by_name():
    import shutil
    others = [p for p in {shutil.which("python3"), "/root/.pyenv/shims/python3"}
              if p and os.path.exists(p) and
              os.path.realpath(p) != os.path.realpath(packtree._build_info.PYTHON_EXECUTABLE)]
    if not others:
        pytest.skip("no interpreter other than %s here" % packtree._build_info.PYTHON_EXECUTABLE)
    site = os.path.dirname(os.path.dirname(packtree.__file__))
    p = subprocess.run([others[0], "-c", "import packtree"], capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": site}, timeout=60)
    assert p.returncode != 0
    assert "packtree was built for /usr/bin/python3" in p.stderr, p.stderr
