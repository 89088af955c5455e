"""The paper's IAE figures (Tables 4-6), kept as data with their source table and row."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources


@dataclass(frozen=True)
class PaperIAE:
    """One printed figure pair: IAE of link 1 and link 2 [rad s] for a controller and scenario.

    Attributes
    ----------
    scenario : str
        The project's scenario name.
    table : str
        Where the paper prints it (e.g. ``"Table 5"``).
    row : str
        The row label as printed.
    controller : str
        ``"fohflc"``, ``"iohflc"`` or ``"pid"``.
    iae1 : float
        IAE of link 1 [rad s].
    iae2 : float
        IAE of link 2 [rad s].
    """

    scenario: str
    table: str
    row: str
    controller: str
    iae1: float
    iae2: float


@lru_cache(maxsize=1)
def paper_iae() -> tuple[PaperIAE, ...]:
    """Return every figure of Tables 4-6 (48 rows: 16 scenarios x 3 controllers).

    Returns
    -------
    tuple of PaperIAE
        The rows of ``fohflc_gym/data/paper_iae.csv``, in its order (read once, then cached).
    """
    text = resources.files("fohflc_gym").joinpath("data/paper_iae.csv").read_text()
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    return tuple(PaperIAE(r["scenario"], r["table"], r["row"], r["controller"],
                          float(r["iae1"]), float(r["iae2"])) for r in csv.DictReader(lines))


def lookup(scenario: str, controller: str) -> PaperIAE:
    """Look up the paper's figure for one scenario and controller.

    Parameters
    ----------
    scenario : str
        The project's scenario name.
    controller : str
        ``"fohflc"``, ``"iohflc"`` or ``"pid"``.

    Returns
    -------
    PaperIAE
        The figure pair.

    Raises
    ------
    ValueError
        If the paper has no figure for that pair.
    """
    for r in paper_iae():
        if r.scenario == scenario and r.controller == controller:
            return r
    raise ValueError(f"the paper has no IAE for controller {controller!r} on scenario "
                     f"{scenario!r}")
