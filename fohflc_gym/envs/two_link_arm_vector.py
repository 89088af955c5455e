from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba import njit, prange

from fohflc_gym import validation as check
from fohflc_gym.control.kernels import no_controller
from fohflc_gym.deployment import DEFAULT_VELOCITY_CUTOFF, DEP_DELAY, Deployment
from fohflc_gym.engine import (
    DEFAULT_MAX_ANGLE,
    DEFAULT_MAX_RATE,
    OBS_DIM,
    WORK_ROWS,
    actuate,
    advance_held,
    measure,
    measure_state_size,
    observe,
    step_arms,
    step_arms_parallel,
)
from fohflc_gym.envs._arm_config import DEFAULT_CONTROL_DT, ArmConfig, _with_gravity, check_delay
from fohflc_gym.metrics import divergence_penalty
from fohflc_gym.scenarios import SCENARIOS, Scenario, get_scenario
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

__all__ = ["RANDOMIZE_KEYS", "TwoLinkArmVectorEnv", "randomized_scenario", "sub_env_generators"]

# Below this many arms one thread is faster than waking numba's pool (measured in
# benchmarks/bench_env.py on 2 cores).
PARALLEL_MIN_ENVS = 32
#: What ``randomize=`` may scale, in the order the factors are drawn: the link masses m1, m2
#: and joint frictions b11, b21 (Table 1), the payload masses (Fig. 2) and the disturbance
#: amplitude (Table 6).
RANDOMIZE_KEYS = ("m1", "m2", "b11", "b21", "payload", "disturbance")
_MAY_VANISH = ("payload", "disturbance")  # factors >= 0; the plant's > 0


def randomized_scenario(scenario: str | Scenario, factors: dict[str, float]) -> Scenario:
    """``scenario`` with the factors of a domain-randomised episode applied.

    Parameters
    ----------
    scenario
        a scenario name or `fohflc_gym.scenarios.Scenario`
    factors
        ``{key: factor}`` [-], keys among `RANDOMIZE_KEYS`: ``m1``, ``m2``,
        ``b11``, ``b21`` (> 0) multiply the scenario's own scale factors (Table 5), ``payload``
        (>= 0) every payload mass [kg] of its schedule (Fig. 2), ``disturbance`` (>= 0) its
        amplitude [N m] (Table 6; zero stays zero: a scenario without one gets none)

    Returns
    -------
    Scenario
        the scenario of that episode, named ``"<name>~randomized"``

    Raises
    ------
    ValueError
        an unknown key or a factor out of its range, naming it
    """
    sc = get_scenario(scenario)
    unknown = sorted(set(factors) - set(RANDOMIZE_KEYS))
    if unknown:
        raise ValueError(f"randomize keys must be among {list(RANDOMIZE_KEYS)}, got {unknown}")
    f = {k: check.real(f"randomize[{k!r}]", v, low=0.0, strict_low=k not in _MAY_VANISH)
         for k, v in factors.items()}
    scale = dict(sc.scale)
    for k in ("m1", "m2", "b11", "b21"):
        if k in f:
            scale[k] = scale.get(k, 1.0) * f[k]
    pay = sc.payload
    if "payload" in f:
        pay = dataclasses.replace(pay, values=tuple(v * f["payload"] for v in pay.values),
                                  kind="custom")
    dist = sc.disturbance
    if "disturbance" in f:
        dist = dataclasses.replace(dist, amplitude=dist.amplitude * f["disturbance"])
    return sc.replace(name=f"{sc.name}~randomized", scale=tuple(scale.items()), payload=pay,
                      disturbance=dist)


def _seed_sequence(seed) -> np.random.SeedSequence:
    if seed is None:
        return np.random.SeedSequence()
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be None, an integer >= 0 or a list of them, got {seed!r}")
    return np.random.SeedSequence(int(seed))


