"""The 16 named scenarios of the paper's Tables 4-6.

``nominal`` (Table 4); ``m1-5%``, ``m1+5%``, ``m2-5%``, ... ``b11b21+5%`` (Table 5, twelve);
``dist-link1``, ``dist-link2``, ``dist-both`` (Table 6, 1.0 sin(25 t) N m added to the controller
output). Every place that accepts a scenario accepts either one of these names or a
`Scenario`.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from fohflc_gym import validation as check
from fohflc_gym.disturbance import Disturbance
from fohflc_gym.payload import PayloadSchedule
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
            trajectory=Trajectory(tuple(traj["times"]), tuple(map(tuple, traj["positions"]))),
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
