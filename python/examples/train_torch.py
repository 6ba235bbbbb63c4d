#!/usr/bin/python3
"""Trains a small PyTorch policy on packtree's batched environment and compares it with random.

The policy scores every candidate placement of a state from the candidate's features, the
incoming item's features and the mean of the packed boxes' features (an MLP, ~10k parameters),
and picks by a softmax over its state's candidates: the ragged layout of the observation
(cand_offsets) is used as is, without padding. Training is REINFORCE with discounted returns over
short rollouts and a per-step batch baseline. Evaluation is greedy on the first episode of every
slot of a fresh EnvBatch (the same item sequences for every policy), against a uniform random
choice among the candidates.

  PYTHONPATH=build/python /usr/bin/python3 python/examples/train_torch.py --minutes 3
"""
import argparse
import time
import warnings

import numpy as np
import torch

import packtree

warnings.filterwarnings("ignore", message="scatter_reduce")  # "in beta" (PyTorch 1.13)


class CandidateScorer(torch.nn.Module):

    def __init__(self, cand_dim, item_dim, box_dim, hidden=64):
        super().__init__()
        self.box = torch.nn.Sequential(torch.nn.Linear(box_dim, hidden), torch.nn.ReLU())
        self.score = torch.nn.Sequential(torch.nn.Linear(cand_dim + item_dim + hidden, hidden),
                                         torch.nn.ReLU(), torch.nn.Linear(hidden, hidden),
                                         torch.nn.ReLU(), torch.nn.Linear(hidden, 1))

    def forward(self, obs):
        """Per-candidate logits (num_candidates) and the state of each candidate."""
        b = len(obs["item_features"])
        cand_state = torch.repeat_interleave(torch.arange(b), obs["num_cands"])
        box_state = torch.repeat_interleave(torch.arange(b), obs["num_boxes"])
        context = torch.zeros(b, self.box[0].out_features)
        context.index_add_(0, box_state, self.box(obs["box_features"]))
        context = context / obs["num_boxes"].clamp(min=1).unsqueeze(1)
        x = torch.cat([obs["cand_features"], obs["item_features"][cand_state],
                       context[cand_state]], dim=1)
        return self.score(x).squeeze(1), cand_state


def to_torch(observation):
    """The parts of an observation the scorer reads, copied out of the engine's views."""
    box_offsets = torch.from_numpy(observation["box_offsets"].astype(np.int64))
    cand_offsets = torch.from_numpy(observation["cand_offsets"].astype(np.int64))
    return {"box_features": torch.tensor(observation["box_features"]),
            "cand_features": torch.tensor(observation["cand_features"]),
            "item_features": torch.tensor(observation["item_features"]),
            "num_boxes": box_offsets[1:] - box_offsets[:-1],
            "num_cands": cand_offsets[1:] - cand_offsets[:-1],
            "cand_offsets": cand_offsets}


def log_softmax_per_state(logits, cand_state, num_states):
    """log softmax of each state's own candidates (segments of the ragged candidate rows)."""
    top = torch.full((num_states,), -1e30).scatter_reduce(0, cand_state, logits, "amax")
    shifted = logits - top[cand_state]
    sums = torch.zeros(num_states).index_add_(0, cand_state, shifted.exp())
    return shifted - sums.log()[cand_state]


def sample(logp, obs, greedy):
    """One candidate index per state: greedy, or drawn from the state's softmax."""
    offsets = obs["cand_offsets"]
    actions = np.empty(len(offsets) - 1, np.int32)
    values = logp.detach().numpy()
    noise = None if greedy else -np.log(-np.log(np.random.random(len(values))))  # Gumbel
    scores = values if greedy else values + noise
    for b in range(len(actions)):
        lo, hi = int(offsets[b]), int(offsets[b + 1])
        actions[b] = int(np.argmax(scores[lo:hi]))
    return actions


