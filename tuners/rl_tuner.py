"""A reinforcement-learning tuner: a stable-baselines3 agent trained on a one-step task.

Each episode is one step: the agent sees a constant observation, acts with a vector
``a in [-1, 1]^d`` (the unit cube of the search space, stretched), and is rewarded by a
decreasing transform of the objective at that point. The task is a continuous-armed bandit, so
the policy's mean drifts towards good regions while its spread keeps exploring. Every episode is
one evaluation: ``n_envs`` episodes run side by side as one batch of the objective, the budget
counts episodes, and the result is the best point seen (not the policy's final mean), which keeps
the comparison with the other tuners on the same terms.

The default reward, ``-sign(f) log10(1 + |f| / reward_floor)``, is ``-log10 f`` up to a constant
for ``f >> reward_floor`` (so the six decades between a well-tuned COF and a diverging one stay
learnable) and, unlike ``-log10 f``, is defined and monotonic for every real ``f``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tuners import _checks, _portable
from tuners.base import BudgetExhausted, Problem, Tuner

ALGORITHMS = ("PPO", "A2C", "SAC", "TD3", "DDPG")
REWARDS = ("log", "linear")
_DEFAULT_POLICY = {"net_arch": [64, 64], "log_std_init": -1.0}


def reward_transform(f: np.ndarray, kind: str = "log", floor: float = 1e-12) -> np.ndarray:
    """Turn objective values into rewards (``+inf`` becomes a large finite penalty).

    Parameters
    ----------
    f : ndarray
        Objective values.
    kind : {"log", "linear"}
        ``"linear"``: ``-f``; ``"log"``: ``-sign(f) log10(1 + |f| / floor)``.
    floor : float
        Scale of the log transform (values well below it are rewarded alike).

    Returns
    -------
    ndarray
        The rewards, same shape as ``f``.
    """
    f = np.clip(np.asarray(f, dtype=np.float64), -1e300, 1e300)
    if kind == "linear":
        return -f
    # scalar libm log10 (tuners._portable): the same rewards, bit for bit, on every CPU
    return -np.sign(f) * _portable.log10(1.0 + np.abs(f) / floor)


def _make_vec_env(problem: Problem, n_envs: int, reward: str, floor: float):
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnv

    class ObjectiveVecEnv(VecEnv):
        """``n_envs`` one-step episodes per step, evaluated as one batch of the objective."""

        render_mode = None

        def __init__(self) -> None:
            super().__init__(n_envs, spaces.Box(0.0, 1.0, (1,), np.float32),
                             spaces.Box(-1.0, 1.0, (problem.dim,), np.float32))
            self._obs = np.zeros((n_envs, 1), dtype=np.float32)
            self._actions: np.ndarray | None = None

        def reset(self):
            return self._obs.copy()

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = np.asarray(actions, dtype=np.float64)

        def step_wait(self):
            U = np.clip((self._actions + 1.0) / 2.0, 0.0, 1.0)
            if problem.remaining <= 0:
                raise BudgetExhausted(f"budget of {problem.budget} evaluations used")
            k = min(n_envs, problem.remaining)
            y = problem.evaluate(U[:k])
            if k < n_envs:  # the budget ends inside this step: the run ends here
                raise BudgetExhausted(f"budget of {problem.budget} evaluations used")
            r = reward_transform(y, reward, floor).astype(np.float32)
            infos = [{"terminal_observation": self._obs[0].copy(), "TimeLimit.truncated": False,
                      "objective": float(v)} for v in y]
            return self._obs.copy(), r, np.ones(n_envs, dtype=bool), infos

        def close(self) -> None:
            pass

        def get_attr(self, attr_name, indices=None):
            return [getattr(self, attr_name, None)] * len(self._idx(indices))

        def set_attr(self, attr_name, value, indices=None) -> None:
            setattr(self, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [getattr(self, method_name)(*args, **kwargs)] * len(self._idx(indices))

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._idx(indices))

        def _idx(self, indices):
            return list(range(n_envs)) if indices is None else list(np.atleast_1d(indices))

    return ObjectiveVecEnv()


class RLTuner(Tuner):
    """Tune by training a stable-baselines3 agent (PPO by default) on the one-step task.

    Parameters
    ----------
    algorithm : str
        ``"PPO"``, ``"A2C"``, ``"SAC"``, ``"TD3"`` or ``"DDPG"``.
    n_envs : int
        Episodes per batch of the objective.
    reward : str
        ``"log"`` (default, see the module docstring) or ``"linear"`` (``-f``).
    reward_floor : float
        Scale below which ``"log"`` stops resolving values, > 0.
    policy_kwargs : dict, optional
        The agent's ``policy_kwargs`` (default: two hidden layers of 64 and,
        for PPO/A2C, ``log_std_init=-1``, an initial standard deviation of 0.37 on the [-1, 1]
        action range: with SB3's default of 1, a third of each coordinate's samples would be
        clipped onto the faces of the cube).
    algorithm_kwargs : dict, optional
        Further keyword arguments of the algorithm (default for PPO:
        ``n_steps=2, batch_size=n_steps * n_envs, n_epochs=10, learning_rate=1e-3``).
    device : str
        Torch device (``"cpu"``: results are reproducible there).
    torch_threads : int
        Torch's intra-op threads while training (restored after). The
        networks are tiny, so extra threads cost more than they give (nearly ten times slower
        with two threads on a busy 2-core machine), and a reduction's result depends on how many
        threads share it: fixing the count keeps a seed's result the same on every machine.
    """

    name = "rl"

    def __init__(self, algorithm: str = "PPO", n_envs: int = 16, reward: str = "log",
                 reward_floor: float = 1e-12, policy_kwargs: dict | None = None,
                 algorithm_kwargs: dict | None = None, device: str = "cpu",
                 torch_threads: int = 1) -> None:
        self.algorithm = _checks.choice("algorithm", algorithm, ALGORITHMS)
        self.n_envs = _checks.integer("n_envs", n_envs, 1)
        self.reward = _checks.choice("reward", reward, REWARDS)
        self.reward_floor = _checks.real("reward_floor", reward_floor, 0.0, math.inf,
                                         low_open=True, high_open=True)
        for name, v in (("policy_kwargs", policy_kwargs), ("algorithm_kwargs", algorithm_kwargs)):
            if v is not None and not isinstance(v, dict):
                raise ValueError(f"{name} must be a dict or None, got {type(v).__name__}")
        self.policy_kwargs = policy_kwargs
        self.algorithm_kwargs = algorithm_kwargs
        self.device = device
        self.torch_threads = _checks.integer("torch_threads", torch_threads, 1)

    def min_budget(self, dim: int) -> int:
        """Return the smallest budget accepted: the first batch (`tuners.Tuner.min_budget`).

        Parameters
        ----------
        dim : int
            Dimension of the search space.

        Returns
        -------
        int
            Evaluations.
        """
        return self.n_envs

    def _agent_kwargs(self) -> tuple[dict, dict]:
        pk: dict[str, Any] = dict(_DEFAULT_POLICY)
        if self.algorithm not in ("PPO", "A2C"):
            pk.pop("log_std_init")
        pk.update(self.policy_kwargs or {})
        ak: dict[str, Any] = {}
        if self.algorithm == "PPO":
            ak = {"n_steps": 2, "n_epochs": 10, "learning_rate": 1e-3}
        ak.update(self.algorithm_kwargs or {})
        if self.algorithm == "PPO":
            # one minibatch per rollout unless told otherwise (SB3 warns about a remainder)
            ak.setdefault("batch_size", ak["n_steps"] * self.n_envs)
        return pk, ak

    def search(self, problem: Problem) -> None:
        """Search ``problem`` until the budget is spent (`tuners.Tuner.search`).

        Parameters
        ----------
        problem : tuners.base.Problem
            The problem to search.
        """
        try:
            import stable_baselines3 as sb3
            import torch
        except ImportError as exc:  # pragma: no cover - the rl extra
            raise ValueError("tuner 'rl' needs stable-baselines3 and torch "
                             "(pip install 'fohflc-gym[rl]')") from exc
        threads = torch.get_num_threads()
        torch.set_num_threads(self.torch_threads)
        try:
            self._train(problem, sb3)
        finally:
            torch.set_num_threads(threads)

    def _train(self, problem: Problem, sb3) -> None:
        env = _make_vec_env(problem, self.n_envs, self.reward, self.reward_floor)
        pk, ak = self._agent_kwargs()
        # SB3 seeds Python's, numpy's global and torch's generators from one int; draw it from
        # the run's stream so the whole training is a function of the run's seed.
        seed = int(problem.rng.integers(2**31 - 1))
        model = getattr(sb3, self.algorithm)("MlpPolicy", env, policy_kwargs=pk, seed=seed,
                                             device=self.device, verbose=0, **ak)
        model.learn(total_timesteps=problem.remaining)