def sub_env_generators(seed, num_envs: int) -> list[tuple[np.random.Generator,
                                                           np.random.Generator]]:
    """The generators of the sub-envs after ``reset(seed=seed)``: per sub-env (noise, draws).

    An int ``s`` spawns ``num_envs`` children of ``np.random.SeedSequence(s)``; sub-env ``i``
    draws its reset noise and sensor noise from ``Generator(PCG64(child_i))`` -- exactly what a
    ``TwoLinkArm-v0`` whose ``np_random`` is that generator draws -- and its episode's scenario
    and randomisation factors from ``Generator(PCG64(child_i.spawn(1)[0]))``, a stream of its
    own (so a scenario distribution does not shift the noise). Seeds 0 and 1 share no stream
    (``s + i`` seeding would give run 0's sub-env 1 the stream of run 1's sub-env 0). A list
    gives every sub-env its own seed: ``SeedSequence(seed[i])`` in place of ``child_i`` (the
    noise is then ``gymnasium.utils.seeding.np_random(seed[i])``'s, as ``SyncVectorEnv`` and
    SB3's ``DummyVecEnv`` seed); ``None`` entries draw fresh entropy.

    Parameters
    ----------
    seed
        an int >= 0 or a list of ``num_envs`` ints >= 0 or None
    num_envs
        the number of sub-envs

    Raises
    ------
    ValueError
        a seed out of range, or a list of another length
    """
    if isinstance(seed, (list, tuple)):
        if len(seed) != num_envs:
            raise ValueError(f"seed must be an int or a list of {num_envs} seeds, got "
                             f"{len(seed)}")
        seqs = [_seed_sequence(s) for s in seed]
    elif seed is None or isinstance(seed, (bool, np.bool_)) \
            or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be None, an int or a list of {num_envs} seeds, got "
                         f"{seed!r}")
    else:
        seqs = _seed_sequence(seed).spawn(num_envs)
    return [(np.random.Generator(np.random.PCG64(ss)),
             np.random.Generator(np.random.PCG64(ss.spawn(1)[0]))) for ss in seqs]


# -- compiled helpers: per-row deployment conditions and per-row scenario tables ---------------

@njit(cache=True)
def _measure_rows(obs, J, dep, noise, hist, u_prev, ms, mask) -> None:
    """``engine.measure`` on every masked row: row ``i``'s sample ``J[i]`` (incremented), its
    normals ``noise[i]``, ring buffer ``hist[i]``, last applied torque ``u_prev[i]`` and
    measurement-path state ``ms[i]``."""
    for i in range(obs.shape[0]):
        if mask[i]:
            measure(obs[i], J[i], dep, noise[i], hist[i], u_prev[i], ms[i])
            J[i] += 1


@njit(cache=True)
def _actuate_rows(tau, torque_limit, dep, u_prev, mask) -> None:
    """``engine.actuate`` on every masked row of ``tau`` (N, 2), replaced by the applied
    torque; ``u_prev[i]`` is row ``i``'s previous applied torque (updated)."""
    for i in range(tau.shape[0]):
        if mask[i]:
            tau[i, 0], tau[i, 1] = actuate(tau[i, 0], tau[i, 1], torque_limit, dep, u_prev[i])


@njit(cache=True)
def _observe_rows(X, K, sim_dt, TRAJ, obs, mask) -> None:
    for i in range(X.shape[0]):
        if mask[i]:
            observe(X[i], K[i] * sim_dt, TRAJ[i], obs[i])


@njit(cache=True)
def _step_row(i, X, K, tau, n_sub, n_end, sim_dt, PLANT, PAY, DIST, TRAJ, max_angle, max_rate,
              ctrl, work, iae, diverged, obs) -> None:
    # engine._step_one with row i's own tables (its episode's scenario)
    K[i], diverged[i] = advance_held(X[i], K[i], n_sub, n_end, tau[i, 0], tau[i, 1], sim_dt,
                                     PLANT[i], PAY[i], DIST[i], TRAJ[i], max_angle, max_rate,
                                     ctrl, work[i], iae[i])
    observe(X[i], K[i] * sim_dt, TRAJ[i], obs[i])


@njit(cache=True)
def _step_rows(X, K, tau, n_sub, n_end, sim_dt, PLANT, PAY, DIST, TRAJ, max_angle, max_rate,
               ctrl, work, iae, diverged, obs) -> None:
    """``engine.step_arms`` with per-row tables (N, ...): every arm its own plant."""
    for i in range(X.shape[0]):
        _step_row(i, X, K, tau, n_sub, n_end, sim_dt, PLANT, PAY, DIST, TRAJ, max_angle,
                  max_rate, ctrl, work, iae, diverged, obs)