def evaluate(setting, act, num_envs, seed):
    """Mean utilization of episodes 0 .. num_envs-1 (the first episode of every slot)."""
    env = packtree.EnvBatch(setting, num_envs, seed, 0)
    observation = env.reset()
    utilization = {}
    while len(utilization) < num_envs:
        observation, _, _, finished = env.step(act(observation))
        for e, u in zip(finished["episode_id"], finished["utilization"]):
            if e < num_envs:
                utilization[int(e)] = u
    env.close()
    return float(np.mean(list(utilization.values())))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--setting", default="pct-s1")
    parser.add_argument("--minutes", type=float, default=3.0, help="training wall time")
    parser.add_argument("--num-envs", type=int, default=128)
    parser.add_argument("--horizon", type=int, default=16, help="steps per rollout")
    parser.add_argument("--eval-envs", type=int, default=500)
    parser.add_argument("--seed", type=int, default=1)
    a = parser.parse_args()
    torch.manual_seed(a.seed)
    np.random.seed(a.seed)
    setting = packtree.Setting(a.setting)

    env = packtree.EnvBatch(setting, a.num_envs, a.seed, 0)
    observation = env.reset()
    model = CandidateScorer(observation["cand_features"].shape[1],
                            observation["item_features"].shape[1],
                            observation["box_features"].shape[1])
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    gamma, updates, t0 = 0.97, 0, time.time()
    train_uti = []
    while time.time() - t0 < 60 * a.minutes:
        states, actions, rewards, dones = [], [], [], []
        for _ in range(a.horizon):  # a rollout: sample, step, keep what the update needs
            obs = to_torch(observation)
            with torch.no_grad():
                logits, cand_state = model(obs)
                logp = log_softmax_per_state(logits, cand_state, a.num_envs)
            action = sample(logp, obs, greedy=False)
            observation, reward, done, finished = env.step(action)
            states.append(obs)
            actions.append(action)
            rewards.append(np.array(reward))
            dones.append(np.array(done))
            train_uti.extend(finished["utilization"])
        returns, running = [], np.zeros(a.num_envs, np.float32)
        for r, d in zip(reversed(rewards), reversed(dones)):  # discounted, cut at episode ends
            running = r + gamma * running * (1.0 - d)
            returns.append(running)
        returns.reverse()
        loss = 0.0
        for obs, action, ret in zip(states, actions, returns):
            logits, cand_state = model(obs)
            logp = log_softmax_per_state(logits, cand_state, a.num_envs)
            chosen = logp[obs["cand_offsets"][:-1] + torch.from_numpy(action.astype(np.int64))]
            advantage = torch.from_numpy((ret - ret.mean()) / (ret.std() + 1e-6))
            loss = loss - (chosen * advantage).mean()
        optimizer.zero_grad()
        (loss / a.horizon).backward()
        optimizer.step()
        updates += 1
        if updates % 50 == 0:
            recent = np.mean(train_uti[-500:]) if train_uti else 0.0
            print("update %5d  %6.1f s  train utilization %.3f" %
                  (updates, time.time() - t0, recent), flush=True)
    env.close()

    def greedy(observation):
        obs = to_torch(observation)
        with torch.no_grad():
            logits, cand_state = model(obs)
            return sample(log_softmax_per_state(logits, cand_state, len(obs["num_cands"])), obs,
                          greedy=True)

    rng = np.random.default_rng(a.seed)

    def uniform(observation):
        counts = packtree.num_candidates(observation)
        return (rng.random(len(counts)) * counts).astype(np.int32)

    eval_seed = 1000 + a.seed
    trained = evaluate(setting, greedy, a.eval_envs, eval_seed)
    random = evaluate(setting, uniform, a.eval_envs, eval_seed)
    print("%s: %d updates in %.1f min; greedy utilization %.4f vs random %.4f on episodes 0..%d "
          "of seed %d" % (a.setting, updates, (time.time() - t0) / 60, trained, random,
                          a.eval_envs - 1, eval_seed))


if __name__ == "__main__":
    main()
