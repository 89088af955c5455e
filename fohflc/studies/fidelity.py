"""The fidelity points still open: readings that could explain the link-2 gaps to the paper.

With the paper's Table 4 gains and the project's defaults (docs/assumptions.md), link 2 lands
at about 1.3x the paper's nominal IAE for both fuzzy controllers, and IOHFLC's link 2 under the
link-2 disturbance at about 29x while FOHFLC's is about 0.9x. This study runs the readings not
tried before, each changing one thing, on the paper's gains in the paper's world (continuous
timing, no torque limit), and reports the ratios to Tables 4 and 6:

- where and how the disturbance enters: its amplitude (1.0, 0.5, 0.35, 0.1 N m), its frequency read
  as 25 Hz instead of 25 rad/s, a cosine instead of a sine;
- the trajectory's shape: quintic segments (zero acceleration at the via-points) instead of
  the cubic of eq. 15;
- a payload at link 2's centre of mass instead of at the tip;
- the C-FOFLC coupling path: each link's C-FOFLC reading its own error (``coupling="same"``);
- the torque capacity of IOHFLC's link-2 path: its peak torque and the time it spends at its
  ceiling under the 1 N m disturbance.

    fohflc study fidelity --out docs/results/fidelity.json
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from fohflc_gym.control.hybrid import HYBRID_KINDS

SCENARIOS = ("nominal", "dist-link2")


def readings() -> list[dict]:
    """Each reading: label, what it changes, and how (scenario and options edits)."""
    from fohflc_gym.disturbance import Disturbance

    def dist(amplitude=1.0, omega=25.0, phase=0.0):
        return lambda sc: (sc.replace(disturbance=Disturbance(amplitude, omega, (2,), phase))
                           if sc.disturbance.amplitude else sc)

    def payload_at_lc2(sc):
        # The payload enters eq. 1 only through m_o l2 terms: l2 = lc2 puts it at link 2's
        # centre of mass (l2 is used nowhere else in the dynamics).
        return sc.replace(plant=dataclasses.replace(sc.plant, l2=sc.plant.lc2))

    return [
        {"label": "defaults", "what": "the project's defaults", "scenario": None},
        {"label": "disturbance 0.5 N m", "what": "amplitude 0.5 instead of 1.0",
         "scenario": dist(0.5)},
        {"label": "disturbance 0.35 N m", "what": "amplitude 0.35 instead of 1.0",
         "scenario": dist(0.35)},
        {"label": "disturbance 0.1 N m", "what": "amplitude 0.1 instead of 1.0",
         "scenario": dist(0.1)},
        {"label": "disturbance 25 Hz", "what": "omega = 2 pi 25 rad/s instead of 25 rad/s",
         "scenario": dist(1.0, 2 * math.pi * 25.0)},
        {"label": "disturbance cosine", "what": "phase pi/2 (1.0 cos 25 t)",
         "scenario": dist(1.0, 25.0, math.pi / 2)},
        {"label": "quintic trajectory", "what": "s^3 (10 - 15 s + 6 s^2) segments",
         "scenario": lambda sc: sc.replace(trajectory=dataclasses.replace(sc.trajectory,
                                                                           kind="quintic"))},
        {"label": "payload at link 2's COM", "what": "payload at lc2 instead of the tip l2",
         "scenario": payload_at_lc2},
        {"label": "coupling same", "what": "each C-FOFLC reads its own link's error",
         "options": {"coupling": "same"}},
    ]


def run_readings() -> dict:
    """Every reading for both fuzzy controllers on the nominal and link-2 disturbance cases."""
    from agents import FOHFLC, IOHFLC
    from fohflc_gym.control.options import DEFAULT_OPTIONS
    from fohflc_gym.evaluate import evaluate
    from fohflc_gym.paper_data import lookup
    from fohflc_gym.scenarios import get_scenario

    make = {"fohflc": FOHFLC, "iohflc": IOHFLC}
    rows = []
    for rd in readings():
        opts = dataclasses.replace(DEFAULT_OPTIONS, **rd.get("options", {}))
        for kind in HYBRID_KINDS:
            ctrl = make[kind].paper()
            ctrl = make[kind](ctrl.params, options=opts, torque_limit=math.inf)
            for name in SCENARIOS:
                sc = get_scenario(name)
                if rd.get("scenario") is not None:
                    sc = rd["scenario"](sc)
                r = evaluate(ctrl, sc, torque_limit=math.inf, return_series=True,
                             series_dt=1e-3)
                paper = lookup(name, kind)
                row = {"reading": rd["label"], "what": rd["what"], "controller": kind,
                       "scenario": name, "iae1": float(r.iae[0]), "iae2": float(r.iae[1]),
                       "ratio1": float(r.iae[0] / paper.iae1),
                       "ratio2": float(r.iae[1] / paper.iae2),
                       "peak_torque2": float(r.peak_torque[1]), "diverged": bool(r.diverged)}
                if kind == "iohflc":
                    assert r.tau is not None  # asked for with return_series
                    # the literal reading's link-2 ceiling: (Ku4 + Kd2) times the FOFLC's
                    # output range 8/9 (docs/assumptions.md, "What the gains can deliver")
                    ceiling = (ctrl.params.Ku4 + ctrl.params.Kd2) * 8.0 / 9.0
                    tau2 = np.abs(r.tau[:, 1])
                    row["ceiling2"] = float(ceiling)
                    row["time_at_ceiling2"] = float(np.mean(tau2 >= 0.99 * ceiling))
                rows.append(row)
    return {"rows": rows}


def markdown(res: dict) -> str:
    lines = ["| reading | controller | nominal IAE2 / paper | dist-link2 IAE2 / paper | "
             "nominal IAE1 / paper | peak tau2 under dist-link2 [N m] |",
             "|---|---|---|---|---|---|"]
    by = {(r["reading"], r["controller"], r["scenario"]): r for r in res["rows"]}
    for rd in dict.fromkeys(r["reading"] for r in res["rows"]):
        for k in HYBRID_KINDS:
            n, d = by[(rd, k, "nominal")], by[(rd, k, "dist-link2")]
            extra = ""
            if "ceiling2" in d:
                extra = (f" (ceiling {d['ceiling2']:.3g}, at it "
                         f"{100 * d['time_at_ceiling2']:.0f} % of the time)")
            lines.append(f"| {rd} | {k} | {n['ratio2']:.3g} | {d['ratio2']:.3g} | "
                         f"{n['ratio1']:.3g} | {d['peak_torque2']:.3g}{extra} |")
    return "\n".join(lines) + "\n"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from fohflc._options import add_output_arguments

    add_output_arguments(p, None, type=Path, overwrite="replace --out if it exists",
                         out_help="write the rows to this JSON file (default: %(default)s = "
                                  "print only)")


def run(args: argparse.Namespace) -> int:
    from fohflc_gym.provenance import display_path, prepare_out, provenance, write_json

    if args.out is not None:  # refused before any work: an existing file without --overwrite
        prepare_out(args.out.parent, [args.out.name], overwrite=args.overwrite)
    t0 = time.perf_counter()
    res = run_readings()
    res["markdown"] = markdown(res)
    res["wall_time_s"] = round(time.perf_counter() - t0, 1)
    print(res["markdown"])
    if args.out is not None:
        res["provenance"] = provenance({"timing": "continuous", "torque_limit": math.inf,
                                        "gains": "paper (Table 4)", "scenarios": SCENARIOS})
        write_json(args.out, res)
        print(f"wrote {display_path(args.out)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    from fohflc.studies._cli import standalone

    return standalone("fidelity", __doc__, add_arguments, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