@njit(cache=True, parallel=True)
def _step_rows_parallel(X, K, tau, n_sub, n_end, sim_dt, PLANT, PAY, DIST, TRAJ, max_angle,
                        max_rate, ctrl, work, iae, diverged, obs) -> None:
    for i in prange(X.shape[0]):
        _step_row(i, X, K, tau, n_sub, n_end, sim_dt, PLANT, PAY, DIST, TRAJ, max_angle,
                  max_rate, ctrl, work, iae, diverged, obs)


def _tables_of(sc: Scenario) -> tuple[np.ndarray, ...]:
    return (sc.plant_params().as_array(), sc.payload.as_array(), sc.disturbance.as_array(),
            sc.trajectory.as_array())


def _check_scenarios(scenarios) -> list[Scenario]:
    if isinstance(scenarios, str):
        if scenarios != "all":
            raise ValueError(f"scenarios must be 'all' or a list of scenario names or Scenario "
                             f"objects, got {scenarios!r}")
        scenarios = list(SCENARIOS)
    if isinstance(scenarios, Scenario) or not hasattr(scenarios, "__len__") \
            or len(scenarios) == 0:
        raise ValueError(f"scenarios must be 'all' or a non-empty list of scenario names or "
                         f"Scenario objects, got {scenarios!r}")
    out = []
    for i, sc in enumerate(scenarios):
        try:
            out.append(get_scenario(sc))
        except ValueError:
            raise ValueError(f"scenarios[{i}] must be a Scenario or one of {list(SCENARIOS)}, "
                             f"got {sc!r}") from None
    if len({sc.duration for sc in out}) > 1:
        raise ValueError(f"scenarios must share one duration [s] (the episode length), got "
                         f"{sorted({sc.duration for sc in out})}")
    return out


def _check_randomize(randomize) -> tuple[tuple[str, float, float], ...]:
    if not isinstance(randomize, dict) or not randomize:
        raise ValueError(f"randomize must be a non-empty dict {{key: (low, high)}} with keys "
                         f"among {list(RANDOMIZE_KEYS)}, got {randomize!r}")
    unknown = sorted(set(randomize) - set(RANDOMIZE_KEYS))
    if unknown:
        raise ValueError(f"randomize keys must be among {list(RANDOMIZE_KEYS)}, got {unknown}")
    out = []
    for k in RANDOMIZE_KEYS:  # a fixed draw order, whatever the dict's
        if k not in randomize:
            continue
        r = randomize[k]
        if isinstance(r, (str, bytes)) or not hasattr(r, "__len__") or len(r) != 2:
            raise ValueError(f"randomize[{k!r}] must be (low, high), two factors > 0, got {r!r}")
        # a payload or disturbance may vanish; a link mass or friction may not
        zero_ok = k in _MAY_VANISH
        lo = check.real(f"randomize[{k!r}][0]", r[0], low=0.0, strict_low=not zero_ok)
        hi = check.real(f"randomize[{k!r}][1]", r[1], low=0.0, strict_low=not zero_ok)
        if hi < lo:
            raise ValueError(f"randomize[{k!r}] must have low <= high, got {r!r}")
        out.append((k, lo, hi))
    return tuple(out)


