"""The 16 named scenarios of the paper's Tables 4-6.

``nominal`` (Table 4); ``m1-5%``, ``m1+5%``, ``m2-5%``, ... ``b11b21+5%`` (Table 5, twelve);
``dist-link1``, ``dist-link2``, ``dist-both`` (Table 6, 1.0 sin(25 t) N m added to the controller
output). Every place that accepts a scenario accepts either one of these names or a
`Scenario`.

Beside them, for judging learned and tuned controllers on what they never saw: `heldout_family`
(other reference trajectories, start states off the reference, a payload profile and
disturbances none of the 16 has, each with its start state and noise seed), and the noise-seed
blocks that keep tuning, training, checkpoint validation, the judged episodes and the held-out
ones apart (`JUDGED_NOISE_OFFSET`, `VALIDATION_NOISE_OFFSET`, `HELDOUT_NOISE_OFFSET`,
`judged_pairs`, `validation_pairs`).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from fohflc_gym import validation as check
from fohflc_gym.disturbance import Disturbance
from fohflc_gym.payload import STAIRCASE_LEVELS, PayloadSchedule
from fohflc_gym.plant import PlantParams
from fohflc_gym.trajectory import Trajectory

DEFAULT_DURATION = 4.0
DEFAULT_SIM_DT = 1e-4
# The plant of the paper's scenarios: eq. 1 with gravity on joint 1 only (g22 = 0). Eq. 1 as
# printed (PlantParams(), gravity="vertical") cannot reproduce Table 4: with it the paper's IOHFLC
# cannot hold the payload on link 2. Only g22 = 0 (with eqs. 4-5 read as printed) brings all
# four Table 4 IAEs within 1.34x of the paper's, and it matches the direction of every Table 5
# change; see docs/assumptions.md. Pass plant=PlantParams() for eq. 1 as printed.
PAPER_PLANT = PlantParams(gravity="joint1")


@dataclass(frozen=True)
class Scenario:
    """A frozen description of one 4 s run.

    Attributes
    ----------
    name : str
        Identifier.
    plant : PlantParams
        Base plant parameters (Table 1; `PAPER_PLANT` by default).
    scale : tuple[tuple[str, float], ...]
        Multiplicative factors on m1, m2, b11, b21 (Table 5).
    payload : PayloadSchedule
        Payload schedule (Fig. 2).
    disturbance : Disturbance
        Torque disturbance (Table 6).
    trajectory : Trajectory
        Reference via-points (eqs. 15-17).
    duration : float
        Episode length [s].
    sim_dt : float
        RK4 integration step [s].
    table : str
        The paper table and row this scenario reproduces.

    Raises
    ------
    ValueError
        If ``plant`` is not a `PlantParams`, ``duration`` or ``sim_dt`` is not > 0 s,
        ``duration`` is not a whole multiple of ``sim_dt``, or a scale key or factor is bad.
    """

    name: str
    plant: PlantParams = PAPER_PLANT
    scale: tuple[tuple[str, float], ...] = ()
    payload: PayloadSchedule = field(default_factory=PayloadSchedule.staircase)
    disturbance: Disturbance = field(default_factory=Disturbance)
    trajectory: Trajectory = field(default_factory=Trajectory)
    duration: float = DEFAULT_DURATION
    sim_dt: float = DEFAULT_SIM_DT
    table: str = ""

    def __post_init__(self) -> None:
        """Check the fields (see the class's Raises); store the scale factors as floats."""
        if not isinstance(self.plant, PlantParams):
            raise ValueError(f"Scenario.plant must be a PlantParams, got "
                             f"{type(self.plant).__name__}")
        for name in ("duration", "sim_dt"):
            v = getattr(self, name)
            if not (check.is_real(v) and np.isfinite(v) and v > 0):
                raise ValueError(f"Scenario.{name} must be > 0 s, got {v!r}")
        steps = self.duration / self.sim_dt
        if abs(steps - round(steps)) > 1e-9 * steps:
            raise ValueError(f"Scenario.duration ({self.duration}) must be a whole multiple of "
                             f"sim_dt ({self.sim_dt})")
        # the factors are checked by PlantParams.scaled below; "1.05" or True would pass float()
        scale = tuple((str(k), v if not check.is_real(v) else float(v))
                      for k, v in dict(self.scale).items())
        object.__setattr__(self, "scale", scale)
        self.plant_params()  # validates the scale factors

    @property
    def n_steps(self) -> int:
        """Number of RK4 steps in one run."""
        return int(round(self.duration / self.sim_dt))

    def plant_params(self) -> PlantParams:
        """Return the plant parameters with this scenario's scaling applied.

        Returns
        -------
        PlantParams
            ``plant`` with the factors of ``scale``.

        Raises
        ------
        ValueError
            If a scale key is not among m1, m2, b11, b21, or a factor is not > 0.
        """
        unknown = set(dict(self.scale)) - {"m1", "m2", "b11", "b21"}
        if unknown:
            raise ValueError(f"Scenario.scale keys must be among m1, m2, b11, b21, got {unknown}")
        return self.plant.scaled(**dict(self.scale))

    def replace(self, **changes) -> Scenario:
        """Return a copy with some fields changed (``dataclasses.replace``).

        Parameters
        ----------
        **changes
            The fields to change, by name.

        Returns
        -------
        Scenario
            The copy (checked as any scenario).
        """
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Return the scenario as JSON data.

        Returns
        -------
        dict
            Its fields, the plant, payload, disturbance and trajectory as their ``to_dict``.
        """
        return {
            "name": self.name, "table": self.table, "plant": self.plant.to_dict(),
            "scale": dict(self.scale), "payload": self.payload.to_dict(),
            "disturbance": self.disturbance.to_dict(), "trajectory": self.trajectory.to_dict(),
            "duration": self.duration, "sim_dt": self.sim_dt,
        }

    def to_json(self, **kw) -> str:
        """Return `to_dict` as JSON text.

        Parameters
        ----------
        **kw
            Passed on to `json.dumps` (``indent``, ...).

        Returns
        -------
        str
            The JSON text.
        """
        return json.dumps(self.to_dict(), **kw)

    @classmethod
    def from_dict(cls, d: dict) -> Scenario:
        """Build a scenario from what `to_dict` wrote.

        Parameters
        ----------
        d : dict
            The JSON data.

        Returns
        -------
        Scenario
            The scenario.
        """
        pay = dict(d["payload"])
        traj = dict(d["trajectory"])
        dist = dict(d["disturbance"])
        return cls(
            name=d["name"], table=d.get("table", ""), plant=PlantParams(**d["plant"]),
            scale=tuple(d.get("scale", {}).items()),
            payload=PayloadSchedule(tuple(pay["times"]), tuple(pay["values"]), pay["mode"],
                                    pay.get("kind", "custom")),
            disturbance=Disturbance(dist["amplitude"], dist["omega"], tuple(dist["links"]),
                                    dist.get("phase", 0.0)),
            trajectory=Trajectory(tuple(traj["times"]), tuple(map(tuple, traj["positions"])),
                                  traj.get("kind", "cubic")),
            duration=d["duration"], sim_dt=d["sim_dt"],
        )

    @classmethod
    def from_json(cls, s: str) -> Scenario:
        """Build a scenario from what `to_json` wrote.

        Parameters
        ----------
        s : str
            The JSON text.

        Returns
        -------
        Scenario
            The scenario.
        """
        return cls.from_dict(json.loads(s))


def _build() -> dict[str, Scenario]:
    out = {"nominal": Scenario("nominal", table="Table 4")}
    groups = (("m1", ("m1",)), ("m2", ("m2",)), ("m1m2", ("m1", "m2")),
              ("b11", ("b11",)), ("b21", ("b21",)), ("b11b21", ("b11", "b21")))
    for sign, factor, row in (("-", 0.95, "Decrease"), ("+", 1.05, "Increase")):
        for i, (label, keys) in enumerate(groups, start=1):
            name = f"{label}{sign}5%"
            out[name] = Scenario(name, scale=tuple((k, factor) for k in keys),
                                 table=f"Table 5, {row}, Parameter {i}")
    for label, links, row in (("link1", (1,), "Link1"), ("link2", (2,), "Link2"),
                              ("both", (1, 2), "Both links")):
        name = f"dist-{label}"
        out[name] = Scenario(name, disturbance=Disturbance(1.0, 25.0, links),
                             table=f"Table 6, {row}")
    return out


SCENARIOS: dict[str, Scenario] = _build()


def resolve_scenarios(scenarios: str | Iterable[str]) -> list[str]:
    """Resolve scenario names, each once.

    From ``"all"`` (the paper's 16, in order), one name, a comma-separated string or names
    (``"all"`` among them too).

    Parameters
    ----------
    scenarios : str or iterable of str
        What a caller or a command line gave.

    Returns
    -------
    list of str
        The names, in the order given, each once.

    Raises
    ------
    ValueError
        An unknown name (the valid ones listed), or no name at all.
    """
    if isinstance(scenarios, str):
        scenarios = [s for s in scenarios.split(",") if s]
    names: list[str] = []
    for s in scenarios:
        names.extend(SCENARIOS if s == "all" else [get_scenario(s).name])
    if not names:
        raise ValueError(f"no scenario given; use 'all' or names from {', '.join(SCENARIOS)}")
    return list(dict.fromkeys(names))


def get_scenario(scenario: str | Scenario) -> Scenario:
    """Look a scenario up by name (or pass a `Scenario` through).

    Parameters
    ----------
    scenario : str or Scenario
        A name of `SCENARIOS`, or a scenario.

    Returns
    -------
    Scenario
        The scenario.

    Raises
    ------
    ValueError
        For an unknown name, or another type.
    """
    if isinstance(scenario, Scenario):
        return scenario
    try:
        return SCENARIOS[scenario]
    except (KeyError, TypeError):
        raise ValueError(
            f"scenario must be a Scenario or one of {list(SCENARIOS)}, got {scenario!r}"
        ) from None


# --- noise seeds: which episodes belong to what ------------------------------------------------
# An episode's sensor noise is the generator of its reset seed (fohflc_gym.deployment), so a
# (scenario, noise seed) pair names one episode. The blocks below are 1000 wide: run seeds
# (tuning, training) are < SEED_BLOCK.

#: Width of each block of noise seeds; tuning and training seeds are below it.
SEED_BLOCK = 1000
#: Judged episodes: the deployment study evaluates run seed ``s`` with noise seed
#: ``JUDGED_NOISE_OFFSET + s`` on the 16 scenarios (`fohflc.studies.toolkit.EVAL_NOISE_OFFSET`;
#: a test keeps the two equal).
JUDGED_NOISE_OFFSET = 1000
#: The training's own evaluation env is seeded ``seed + 10_000`` (`agents.rl.train.train`).
TRAINING_EVAL_NOISE_OFFSET = 10_000
#: Checkpoint-selection episodes (`validation_pairs`).
VALIDATION_NOISE_OFFSET = 20_000
#: Held-out test episodes (`heldout_family`).
HELDOUT_NOISE_OFFSET = 30_000
#: The validation sets `validation_pairs` builds.
VALIDATION_SETS = ("heldout-noise", "family-noise")


def _is_int(v) -> bool:
    """Tell whether ``v`` is an int or NumPy integer (not a bool)."""
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def judged_pairs(seeds: Iterable[int] = range(SEED_BLOCK)) -> set[tuple[str, int]]:
    """Return the (scenario, noise seed) pairs the deployment study judges.

    Parameters
    ----------
    seeds : iterable of int, default range(SEED_BLOCK)
        Run seeds (tuning or training), each ``0 <= s < SEED_BLOCK``.

    Returns
    -------
    set of tuple of (str, int)
        ``(name, JUDGED_NOISE_OFFSET + s)`` for each of the 16 scenarios and each seed.

    Raises
    ------
    ValueError
        A seed that is not an integer in ``[0, SEED_BLOCK)``.
    """
    out: set[tuple[str, int]] = set()
    for s in seeds:
        if not (_is_int(s) and 0 <= s < SEED_BLOCK):
            raise ValueError(f"seeds must be integers in [0, {SEED_BLOCK}), got {s!r}")
        out.update((name, JUDGED_NOISE_OFFSET + int(s)) for name in SCENARIOS)
    return out


def validation_pairs(kind: str = "heldout-noise", n_episodes: int = 16) -> list[tuple[str, int]]:
    """Return the (scenario, noise seed) episodes a checkpoint is selected on.

    None is judged (`judged_pairs`): the noise seeds are ``VALIDATION_NOISE_OFFSET + k``. The
    start state is the training's (at rest at the reference's start).

    Parameters
    ----------
    kind : str, default "heldout-noise"
        ``"heldout-noise"``: the nominal scenario (the training's) under ``n_episodes`` noise
        seeds; ``"family-noise"``: the 16 scenarios in turn, one noise seed per episode.
    n_episodes : int, default 16
        Episodes per evaluation, ``10 <= n_episodes <= SEED_BLOCK``.

    Returns
    -------
    list of tuple of (str, int)
        The episodes, in the order an evaluation runs them.

    Raises
    ------
    ValueError
        Another ``kind``, or ``n_episodes`` out of range.
    """
    if kind not in VALIDATION_SETS:
        raise ValueError(f"validation must be one of {VALIDATION_SETS}, got {kind!r}")
    if not (_is_int(n_episodes) and 10 <= n_episodes <= SEED_BLOCK):
        raise ValueError(f"n_episodes must be an integer in [10, {SEED_BLOCK}] (>= 10 episodes "
                         f"per checkpoint under noise), got {n_episodes!r}")
    names = ["nominal"] if kind == "heldout-noise" else list(SCENARIOS)
    return [(names[k % len(names)], VALIDATION_NOISE_OFFSET + k) for k in range(n_episodes)]


@dataclass(frozen=True)
class HeldOutCase:
    """One held-out test episode: a scenario, where the arm starts and its noise seed.

    Attributes
    ----------
    scenario : Scenario
        The scenario (trajectory, payload, disturbance none of the 16 has).
    x0 : tuple of float
        Start state (theta1, theta2, dtheta1, dtheta2) [rad, rad/s]; ``reset(options=
        {"state": x0})``.
    noise_seed : int
        The episode's reset seed (its sensor noise), in the held-out block.
    """

    scenario: Scenario
    x0: tuple[float, float, float, float]
    noise_seed: int

    def reset_kwargs(self) -> dict:
        """Return the arguments of the env's ``reset`` for this episode.

        Returns
        -------
        dict
            ``{"seed": noise_seed, "options": {"scenario": scenario, "state": x0}}``.
        """
        return {"seed": self.noise_seed,
                "options": {"scenario": self.scenario, "state": list(self.x0)}}


#: Reference via-points of the held-out family (all start at rest at (0, 0) rad, as the
#: training's, so a start state's offset is its distance from the reference).
HELDOUT_TRAJECTORIES: dict[str, Trajectory] = {
    "quintic": Trajectory(kind="quintic"),  # the training's via-points, the other segment shape
    "via-a": Trajectory((0.0, 1.3, 2.7, 4.0), ((0.0, 0.0), (-0.6, 1.2), (0.7, 2.6), (0.2, 3.2))),
    "via-b": Trajectory((0.0, 1.0, 2.0, 3.0, 4.0),
                        ((0.0, 0.0), (0.8, -0.5), (1.2, 0.9), (0.4, 1.8), (0.9, 1.1))),
    "via-b-quintic": Trajectory((0.0, 1.0, 2.0, 3.0, 4.0),
                                ((0.0, 0.0), (0.8, -0.5), (1.2, 0.9), (0.4, 1.8), (0.9, 1.1)),
                                kind="quintic"),
}
#: Start states, 0.05 rad off the reference's start on one or both joints, at rest.
HELDOUT_OFFSETS = ((0.05, 0.0, 0.0, 0.0), (0.0, 0.05, 0.0, 0.0), (-0.05, -0.05, 0.0, 0.0),
                   (0.05, -0.05, 0.0, 0.0))
#: Payload profiles none of the 16 has (they all carry the Fig. 2 staircase, which domain
#: randomisation only scales): picking up instead of putting down, and one heavy mass.
HELDOUT_PAYLOADS: dict[str, PayloadSchedule] = {
    "ramp-up": PayloadSchedule.ramp(STAIRCASE_LEVELS[-1], STAIRCASE_LEVELS[0]),
    "heavy": PayloadSchedule.constant(0.8),
}
#: Disturbances none of the 16 has (theirs: 1.0 sin(25 t) N m).
HELDOUT_DISTURBANCES: dict[str, Disturbance] = {
    "none": Disturbance(),
    "slow-both": Disturbance(0.5, 8.0, (1, 2)),
    "fast-link1": Disturbance(1.5, 40.0, (1,), 1.5707963267948966),
}
_HELDOUT_GRID = (("quintic", "ramp-up", "none"), ("quintic", "heavy", "slow-both"),
                 ("via-a", "ramp-up", "fast-link1"), ("via-a", "heavy", "none"),
                 ("via-b", "ramp-up", "slow-both"), ("via-b", "heavy", "fast-link1"),
                 ("via-b-quintic", "ramp-up", "fast-link1"), ("via-b-quintic", "heavy", "none"))


def heldout_scenarios() -> dict[str, Scenario]:
    """Return the held-out family's scenarios, by name.

    Each is a reference of `HELDOUT_TRAJECTORIES`, a payload of `HELDOUT_PAYLOADS` and a
    disturbance of `HELDOUT_DISTURBANCES` on the paper's plant; none shares its trajectory with
    the 16 (all of which follow the training's), and none its payload profile.

    Returns
    -------
    dict of str to Scenario
        Eight scenarios, named ``heldout-<trajectory>-<payload>-<disturbance>``.
    """
    out = {}
    for traj, pay, dist in _HELDOUT_GRID:
        name = f"heldout-{traj}-{pay}-{dist}"
        out[name] = Scenario(name, payload=HELDOUT_PAYLOADS[pay],
                             disturbance=HELDOUT_DISTURBANCES[dist],
                             trajectory=HELDOUT_TRAJECTORIES[traj], table="held-out")
    return out


def heldout_family(n_noise_seeds: int = 1) -> list[HeldOutCase]:
    """Return the held-out test episodes: scenarios, start states and noise seeds.

    Tuned and trained entries never see these: each case's trajectory, start state (0.05 rad
    off the reference) and noise seed (``HELDOUT_NOISE_OFFSET + j``) differ from those of
    tuning, training, validation (`validation_pairs`) and the judged 16 (`judged_pairs`).

    Parameters
    ----------
    n_noise_seeds : int, default 1
        Episodes per scenario, each under its own noise seed (``8 * n_noise_seeds <=
        SEED_BLOCK``).

    Returns
    -------
    list of HeldOutCase
        ``8 * n_noise_seeds`` cases, scenario by scenario; the start states cycle through
        `HELDOUT_OFFSETS`.

    Raises
    ------
    ValueError
        ``n_noise_seeds`` not a positive integer, or too many for the held-out block.
    """
    scen = list(heldout_scenarios().values())
    if not (_is_int(n_noise_seeds) and 1 <= n_noise_seeds <= SEED_BLOCK // len(scen)):
        raise ValueError(f"n_noise_seeds must be an integer in [1, {SEED_BLOCK // len(scen)}], "
                         f"got {n_noise_seeds!r}")
    cases = []
    for i, sc in enumerate(scen):
        for k in range(n_noise_seeds):
            j = i * n_noise_seeds + k
            cases.append(HeldOutCase(sc, HELDOUT_OFFSETS[j % len(HELDOUT_OFFSETS)],
                                     HELDOUT_NOISE_OFFSET + j))
    return cases
