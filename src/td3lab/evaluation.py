"""The evaluation: deterministic episodes of the current policy, each reset from the run's fixed eval seeds.

The episodes are stepped together, one env each: a step acts for every episode still running with one batched
actor forward (``TD3.act_each``), where each row is a product of its own and so gives the action ``act`` gives.
The evaluator checks that on its first observations and, where this machine's kernels make the two differ, acts
row by row instead: the returns are those of one episode after the other, to the last bit
(tests/test_evaluation.py).

Each step also counts the action's components at the env's bounds (within ``AT_BOUND_TOL``, after clipping to
them): how saturated the deterministic policy is. Counting reads the action the env is given and changes nothing
that is stepped or drawn.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from td3lab.envs import EpisodeEnv, action_bounds, eval_reset_seed

AT_BOUND_TOL = 1e-6  # an action component this close to its low or high bound counts as at the bound


def at_bounds(actions: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """How many components of each row of ``actions`` lie within AT_BOUND_TOL of ``low`` or ``high`` once clipped
    to them (what an env that clips applies: a policy's 2.0 on a bound of 1 is at the bound), one count a row.
    A clipped component is at a bound exactly when the unclipped one is at or past it, so no copy is clipped and
    ``actions`` is read only."""
    return ((actions <= low + AT_BOUND_TOL) | (actions >= high - AT_BOUND_TOL)).sum(axis=-1)


@dataclass(frozen=True)
class Evaluation:
    """Each episode's return, length, the critic's estimate at its start, its discounted return, (where the time
    limit cut it) the critic's estimate of what the cut left out, and how many action components it sent at the
    bounds (of ``action_dim`` a step)."""

    returns: list[float]
    lengths: list[int]
    q_estimates: list[float]
    mc_returns: list[float]
    tails: list[float]
    at_bounds: list[int]
    action_dim: int

    @property
    def mean(self) -> float:
        return float(np.mean(self.returns))

    def columns(self) -> dict[str, float]:
        """The evals.csv columns these episodes give (schema.EVALS), but for the step, episode and wall time."""
        r = np.asarray(self.returns)
        return {"eval_mean": float(r.mean()), "eval_std": float(r.std()), "eval_min": float(r.min()),
                "eval_max": float(r.max()), "eval_length_mean": float(np.mean(self.lengths)),
                "q_estimate": float(np.mean(self.q_estimates)), "mc_return": float(np.mean(self.mc_returns)),
                "mc_return_tail": float(np.mean(self.tails)), "eval_at_bounds": self.at_bounds_fraction}

    @property
    def at_bounds_fraction(self) -> float:
        """The fraction of every action component of every step, all episodes pooled, sent at a bound."""
        return float(sum(self.at_bounds) / (sum(self.lengths) * self.action_dim))


class Evaluator:
    """``episodes`` evaluation episodes of a run (seed ``seed``), on ``env`` and as many more envs as it needs."""

    def __init__(self, env: EpisodeEnv, episodes: int, seed: int, gamma: float, batched: bool = True) -> None:
        self.envs = [env, *(EpisodeEnv(env.env_id) for _ in range(episodes - 1))] if batched else [env]
        self.episodes, self.seed, self.gamma = episodes, seed, gamma
        bounds = action_bounds(env)
        self.low, self.high = bounds.low.astype(np.float64), bounds.high.astype(np.float64)
        self.batched: bool | None = None if batched else False  # None: not yet checked on this machine

    def close(self) -> None:
        for env in self.envs[1:]:  # the first is the caller's
            env.close()

    @staticmethod
    def agrees(agent, obs: list[np.ndarray], probes: int = 64) -> bool:
        """Whether the batched forward gives the single-row forward's actions to the bit, on ``obs`` and on
        ``probes`` more rows drawn from a generator of its own (no run's RNG is touched).

        Which kernels torch runs depends on the shapes, not the values, but two kernels that sum in another order
        can agree by chance on a few rows of a small network: many rows of several scales rule that out."""
        rng = np.random.default_rng(0)
        rows = np.concatenate([np.stack(obs), rng.standard_normal((probes, obs[0].shape[0]))
                               * rng.choice([0.1, 1.0, 10.0], size=(probes, 1))]).astype(np.float32)
        return bool(np.array_equal(agent.act_each(rows), np.stack([agent.act(r) for r in rows])))

    def _actions(self, agent, obs: list[np.ndarray]) -> np.ndarray:
        if self.batched is None:
            # The batched forward runs other kernels than the single-row one: use it only where they agree.
            self.batched = self.agrees(agent, obs)
        if self.batched:
            return agent.act_each(np.stack(obs))
        return np.stack([agent.act(o) for o in obs])

    def __call__(self, agent) -> Evaluation:
        if len(self.envs) == 1:
            return self._one_after_another(agent)
        n, gamma = self.episodes, self.gamma
        obs = [self.envs[i].reset(seed=eval_reset_seed(self.seed, i))[0] for i in range(n)]
        actions = self._actions(agent, obs)
        q_estimates = [agent.q_value(obs[i], actions[i]) for i in range(n)]
        total, discounted, discount = [0.0] * n, [0.0] * n, [1.0] * n
        lengths, terminated, saturated = [0] * n, [False] * n, [0] * n
        running = list(range(n))
        while running:
            still, hits = [], at_bounds(actions, self.low, self.high)
            for j, i in enumerate(running):
                saturated[i] += int(hits[j])
                obs[i], reward, terminated[i], truncated, _ = self.envs[i].step(actions[j])
                total[i] += float(reward)
                discounted[i] += discount[i] * float(reward)
                discount[i] *= gamma
                lengths[i] += 1
                if not (terminated[i] or truncated):
                    still.append(i)
            running = still
            if running:
                actions = self._actions(agent, [obs[i] for i in running])
        # Cut by the time limit, the return misses what the critic bootstraps through: its own estimate of it.
        tails = [0.0 if terminated[i] else discount[i] * agent.q_value(obs[i], agent.act(obs[i])) for i in range(n)]
        return Evaluation(total, lengths, q_estimates, discounted, tails, saturated, len(self.low))

    def _one_after_another(self, agent) -> Evaluation:
        """The episodes one after the other on one env, one actor forward a step: the definition the batched
        evaluation is held to."""
        env, returns, lengths, q_estimates, mc_returns, tails, saturated = self.envs[0], [], [], [], [], [], []
        for i in range(self.episodes):
            obs, _ = env.reset(seed=eval_reset_seed(self.seed, i))
            action = agent.act(obs)
            q_estimates.append(agent.q_value(obs, action))
            total, discounted, discount, length, done, terminated, hits = 0.0, 0.0, 1.0, 0, False, False, 0
            while not done:
                hits += int(at_bounds(action, self.low, self.high))
                obs, reward, terminated, truncated, _ = env.step(action)
                total += float(reward)
                discounted += discount * float(reward)
                discount *= self.gamma
                length += 1
                done = terminated or truncated
                if not done:
                    action = agent.act(obs)
            returns.append(total)
            lengths.append(length)
            mc_returns.append(discounted)
            saturated.append(hits)
            tails.append(0.0 if terminated else discount * agent.q_value(obs, agent.act(obs)))
        return Evaluation(returns, lengths, q_estimates, mc_returns, tails, saturated, len(self.low))