class TwoLinkArmVectorEnv(VectorEnv):
    """``num_envs`` copies of `fohflc_gym.envs.two_link_arm.TwoLinkArmEnv` stepped in one
    compiled call.

    Made by ``gym.make_vec("fohflc_gym/TwoLinkArm-v0", num_envs=N,
    vectorization_mode="vector_entry_point", **kwargs)`` with the single env's arguments (see its
    docstring for spaces, reward and episode end) and those below. Each copy has its own clock,
    so episodes end independently and are reset by Gymnasium's autoreset:
    ``autoreset_mode="next_step"`` (default, ``AutoresetMode.NEXT_STEP``): the step after an
    episode ends returns the reset observation, reward 0 and ``terminated = truncated = False``,
    and ignores that env's action; ``"same_step"`` (``AutoresetMode.SAME_STEP``, what
    stable-baselines3's VecEnv expects): the step that ends an episode already returns the reset
    observation, with the last one in ``infos["final_obs"]`` and that env's final ``iae``,
    ``cof``, ``effort``, ``torque_variation``, ``diverged``, ``t`` (and ``scenario``,
    ``factors``) in ``infos["final_info"]``.

    ## Deployment conditions

    ``torque_rate_limit``, ``encoder_resolution``, ``sensor_noise`` and ``delay`` are the single
    env's (`fohflc_gym.deployment`), applied per copy exactly as ``TwoLinkArm-v0`` applies
    them: each copy's observation is measured by ``engine.measure`` with its own delay buffer
    and its own noise (four normals per step from its own generator), its torque slewed by
    ``engine.actuate`` from its own previous one. ``deployment=`` gives them at once: a
    `fohflc_gym.deployment.Deployment`, a profile name (``"industrial"``, ``"hobby"``,
    ``"ideal"``, its delay counted in this env's ``control_dt``) or a dict with an optional
    ``"profile"`` and fields replacing its values (``Deployment.resolve``); not together with
    the individual arguments. A Deployment's ``noise_seed`` is not used: the noise comes from
    the generators of ``reset(seed=...)``.

    ## Scenario distribution

    ``scenarios=["nominal", "dist-both", ...]`` (or ``"all"``, the paper's 16; names or
    `fohflc_gym.scenarios.Scenario` objects of one duration): each copy draws one
    uniformly at every reset, its own episode's plant, payload and disturbance.
    ``randomize={"payload": (0.5, 1.5), "m1": (0.9, 1.1), ...}`` (domain randomisation): each
    copy draws a factor uniformly in each range at every reset and scales its episode's scenario
    by them (`randomized_scenario`; keys `RANDOMIZE_KEYS`: ``m1``, ``m2``, ``b11``,
    ``b21``, ``payload`` masses, ``disturbance`` amplitude). With both, the factors scale the
    drawn scenario. ``scenarios`` and ``scenario`` exclude each other (``scenario`` left at its
default, ``None``, means ``"nominal"``): one given beside the other is refused, not dropped.
``infos`` then
    holds ``scenario`` (N,), the names of the copies' current scenarios, and ``factors``
    ``{key: (N,)}``. ``reset(options={"scenario": ...})`` is refused with a distribution.

    ## Seeding

    ``reset(seed=s)`` with an int spawns one child of ``np.random.SeedSequence(s)`` per copy
    (`sub_env_generators`): the copies are independent, and runs with seeds 0 and 1
    share no stream. Copy ``i`` draws its reset noise and sensor noise as a ``TwoLinkArm-v0``
    whose ``np_random`` is ``Generator(PCG64(child_i))``, and its scenario and factors from a
    stream of its own. A list of seeds seeds copy ``i`` with ``seed[i]`` (SB3's and
    ``SyncVectorEnv``'s convention: the same noise as a single env reset with that seed).

    ``infos`` holds arrays ``t``, ``iae`` (N, 2), ``cof``, ``torque`` (N, 2; applied, after the
    clip and the slew limit), ``saturated`` (N, 2), ``diverged``, and, each copy's episode so
    far as in ``TwoLinkArm-v0``'s info table, ``effort`` [N^2 m^2 s] and ``torque_variation``
    [N m] (N,), bit for bit the single env's.

    ## Arguments

    Those of ``TwoLinkArm-v0`` (scenario, control_dt, sim_dt, torque_limit, weights, max_angle,
    max_rate, reset_noise_scale, gravity, torque_rate_limit, encoder_resolution, sensor_noise,
    delay, predictor, velocity, velocity_cutoff), and:

    | Parameter        | Type                 | Default     | Description                          |
    |------------------|----------------------|-------------|--------------------------------------|
    | `num_envs`       | int                  | 1           | copies, >= 1                         |
    | `deployment`     | Deployment, str, dict| None        | the four conditions at once (above)  |
    | `scenarios`      | list, "all", None    | None        | one drawn per episode per copy       |
    | `randomize`      | dict, None           | None        | {key: (low, high)} factors [-]       |
    | `autoreset_mode` | str, AutoresetMode   | "next_step" | or "same_step" (SB3)                 |

    ## Version History

    * v0: initial version; then the deployment conditions, ``scenarios``, ``randomize``,
      ``infos["torque"]`` and the ``SeedSequence`` seeding of an int seed (it was ``s + i``)
      were added; the defaults change nothing else. Later ``infos["effort"]`` and
      ``infos["torque_variation"]`` (episode so far, also in ``final_info``) were added.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, scenario=None,
                 control_dt: float = DEFAULT_CONTROL_DT, sim_dt: float | None = None,
                 torque_limit: float = DEFAULT_TORQUE_LIMIT, weights=(1.0, 1.0),
                 max_angle: float = DEFAULT_MAX_ANGLE, max_rate: float = DEFAULT_MAX_RATE,
                 reset_noise_scale: float = 0.0, render_mode: str | None = None,
                 gravity: str | None = None, torque_rate_limit: float = np.inf,
                 encoder_resolution: float = 0.0, sensor_noise=(0.0, 0.0), delay: float = 0.0,
                 predictor: str = "none", velocity: str = "sensor",
                 velocity_cutoff: float = DEFAULT_VELOCITY_CUTOFF, deployment=None,
                 scenarios=None, randomize=None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP) -> None:
        modes = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}
        mode = (autoreset_mode if isinstance(autoreset_mode, AutoresetMode)
                else modes.get(autoreset_mode))
        if mode not in modes.values():
            raise ValueError(f"autoreset_mode must be one of {list(modes)}, got "
                             f"{autoreset_mode!r}")
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        if (isinstance(num_envs, (bool, np.bool_))
                or not (isinstance(num_envs, (int, np.integer)) and num_envs >= 1)):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError("render_mode is not supported by the vector env; render a single "
                             "TwoLinkArm-v0 instead")
        if scenario is not None and scenarios is not None:
            raise ValueError(f"scenario and scenarios exclude each other (each copy draws its "
                             f"episode's scenario from scenarios): got scenario={scenario!r} "
                             f"and scenarios={scenarios!r}; give one of them")
        choices = None if scenarios is None else _check_scenarios(scenarios)
        self.randomize = None if randomize is None else _check_randomize(randomize)
        self.num_envs = n = int(num_envs)
        first = choices[0] if choices is not None else "nominal" if scenario is None else scenario
        cfg = ArmConfig.build(first, control_dt, sim_dt,
                              torque_limit, weights, max_angle, max_rate, reset_noise_scale,
                              gravity)
        given = Deployment(torque_rate_limit=torque_rate_limit,
                           encoder_resolution=encoder_resolution, sensor_noise=sensor_noise,
                           delay=delay, predictor=predictor, velocity=velocity,
                           velocity_cutoff=velocity_cutoff)
        if deployment is not None:
            if given != Deployment():
                raise ValueError("deployment= and the individual conditions (torque_rate_limit, "
                                 "encoder_resolution, sensor_noise, delay, predictor, velocity, "
                                 "velocity_cutoff) exclude each other: give the changed fields "
                                 "in a dict with the profile")
            given = Deployment.resolve(deployment, cfg.control_dt)
        check_delay(given, cfg.scenario, cfg.control_dt, cfg.n_sub)  # whole periods, < episode
        self.config = cfg = dataclasses.replace(cfg, deployment=given)
        self.render_mode = None
        self.single_action_space = cfg.action_space()
        self.single_observation_space = cfg.observation_space()
        self.action_space = batch_space(self.single_action_space, n)
        self.observation_space = batch_space(self.single_observation_space, n)
        # the scenarios a copy draws from, on the env's sim_dt and gravity
        self.scenarios = None if choices is None else [
            _with_gravity(sc.replace(sim_dt=check.sim_dt(cfg.sim_dt, sc.duration)), gravity)
            for sc in choices]
        self._per_env = self.scenarios is not None or self.randomize is not None
        pool = self.scenarios if self.scenarios is not None else [cfg.scenario]
        self._pool_tables = [_tables_of(sc) for sc in pool]
        widths = [max(t[j].size for t in self._pool_tables) for j in range(4)]
        self._T = tuple(np.zeros((n, w)) for w in widths)
        self._fill_all(self._pool_tables[0])
        self._episode_names = np.array([pool[0].name] * n, dtype=object)
        keys = () if self.randomize is None else tuple(k for k, _, _ in self.randomize)
        self._factors = np.ones((n, len(keys)))
        self._w = np.asarray(cfg.weights)
        self._tables = cfg.tables()
        self._x = np.zeros((n, 4))
        self._k = np.zeros(n, dtype=np.int64)
        self._ctrl = no_controller()
        self._work = np.empty((n, WORK_ROWS, 4))
        self._iae_step = np.zeros((n, 2))
        self._iae = np.zeros((n, 2))
        self._div = np.zeros(n, dtype=np.bool_)
        self._obs = np.zeros((n, OBS_DIM))
        self._tau = np.zeros((n, 2))
        self._effort = np.zeros(n)      # per copy, episode so far [N^2 m^2 s]
        self._variation = np.zeros(n)   # per copy, episode so far [N m]
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._dep = given.as_array(cfg.control_dt, cfg.sim_dt)
        # per copy: the ring buffer of its last delay + 1 measurements, its sample count, its
        # previous applied torque and its measurement-path state (engine.measure / actuate)
        self._hist = np.zeros((n, int(self._dep[DEP_DELAY]) + 1, 4))
        self._ms = np.zeros((n, measure_state_size(int(self._dep[DEP_DELAY]))))
        self._j = np.zeros(n, dtype=np.int64)
        self._u_prev = np.zeros((n, 2))
        self._noise = np.zeros((n, 4))
        gens = [(np.random.Generator(np.random.PCG64()), np.random.Generator(np.random.PCG64()))
                for _ in range(n)]
        self._rngs = [g for g, _ in gens]
        self._draws = [d for _, d in gens]
        if n >= PARALLEL_MIN_ENVS:
            self._kernel, self._row_kernel = step_arms_parallel, _step_rows_parallel
        else:
            self._kernel, self._row_kernel = step_arms, _step_rows

    @property
    def deployment(self) -> Deployment:
        """The sensor and actuator conditions of every copy."""
        return self.config.deployment

    def _fill_all(self, tabs) -> None:
        for T, t in zip(self._T, tabs, strict=True):
            T[:] = 0.0
            T[:, :t.size] = t

    def _draw_episode(self, i: int) -> None:
        """Copy ``i``'s scenario and factors for the episode it starts (its own stream)."""
        rng = self._draws[i]
        j = int(rng.integers(len(self._pool_tables))) if self.scenarios is not None else 0
        sc = self.scenarios[j] if self.scenarios is not None else self.config.scenario
        tabs = self._pool_tables[j]
        if self.randomize is not None:
            f = {k: float(rng.uniform(lo, hi)) for k, lo, hi in self.randomize}
            self._factors[i] = list(f.values())
            sc = randomized_scenario(sc, f)
            tabs = _tables_of(sc)
        self._episode_names[i] = sc.name
        for T, t in zip(self._T, tabs, strict=True):
            T[i] = 0.0
            T[i, :t.size] = t

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None):
        # Check everything (options and seeds) before touching the envs: a reset that raises
        # leaves every copy, its physics and its generator exactly as they were.
        cfg, x = self.config.for_episode(options)
        if self._per_env and options and options.get("scenario") is not None:
            raise ValueError("options['scenario'] cannot be combined with scenarios= or "
                             "randomize= (each copy draws its episode's scenario)")
        tables = cfg.tables()
        if seed is not None:
            gens = sub_env_generators(seed, self.num_envs)
            # the env's own generator: a separate object (copy 0 draws from its own)
            first = seed[0] if isinstance(seed, (list, tuple)) else seed
            if first is not None:
                self._np_random = np.random.Generator(np.random.PCG64(
                    np.random.SeedSequence(int(first))))
                self._np_random_seed = int(first)
            self._rngs = [g for g, _ in gens]
            self._draws = [d for _, d in gens]
        self.config = cfg
        self._tables = tables
        if not self._per_env:
            self._fill_all(tables)
            self._episode_names[:] = cfg.scenario.name
        self._reset_envs(np.ones(self.num_envs, dtype=np.bool_), x)
        return self._obs.copy(), self._infos(np.zeros((self.num_envs, 2), bool))

    def _reset_envs(self, mask: np.ndarray, x: np.ndarray | None = None) -> None:
        x = np.zeros(4) if x is None else x
        for i in np.flatnonzero(mask):
            if self._per_env:
                self._draw_episode(int(i))
            self._x[i] = self.config.initial_state(x, self._rngs[i])
        self._k[mask] = 0
        self._iae[mask] = 0.0
        self._tau[mask] = 0.0
        self._effort[mask] = 0.0
        self._variation[mask] = 0.0
        self._autoreset[mask] = False
        self._u_prev[mask] = 0.0
        self._ms[mask] = 0.0
        self._j[mask] = 0
        _observe_rows(self._x, self._k, self.config.sim_dt, self._T[3], self._obs, mask)
        self._measure(mask)

    def _measure(self, mask: np.ndarray) -> None:
        """What each masked copy's controller sees of its state just observed."""
        dep = self.config.deployment
        if dep.ideal:
            return
        if dep.noisy:
            for i in np.flatnonzero(mask):
                self._noise[i] = self._rngs[i].standard_normal(4)
        _measure_rows(self._obs, self._j, self._dep, self._noise, self._hist, self._u_prev,
                      self._ms, mask)

    def step(self, actions):
        cfg = self.config
        tau, sat = cfg.clip_action(actions, (self.num_envs, 2))
        resetting = self._autoreset.copy()
        moving = ~resetting
        if not cfg.deployment.ideal:
            _actuate_rows(tau, cfg.torque_limit, self._dep, self._u_prev, moving)
        # An env being reset does not move: hold it at its end index so the kernel does nothing.
        k_saved = self._k.copy()
        self._k[resetting] = cfg.n_end
        if self._per_env:
            plant_p, pay, dist, traj = self._T
            kernel = self._row_kernel
        else:
            plant_p, pay, dist, traj = self._tables
            kernel = self._kernel
        kernel(self._x, self._k, tau, cfg.n_sub, cfg.n_end, cfg.sim_dt, plant_p, pay, dist, traj,
               cfg.max_angle, cfg.max_rate, self._ctrl, self._work, self._iae_step, self._div,
               self._obs)
        self._k[resetting] = k_saved[resetting]
        self._measure(moving)
        self._add_effort(tau, self._k - k_saved, moving)
        self._tau[:] = tau
        cost_before = self._cost(self._iae)
        self._iae += self._iae_step
        rewards = -self._cost(self._iae_step)
        div = self._div.copy()
        if div.any():
            t_div = self._k[div] * cfg.sim_dt
            rewards[div] = -(divergence_penalty(t_div, cfg.scenario.duration) - cost_before[div])
        terminated = div & moving
        truncated = (self._k >= cfg.n_end) & ~div & moving
        if resetting.any():
            self._reset_envs(resetting)
            rewards[resetting] = 0.0
            sat[resetting] = False
        done = terminated | truncated
        infos = self._infos(sat)
        infos["diverged"] = terminated.copy()
        if terminated.any():
            infos["cof"][terminated] = divergence_penalty(self._k[terminated] * cfg.sim_dt,
                                                          cfg.scenario.duration)
        if self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP:
            if done.any():
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(done):
                    final_obs[i] = self._obs[i].copy()
                infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
                keys = ["t", "iae", "cof", "effort", "torque_variation", "diverged"] + (
                    ["scenario", "factors"] if self._per_env else [])
                infos["final_info"] = {k: _copy(infos[k]) for k in keys}
                infos["_final_info"] = done.copy()
                self._reset_envs(done)
        else:
            self._autoreset = done
        return self._obs.copy(), rewards, terminated, truncated, infos

    def _add_effort(self, tau: np.ndarray, n_steps: np.ndarray, rows: np.ndarray) -> None:
        """Add each moving copy's step to its effort and variation: the single env's (and the
        sampled engine's) operations, elementwise, from the previous applied torque."""
        prev = self._tau
        var = np.abs(tau[:, 0] - prev[:, 0]) + np.abs(tau[:, 1] - prev[:, 1])
        eff = (tau[:, 0] * tau[:, 0] + tau[:, 1] * tau[:, 1]) * (n_steps * self.config.sim_dt)
        self._variation[rows] += var[rows]
        self._effort[rows] += eff[rows]

    def _cost(self, iae: np.ndarray) -> np.ndarray:
        # Elementwise, not ``iae @ w``: BLAS kernels differ across CPUs (see TwoLinkArmEnv).
        return iae[:, 0] * self._w[0] + iae[:, 1] * self._w[1]

    def _infos(self, sat: np.ndarray) -> dict[str, Any]:
        cof = self._cost(self._iae)
        out: dict[str, Any] = {
            "t": self._k * self.config.sim_dt, "iae": self._iae.copy(), "cof": cof,
            "torque": self._tau.copy(), "saturated": sat,
            "diverged": np.zeros(self.num_envs, dtype=np.bool_), "effort": self._effort.copy(),
            "torque_variation": self._variation.copy()}
        if self._per_env:
            out["scenario"] = self._episode_names.copy()
            keys = () if self.randomize is None else [k for k, _, _ in self.randomize]
            out["factors"] = {k: self._factors[:, c].copy() for c, k in enumerate(keys)}
        return out


def _copy(v):
    return {k: a.copy() for k, a in v.items()} if isinstance(v, dict) else v.copy()
