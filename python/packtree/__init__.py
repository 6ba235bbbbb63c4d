"""packtree: batched online 3D bin packing environments for Python and NumPy.

The C++ engine (rollout::EnvBatch) steps many episodes at once on its own worker threads, with
the GIL released, and hands back its observation buffers as read-only NumPy views (no copy).
See docs/python.md for the API, the observation layout and the lifetime of the views.
"""

import os
import sys
import sysconfig

try:
    from . import _build_info
except ImportError:
    raise ImportError("this is packtree's source folder (%s), not a built package: import the "
                      "build's, PYTHONPATH=<build>/python (docs/python.md)" %
                      os.path.dirname(__file__)) from None


def _check_interpreter():
    # The extension is built against one interpreter (Debian's /usr/bin/python3); another one of
    # the same version may load it and then fail obscurely (no NumPy, another ABI build).
    here = sysconfig.get_paths()["stdlib"]
    version = "%d.%d" % sys.version_info[:2]
    if version != _build_info.PYTHON_VERSION or os.path.realpath(here) != os.path.realpath(
            _build_info.PYTHON_STDLIB):
        raise ImportError(
            "packtree was built for %s (Python %s, standard library %s), but this is %s "
            "(Python %s, standard library %s): run it with %s" %
            (_build_info.PYTHON_EXECUTABLE, _build_info.PYTHON_VERSION, _build_info.PYTHON_STDLIB,
             sys.executable, version, here, _build_info.PYTHON_EXECUTABLE))


_check_interpreter()

import numpy as np  # noqa: E402

from . import _packtree  # noqa: E402

from ._packtree import (  # noqa: E402  (after the interpreter check on purpose)
    CapacityExceededError, DataLossError, EnvBatch, Error, FailedPreconditionError,
    InvalidArgumentError, IoError, NotFoundError, OutOfRangeError, Policy, Setting,
    generate_sequence, load_policy, presets, read_placements, read_replay, read_sequences,
    write_placements, write_sequences)

__version__ = _build_info.VERSION

__all__ = [
    "CapacityExceededError", "DataLossError", "Env", "EnvBatch", "Error",
    "FailedPreconditionError", "InvalidArgumentError", "IoError", "NotFoundError",
    "OutOfRangeError", "Policy", "Setting", "evaluate", "generate_sequence", "load_policy",
    "num_candidates", "presets", "read_placements", "read_replay", "read_sequences",
    "write_placements", "write_sequences"
]


def evaluate(setting, policy="heuristic:first-fit", **options):
    """Runs `packtree eval` (the same C++ code) and returns the dict `packtree eval --json` prints.

    setting: a Setting or a preset name; policy: "heuristic:NAME", a checkpoint FILE.h5 or a
    Policy from load_policy. Options (keyword only, as the CLI's): sequences (a CSV path), count,
    seed, threads, first, density ("file" or "setting"), end_on_fallback, dump (a placements CSV
    to write). The checkpoint's notes (another setting, another cap) come as warnings.
    """
    if isinstance(policy, Policy):
        policy = policy.path
    return _packtree.evaluate(setting, policy, **options)


def num_candidates(observation):
    """The number of candidates of every state of an observation (B,), from its offsets."""
    offsets = observation["cand_offsets"]
    return offsets[1:] - offsets[:-1]


class Env:
    """One episode at a time with gymnasium's reset/step signature (no gym needed).

    It is an EnvBatch of one slot: episodes 0, 1, 2, ... of `seed` play exactly as slot 0 of
    EnvBatch(setting, 1, seed) plays them. The observation is the batch layout with one state
    (copied, so it stays valid after the next step). When step() reports done, the next call to
    reset() returns the first state of the next episode.
    """

    def __init__(self, setting, seed=1):
        self._batch = EnvBatch(setting, 1, seed, 1)
        self._seed = seed
        self._started = False
        self._pending = None  # the first state of the next episode, shown by reset()

    @property
    def setting(self):
        return self._batch.setting

    def reset(self, seed=None):
        """Starts an episode; returns (observation, info). A new seed restarts from episode 0."""
        if seed is not None and seed != self._seed:
            self._batch.close()
            self.__init__(self.setting, seed)
        if not self._started:
            observation = self._batch.reset()
            self._started = True
        elif self._pending is not None:
            observation, self._pending = self._pending, None
        else:
            raise FailedPreconditionError(
                "Env.reset() during an episode: step until done (episodes are not cut short)")
        return _copy(observation), {"episode_id": int(self._batch.episode_ids()[0])}

    def step(self, action):
        """Places candidate `action`; returns (observation, reward, terminated, truncated, info).

        truncated is always False (an episode ends only by the setting's rule). On terminated,
        info holds the finished episode's episode_id, utilization, num_packed and
        episode_return, the observation is None (the episode has no next state) and reset()
        returns the next episode's first state.
        """
        if not self._started:
            raise FailedPreconditionError("Env.step before reset()")
        if self._pending is not None:
            raise FailedPreconditionError("Env.step after the episode ended: call reset()")
        observation, rewards, dones, finished = self._batch.step(np.array([action], np.int64))
        reward, done = float(rewards[0]), bool(dones[0])
        info = {}
        if done:
            self._pending = observation
            info = {k: v[0].item() for k, v in finished.items()}
            return None, reward, True, False, info
        return _copy(observation), reward, False, False, info

    def close(self):
        self._batch.close()


def _copy(observation):
    return {k: v.copy() for k, v in observation.items()}
