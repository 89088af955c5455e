from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from fohflc_gym import validation as check
from fohflc_gym.control import get_kind
from fohflc_gym.control.options import DEFAULT_OPTIONS, OperatorOptions
from fohflc_gym.evaluate import evaluate_batch
from fohflc_gym.scenarios import Scenario, get_scenario
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT
from tuners.space import Space

# Below this COF the reward stops growing: an exact zero error would otherwise give +inf.
COF_FLOOR = 1e-12


class GainTuningEnv(gym.Env):
    """
    ## Description

    Controller tuning as a one-step reinforcement-learning task (Mohan et al., "Optimum Design of
    Fractional-Order Hybrid Fuzzy Logic Controller for a Robotic Manipulator", section 4). The
    agent proposes, in one action, every parameter of a classical controller of the two-link arm,
    of any registered kind (`fohflc_gym.control.KINDS`): e.g. the 18 parameters of the
    fractional-order hybrid fuzzy controller (FOHFLC: 14 scaling gains and the orders delta1,
    gamma1, delta2, gamma2), the 14 gains of its integer-order version (IOHFLC), or the 6 gains
    of two independent PIDs. The controller then runs a whole 4 s
    scenario (RK4 at 1e-4 s, the closed loop integrated as one ODE by default) and the agent is
    rewarded by how well the arm tracked the reference: the objective the paper's cuckoo search
    minimises, the COF of eq. 13, ``IAE1 + IAE2``.

    Each episode is one step, so this is a continuous-armed bandit: a policy learns where good
    parameters lie, and the best action seen is the tuning result. The same objective, with the
    same action mapping, is what ``tuners.get("rl")`` trains on.

    ## Action Space

    ``Box(-1, 1, (d,), float32)`` with d the kind's vector length (``get_kind(controller).layout``:
    18 for ``fohflc``, 14 for ``iohflc``, 6 for ``pid``), each entry normalised to [-1, 1] over
    its bounds: the unit cube of `tuners.space.Space` stretched to [-1, 1], the mapping
    ``tuners.get("rl")`` uses. Gains are log-scaled over [1e-4, 300] (-1 is 1e-4, 0 is 0.1732,
    1 is 300: six decades), fractional orders linear over [1e-4, 0.9999].

    | Num   | Action (fohflc)                                  | -1     | 1      | Scale  |
    |-------|--------------------------------------------------|--------|--------|--------|
    | 0-3   | Kp1, Kr1, Ku1, Kd1 (FOFLC of link 1)              | 1e-4   | 300    | log    |
    | 4-6   | Kp2, Kr2, Ku2 (C-FOFLC feeding link 1)            | 1e-4   | 300    | log    |
    | 7-9   | Kp3, Kr3, Ku3 (C-FOFLC feeding link 2)            | 1e-4   | 300    | log    |
    | 10-13 | Kp4, Kr4, Ku4, Kd2 (FOFLC of link 2)              | 1e-4   | 300    | log    |
    | 14-17 | delta1, gamma1, delta2, gamma2 (operator orders)  | 1e-4   | 0.9999 | linear |

    ``iohflc`` has entries 0-13 only (orders fixed to 1); ``pid`` has Kp1, Ki1, Kd1, Kp2, Ki2,
    Kd2, all log-scaled over [1e-4, 300]; another kind has the entries of its layout.
    Actions outside [-1, 1] are clipped (``info["clipped"]`` says so); a non-finite action, one
    of ``str``, ``bool`` or ``complex`` entries or one of the wrong shape raises ``ValueError``.
    `action_to_params` and
    `params_to_action` convert both ways (e.g. to start from the paper's Table 4 values).

    ## Observation Space

    ``Box(0, 1, (1,), float64)``, always ``[0.0]``: the task has no state to observe.

    ## Rewards

    ``r = -log10(max(COF, 1e-12))``. The log keeps the six decades between a good controller
    (a COF of 1e-3 rad s or less) and a diverging one learnable. A diverging candidate has
    the finite COF of `fohflc_gym.metrics.divergence_penalty` (1e4 to 2e4, lower the
    longer it survived), so its reward is between -4.3 and -4.

    ## Starting State

    Nothing to draw: ``reset`` returns ``[0.0]``. The arm itself starts on the reference at rest
    (docs/design.md) in every evaluation.

    ## Episode End

    Termination after the single step. Truncation never happens.

    ## Arguments

    ```python
    import gymnasium as gym
    import fohflc_gym
    env = gym.make("fohflc_gym/GainTuning-v0", controller="fohflc", scenario="nominal")
    ```

    | Parameter    | Type          | Default      | Description                                  |
    |--------------|---------------|--------------|----------------------------------------------|
    | `controller` | str           | "fohflc"     | a registered kind: "fohflc", "iohflc", "pid" |
    | `scenario`   | str, Scenario | "nominal"    | one of `fohflc_gym.scenarios.SCENARIOS`      |
    | `timing`     | str           | "continuous" | "continuous" or "sampled" (docs/design.md) |
    | `control_dt` | float, None   | None         | sample period for "sampled" [s] (an error    |
    |              |               |              | with "continuous", which would ignore it)    |
    | `weights`    | (float, float)| (1, 1)       | COF weights w1, w2 (eq. 13)                  |
    | `torque_limit`| float        | 20.0         | controller output clip [N m]; `inf`: none    |
    | `options`    | OperatorOptions | defaults   | Oustaloup band and order, integral, coupling |

    ``torque_limit`` defaults to `fohflc_gym.validation.DEFAULT_TORQUE_LIMIT`, the arm
    env's action bound; ``np.inf`` gives the paper's unlimited actuator.

    ``info`` holds ``cof``, ``iae`` (per link), ``diverged``, ``t_end``, ``peak_torque``,
    ``limit_reached``, ``params`` (``{name: value}``), ``x`` (the parameter vector) and
    ``clipped``.

    ## Version History

    * v0: initial version.
    """

    metadata = {"render_modes": []}

    def __init__(self, controller: str = "fohflc", scenario: str | Scenario = "nominal",
                 timing: str = "continuous", control_dt: float | None = None,
                 weights: tuple[float, float] = (1.0, 1.0),
                 options: OperatorOptions = DEFAULT_OPTIONS,
                 render_mode: str | None = None,
                 torque_limit: float = DEFAULT_TORQUE_LIMIT) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode must be None (this env draws nothing), got "
                             f"{render_mode!r}")
        # resolved once; the evaluator is given the kind. Not ``self.spec``: gym.Env.spec is the
        # EnvSpec, which gym.make assigns after construction
        self.kind = get_kind(controller)
        self.layout = self.kind.layout
        self.controller = self.kind.name
        self.scenario = get_scenario(scenario)
        self.timing = check.timing(timing)
        check.control_dt_for_timing(self.timing, control_dt)
        if self.timing == "sampled" and control_dt is not None:
            check.control_dt(control_dt, self.scenario.sim_dt)
        self.control_dt = control_dt
        self.weights = check.weights(weights)
        if not isinstance(options, OperatorOptions):
            raise ValueError(f"options must be an OperatorOptions, got {type(options).__name__}")
        self.options = options
        self.torque_limit = check.torque_limit(torque_limit)
        self.render_mode = None
        d = self.layout.dim
        self.action_space = gym.spaces.Box(-1.0, 1.0, (d,), np.float32)
        self.observation_space = gym.spaces.Box(0.0, 1.0, (1,), np.float64)
        self.space = Space(self.layout.bounds, self.layout.log_scale)
        self._obs = np.zeros(1, dtype=np.float64)

    def action_to_params(self, action) -> np.ndarray:
        """(d,) parameter vector of a normalised action (clipped to [-1, 1] first)."""
        a = np.clip(self._check(action), -1.0, 1.0)
        return self.space.from_unit((a + 1.0) / 2.0)

    def params_to_action(self, x) -> np.ndarray:
        """Normalised action (float32) of a parameter vector (clipped to the bounds)."""
        return (2.0 * self.space.to_unit(self.layout.check(x)) - 1.0).astype(np.float32)

    def _check(self, action) -> np.ndarray:
        # str, bool, complex and None entries are refused by name (a bool array would be cast
        # to 0/1 and a complex one lose its imaginary part with only a warning)
        a = check.array("action", action, finite=False,
                        what="real numbers (normalised parameters in [-1, 1])")
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape} "
                             f"({', '.join(self.layout.names)}), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("action must be finite (got NaN or inf)")
        return a

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return self._obs.copy(), {}

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict]:
        a = self._check(action)
        x = self.action_to_params(a)
        res = evaluate_batch(self.kind, x[None, :], self.scenario, self.timing,
                             self.control_dt, self.options, weights=self.weights,
                             torque_limit=self.torque_limit)[0]
        reward = -float(np.log10(max(res.cof, COF_FLOOR)))
        info = {"cof": res.cof, "iae": res.iae, "diverged": res.diverged, "t_end": res.t_end,
                "peak_torque": res.peak_torque, "limit_reached": res.limit_reached, "x": x,
                "params": dict(zip(self.layout.names, map(float, x), strict=True)),
                "clipped": bool(np.any(np.abs(a) > 1.0))}
        return self._obs.copy(), reward, True, False, info
