"""The tuner suite's benchmark report: what its runs support, by `tuners.benchmarking`.

It writes ``benchmark.md``, ``benchmark.json`` and ``benchmark-ecdf.png``.

Per problem a reference value ``f_ref``: the best value of every run in the suite's folder and
in the folders it names as references (the reference runs of `fohflc.studies.tuner_reference`,
another arm of the suite on the same problem), with where it comes from. Targets are relative
precisions ``f / f_ref - 1`` on a log grid (`tuners.benchmarking.precision_grid`: 5 a decade
down to 1e-5), the easiest just below what the median run of a 25-point uniform random design
reaches (the committed random-search runs' first 25 evaluations), so no target is reached by
an initial design nor is any one run's own value.

The report: COCO's bootstrapped runtime ECDF over problems and targets (the picture); the
tuners ranked by the area under the runs' aggregated runtime ECDF, with the distribution of
that ranking over bootstrap resamples of the runs and how it moves with the target set; per
problem the gap of each tuner to ``f_ref``; pairwise two-sided permutation tests of the
Mann-Whitney U statistic, Holm-adjusted (the report's post-hoc procedure), beside Friedman's
omnibus test and Nemenyi's critical difference, whose disagreement is counted; and the
parameters on the faces of the tuners' own search space (the unit cube, gains log-scaled).
Every "leads" and "beats" sentence comes from `tuners.benchmarking.leader_sentence` and
`tuners.benchmarking.beats_sentences`: only where the adjusted pairwise test says so.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from fohflc.studies._report import number

#: Points of the uniform random design whose median run the easiest target must beat.
DESIGN_POINTS = 25
#: Simulated restarts per (problem, target) for the bootstrapped ECDF.
N_SIMULATED = 100
#: Bootstrap resamples of the runs for the rank distribution.
N_BOOT = 2000
#: Target subsets of the sensitivity table: name -> which targets (indices of a ladder of n).
SUBSETS = {
    "all": lambda n: list(range(n)),
    "without the 2 easiest": lambda n: list(range(2, n)),
    "easier half": lambda n: list(range((n + 1) // 2)),
    "harder half": lambda n: list(range(n // 2, n)),
}
#: A parameter within this of a face of the unit cube counts as on it.
FACE_TOL = 1e-6
REPORT_FILES = ("benchmark.md", "benchmark.json", "benchmark-ecdf.png")


# -- inputs ------------------------------------------------------------------------------------

def reference_candidates(folder: Path, problems: list[str],
                         references: list[str]) -> dict[str, dict[str, dict]]:
    """problem -> run name -> ``{"fun", "x"}``: every run record of ``folder`` and of the
    folders ``references`` (relative to ``folder``), for `tuners.benchmarking.reference_value`.

    Raises
    ------
    ValueError
        If a reference folder does not exist.
    """
    out: dict[str, dict[str, dict]] = {p: {} for p in problems}
    for rel in [".", *references]:
        base = (folder / rel).resolve()
        if not base.is_dir():
            raise ValueError(f"references: {rel!r} is no folder (relative to {folder.name})")
        for p in problems:
            for rec in sorted((base / "runs" / p).glob("*.json")):
                r = json.loads(rec.read_text())["result"]
                name = f"{rel}/runs/{p}/{rec.stem}" if rel != "." else f"runs/{p}/{rec.stem}"
                out[p][name] = {"fun": float(r["fun"]), "x": r["x"],
                                "nfev": int(r["nfev"])}
    return out


def _space(objective, problem: str):
    from tuners.space import Space

    f = objective(problem)
    return Space(f.bounds, f.scale), list(f.names)


# -- the numbers -------------------------------------------------------------------------------

def compute(results: dict[str, dict[str, list]], cfg: dict, folder: Path,
            references: list[str], objective, flat: dict | None = None) -> dict[str, Any]:
    """Every number of the benchmark report, from the runs alone.

    Parameters
    ----------
    results : dict
        problem -> tuner -> `tuners.base.TuneResult` per seed.
    cfg : dict
        The suite's configuration (``problems``, ``tuners``, ``seeds``, ``budget``).
    folder : Path
        The suite's folder (the reference folders are relative to it).
    references : list of str
        Folders of further runs of the same problems (``runs/<problem>/*.json``).
    objective : callable
        problem -> its objective (``bounds``, ``scale``, ``names``: the search space).
    flat : dict, optional
        problem -> the flat-directions record of `fohflc.studies.tuner_reference.flat`.

    Returns
    -------
    dict
        What `markdown` prints and ``benchmark.json`` holds.

    Raises
    ------
    ValueError
        If a problem has no random-search runs (the design the easiest target must beat) or
        a target set fails `tuners.benchmarking.check_targets` or
        `tuners.benchmarking.check_not_a_run_value`.
    """
    from tuners import benchmarking as bm
    from tuners.compare import friedman

    budget = cfg["budget"]
    names = list(cfg["tuners"])
    cands = reference_candidates(folder, cfg["problems"], references)
    probs: dict[str, dict] = {}
    idx: dict[str, dict[str, np.ndarray]] = {p: {} for p in cfg["problems"]}
    aucs: dict[str, np.ndarray] = {t: np.empty((len(cfg["seeds"]), 0)) for t in names}
    for p in cfg["problems"]:
        f_ref, src = bm.reference_value({k: v["fun"] for k, v in cands[p].items()})
        if "random" not in results[p]:
            raise ValueError(f"problem {p!r}: no random-search runs, the design the easiest "
                             "target must beat")
        design = bm.design_median([r.history.true_fun() for r in results[p]["random"]],
                                  DESIGN_POINTS)
        prec = bm.precision_grid(design / f_ref - 1.0)
        tg = f_ref * (1.0 + prec)
        finals = np.array([r.fun for rs in results[p].values() for r in rs])
        bm.check_targets(tg, design)
        bm.check_not_a_run_value(tg, finals)
        bsf = {t: [r.history.best_so_far() for r in rs] for t, rs in results[p].items()}
        erts: dict[str, list] = {t: [] for t in names}
        for target in tg:
            for t in names:
                n, hit = bm.runtimes(bsf[t], target)
                erts[t].append({"ert": bm.ert(n, hit), "hits": int(hit.sum())})
        space, pnames = _space(objective, p)
        gaps, faces = {}, {}
        for t in names:
            v = np.array([r.fun for r in results[p][t]])
            lo, hi, cov = bm.order_statistic_ci(v)
            gaps[t] = {"median": float(np.median(v)), "ci_low": lo, "ci_high": hi,
                       "ci_coverage": cov, "best": float(v.min()),
                       "median_gap": float(np.median(v) / f_ref - 1),
                       "best_gap": float(v.min() / f_ref - 1)}
            U = space.to_unit(np.array([r.x for r in results[p][t]]))
            on = (U <= FACE_TOL) | (U >= 1 - FACE_TOL)
            faces[t] = {"min": int(on.sum(1).min()), "max": int(on.sum(1).max()),
                        "median": float(np.median(on.sum(1)))}
            idx[p][t] = np.array([bm.hit_indices(b, tg) for b in bsf[t]])
            run_auc = np.array([[bm.run_auc(i, budget)] for i in idx[p][t]])
            aucs[t] = np.hstack([aucs[t], run_auc])
        pairs = bm.pairwise_tests({t: np.array([r.fun for r in results[p][t]]) for t in names})
        fr = friedman(results[p])
        order = sorted(names, key=lambda t: (gaps[t]["median"], t))
        holm_sep = {frozenset((r["a"], r["b"])) for r in pairs if r["better"] is not None}
        nem_sep = bm.nemenyi_separated(fr["mean_ranks"], fr["critical_difference"]) if fr \
            else set()
        what = f"the best COF on {p}"
        probs[p] = {
            "f_ref": f_ref, "f_ref_source": src, "design_median": design,
            "design_precision": design / f_ref - 1.0, "precisions": prec.tolist(),
            "targets": tg.tolist(), "ert": erts, "gaps": gaps, "faces": faces,
            "pairs": pairs, "friedman": fr, "order": order,
            "holm_separated": len(holm_sep), "nemenyi_separated": len(nem_sep),
            "only_holm": sorted(sorted(s) for s in holm_sep - nem_sep),
            "only_nemenyi": sorted(sorted(s) for s in nem_sep - holm_sep),
            "leader": bm.leader_sentence(order, pairs, what, fr["p"] if fr else None),
            "beats": bm.beats_sentences(pairs, what, order),
            "names": pnames,
        }
    # -- aggregated over problems
    grid = np.unique(np.geomspace(1, budget, 120).round().astype(int))
    ecdf = {}
    for t in names:
        cases = []
        for p in cfg["problems"]:
            bsf_t = [r.history.best_so_far() for r in results[p][t]]
            cases += [bm.runtimes(bsf_t, target) for target in probs[p]["targets"]]
        ecdf[t] = bm.bootstrapped_ecdf(cases, grid, N_SIMULATED, seed=0).tolist()
    marks = sorted({m for m in (DESIGN_POINTS, 100, budget // 10, budget) if 1 <= m <= budget})
    score = {t: aucs[t] for t in names}
    dist = bm.rank_distribution(score, N_BOOT, seed=0)
    # lower is better for the tests: the negated AUC
    per_seed = {t: -np.array([_fmean(row) for row in aucs[t]]) for t in names}
    agg_pairs = bm.pairwise_tests(per_seed)
    agg_order = sorted(names, key=lambda t: (-_fmean(aucs[t]), t))
    what = "the area under the runtime ECDF over all problems"
    sens = {}
    for sname, pick in SUBSETS.items():
        sc = {}
        for t in names:
            cols = []
            for p in cfg["problems"]:
                sel = pick(len(probs[p]["targets"]))
                cols.append([bm.run_auc(i[sel], budget) for i in idx[p][t]])
            sc[t] = _fmean(np.array(cols))
        sens[sname] = bm.ranks_of(sc)
    rng = np.random.default_rng(0)
    first_share = dict.fromkeys(names, 0.0)
    n_sub = 200
    for _ in range(n_sub):
        picks = {p: rng.choice(len(probs[p]["targets"]),
                               size=max(1, len(probs[p]["targets"]) // 2), replace=False)
                 for p in cfg["problems"]}
        sc = {}
        for t in names:
            cols = []
            for p in cfg["problems"]:
                half = picks[p]
                cols.append([bm.run_auc(i[half], budget) for i in idx[p][t]])
            sc[t] = _fmean(np.array(cols))
        rk = bm.ranks_of(sc)
        top = [t for t in names if rk[t] == min(rk.values())]
        for t in top:
            first_share[t] += 1.0 / len(top) / n_sub
    return {"problems": probs, "ecdf_grid": grid.tolist(), "ecdf": ecdf,
            "ecdf_marks": marks, "auc": {t: _fmean(aucs[t]) for t in names},
            "rank_distribution": dist, "aggregate_pairs": agg_pairs, "aggregate_order": agg_order,
            "aggregate_leader": bm.leader_sentence(agg_order, agg_pairs, what),
            "aggregate_beats": bm.beats_sentences(agg_pairs, what, agg_order),
            "sensitivity": sens, "first_over_half_subsets": first_share,
            "flat": flat or {}, "references": references,
            "settings": {"design_points": DESIGN_POINTS, "per_decade": bm.PER_DECADE,
                         "hardest": bm.HARDEST, "n_simulated": N_SIMULATED, "n_boot": N_BOOT,
                         "face_tol": FACE_TOL, "alpha": bm.ALPHA}}


def _fmean(a: np.ndarray) -> float:
    """The mean, exactly rounded (`math.fsum`): the same bits whatever numpy's kernels."""
    import math

    return math.fsum(np.ravel(a).tolist()) / np.size(a)


def _ecdf_at(b: dict, t: str, m: int) -> float:
    grid = np.array(b["ecdf_grid"])
    return float(np.interp(m, grid, b["ecdf"][t]))


def markdown(b: dict, cfg: dict, legacy_ranking: list[dict] | None = None) -> str:
    """``benchmark.md`` of `compute`'s numbers.

    Parameters
    ----------
    b : dict
        `compute`'s result.
    cfg : dict
        The suite's configuration.
    legacy_ranking : list of dict, optional
        ``report.md``'s ranking (`fohflc.studies.tuner_suite.ert_ranking` on its own targets),
        shown in the sensitivity table.

    Returns
    -------
    str
        The report.
    """
    s = b["settings"]
    names = list(cfg["tuners"])
    P = b["problems"]
    L = ["# Tuner suite: the benchmark", "",
         f"{len(names)} tuners on {len(cfg['problems'])} problem"
         f"{'s' * (len(cfg['problems']) > 1)}, {cfg['budget']} evaluations a run, "
         f"{len(cfg['seeds'])} seeds. The same runs as report.md (its tables are kept as "
         "they were); this report re-summarises them with reference-relative targets.", "",
         "## Reference values and targets", "",
         f"`f_ref` per problem: the best value of every run of this folder and of "
         f"{', '.join(f'`{r}`' for r in b['references']) or 'no other folder'}. Targets: "
         f"relative precisions f / f_ref - 1 = 10^(-k/{s['per_decade']}), from the first "
         f"below what the median run of a {s['design_points']}-point uniform random design "
         f"reaches (the random-search runs' first {s['design_points']} evaluations) down to "
         f"{s['hardest']:g}: no target is reached by that design's median run, none is a run's "
         "own value.", "",
         "| problem | f_ref | from | median random design | its precision | targets | "
         "easiest | hardest |", "|---|---:|---|---:|---:|---:|---:|---:|"]
    for p, d in P.items():
        pr = d["precisions"]
        L.append(f"| {p} | {d['f_ref']:.6g} | `{d['f_ref_source']}` | "
                 f"{d['design_median']:.4g} | {d['design_precision']:.3g} | {len(pr)} | "
                 f"{pr[0]:.3g} | {pr[-1]:.3g} |")
    L += ["", "## Aggregated runtime ECDF", "",
          f"COCO's bootstrapped runtime ECDF: per (problem, target), {s['n_simulated']} "
          "simulated restarts of the tuner's runs (draw runs with replacement until one hits, "
          "sum their evaluations), pooled over problems and targets with equal weight; the "
          "fraction of them at most the given evaluations (benchmark-ecdf.png). AUC: the area "
          "under the runs' own aggregated ECDF (no restarts) over log evaluations from 1 to the "
          "budget, 1 = every target at the first evaluation; the ranking below is by it.", "",
          "| tuner | " + " | ".join(f"{m} evaluations" for m in b["ecdf_marks"]) + " | AUC |",
          "|---|" + "---:|" * (len(b["ecdf_marks"]) + 1)]
    for t in b["aggregate_order"]:
        L.append(f"| {t} | " + " | ".join(f"{_ecdf_at(b, t, m):.2f}" for m in b["ecdf_marks"])
                 + f" | {b['auc'][t]:.3f} |")
    L += ["", "![aggregated runtime ECDF](benchmark-ecdf.png)", "",
          "## Ranking with its uncertainty", "",
          f"Rank by AUC (1 = best) and its distribution over {s['n_boot']} bootstrap resamples "
          "of the runs (within each problem and tuner): the share of resamples in which the "
          "tuner ranks first and the 5th-95th percentile of its rank.", "",
          "| tuner | rank | P(first) | median rank | rank 5-95 % |", "|---|---:|---:|---:|---|"]
    dist = b["rank_distribution"]
    for t in b["aggregate_order"]:
        d = dist[t]
        L.append(f"| {t} | {d['rank']:g} | {d['p_first']:.2f} | {d['median']:g} | "
                 f"{d['low']:g} - {d['high']:g} |")
    L += ["", "Pairwise, per seed the AUC averaged over the problems: two-sided permutation "
          "tests of the Mann-Whitney U statistic (mid-ranks, so ties count), Holm-adjusted over "
          f"all {len(b['aggregate_pairs'])} pairs, at {s['alpha']:g}.", "",
          b["aggregate_leader"], ""]
    L += [f"- {x}" for x in b["aggregate_beats"]] or ["- No pair is separated."]
    L += ["", "## How the ranking moves with the targets", "",
          "Rank by AUC on subsets of every problem's targets"
          + (", and report.md's ranking (mean ERT rank, its targets from the median first "
             "batch down to the best value a run reached)" if legacy_ranking else "") + ":",
          ""]
    cols = list(b["sensitivity"])
    head = "| tuner | " + " | ".join(cols) + (" | report.md |" if legacy_ranking else " |")
    L += [head, "|---|" + "---:|" * (len(cols) + bool(legacy_ranking))]
    legacy = {}
    if legacy_ranking:
        legacy = {r["tuner"]: i + 1 for i, r in enumerate(legacy_ranking)}
    for t in b["aggregate_order"]:
        L.append(f"| {t} | " + " | ".join(f"{b['sensitivity'][c][t]:g}" for c in cols)
                 + (f" | {legacy[t]} |" if legacy_ranking else " |"))
    share = b["first_over_half_subsets"]
    L += ["", "First over 200 random halves of every problem's targets: " + ", ".join(
        f"{t} {share[t]:.0%}" for t in sorted(share, key=lambda t: (-share[t], t))
        if share[t] > 0) + ".", ""]
    for p, d in P.items():
        L += [f"## {p}", "",
              f"f_ref = {d['f_ref']:.6g} (`{d['f_ref_source']}`). The best COF of each run, "
              "its gap f / f_ref - 1, the distribution-free interval of the median from order "
              "statistics (binomial; its coverage beside it) and the parameters within "
              f"{s['face_tol']:g} of a face of the tuners' search space (the unit cube, "
              "log-scaled gains in log coordinates), least - most over the runs:", "",
              "| tuner | median | interval of the median (coverage) | median gap | best gap | "
              "on a face |", "|---|---:|---|---:|---:|---:|"]
        for t in d["order"]:
            g, fa = d["gaps"][t], d["faces"][t]
            L.append(f"| {t} | {g['median']:.4g} | {g['ci_low']:.4g} - {g['ci_high']:.4g} "
                     f"({g['ci_coverage']:.1%}) | {g['median_gap']:.3g} | {g['best_gap']:.3g} "
                     f"| {fa['min']} - {fa['max']} |")
        dec = [j for j, x in enumerate(d["precisions"])
               if abs(np.log10(x) - round(np.log10(x))) < 1e-9]
        L += ["", "ERT (evaluations) to the targets at whole decades of relative precision "
              "(all targets: benchmark.json), with the runs that hit (of "
              f"{len(cfg['seeds'])}); `inf`: none did:",
              "", "| tuner | " + " | ".join(f"{d['precisions'][j]:g}" for j in dec) + " |",
              "|---|" + "---:|" * len(dec)]
        for t in d["order"]:
            L.append(f"| {t} | " + " | ".join(
                f"{number(d['ert'][t][j]['ert'], 3)} ({d['ert'][t][j]['hits']})" for j in dec)
                + " |")
        fr = d["friedman"]
        L += ["", d["leader"], ""]
        L += [f"- {x}" for x in d["beats"]] or ["- No pair is separated."]
        if fr:
            L += ["", f"Post-hoc procedure: pairwise two-sided permutation tests of the "
                  f"Mann-Whitney U statistic, Holm-adjusted over {len(d['pairs'])} pairs; they "
                  f"separate {d['holm_separated']} pairs. Friedman's omnibus test (seeds as "
                  f"blocks): p = {fr['p']:.2g}; Nemenyi's critical difference "
                  f"({fr['critical_difference']:.3g} in mean rank) separates "
                  f"{d['nemenyi_separated']}."
                  + (" Separated by the pairwise tests only: " + ", ".join(
                      f"{a}-{c}" for a, c in d["only_holm"]) + "." if d["only_holm"] else "")
                  + (" By Nemenyi only: " + ", ".join(
                      f"{a}-{c}" for a, c in d["only_nemenyi"]) + "." if d["only_nemenyi"]
                     else "")
                  + " The report goes by the pairwise tests: Nemenyi's test compares mean "
                  "ranks across all tuners at once and loses power as tuners are added.", ""]
        L += ["| a | b | A12 | p | p (Holm) | exact |", "|---|---|---:|---:|---:|---|"]
        L += [f"| {r['a']} | {r['b']} | {r['a12']:.2f} | {r['p']:.3g} | {r['p_holm']:.3g} | "
              f"{'yes' if r['exact'] else 'no'} |" for r in d["pairs"]]
        fl = b["flat"].get(p)
        if fl:
            L += ["", "Flat directions at the best points: moving one parameter over its "
                  f"whole range (unit cube, {fl['sweep']} points) changes the COF by less than "
                  f"{fl['tol']:g} relative for", ""]
            for pt in fl["points"]:
                L.append(f"- `{pt['source']}` (COF {pt['fun']:.6g}): "
                         + (", ".join(pt["flat"]) or "no parameter")
                         + f" ({len(pt['flat'])} of {len(pt['max_rel_change'])}).")
        L.append("")
    return "\n".join(L) + "\n"


def plot(b: dict, path: Path, budget: int, title: str) -> Path:
    """The bootstrapped runtime ECDF of `compute`, one line per tuner (``benchmark-ecdf.png``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for i, t in enumerate(b["ecdf"]):
        ax.step(b["ecdf_grid"], b["ecdf"][t], where="post", color=f"C{i % 10}", lw=1.6,
                label=t)
    ax.set_xscale("log")
    ax.set_xlim(1, budget)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("evaluations")
    ax.set_ylabel("fraction of (problem, target) runtimes")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write(results: dict, cfg: dict, out: Path, references: list[str], objective,
          legacy_ranking: list[dict] | None = None) -> dict[str, str]:
    """Compute and write ``benchmark.md``, ``benchmark.json`` and ``benchmark-ecdf.png`` into
    ``out``; the flat-directions records ``<reference>/flat-<problem>.json`` of the reference
    folders are shown where present.

    Returns
    -------
    dict of str to str
        ``benchmark.md`` and ``benchmark.json`` as written.
    """
    texts, b = texts_of(results, cfg, out, references, objective, legacy_ranking)
    (out / "benchmark.md").write_text(texts["benchmark.md"])
    (out / "benchmark.json").write_text(texts["benchmark.json"])
    n_p = len(cfg["problems"])
    n_t = sum(len(d["targets"]) for d in b["problems"].values())
    plot(b, out / "benchmark-ecdf.png", cfg["budget"],
         f"{n_p} problem{'s' * (n_p > 1)}, {n_t} (problem, target) pairs, "
         f"{len(cfg['seeds'])} seeds, {N_SIMULATED} simulated restarts each")
    return texts


def flat_records(out: Path, problems: list[str], references: list[str]) -> dict:
    """problem -> the first ``flat-<problem>.json`` among ``references`` (relative to ``out``)."""
    flat = {}
    for rel in references:
        for p in problems:
            f = (out / rel / f"flat-{p}.json").resolve()
            if p not in flat and f.is_file():
                flat[p] = json.loads(f.read_text())
    return flat


def texts_of(results: dict, cfg: dict, out: Path, references: list[str], objective,
             legacy_ranking: list[dict] | None = None) -> tuple[dict[str, str], dict]:
    """``benchmark.md`` and ``benchmark.json`` as text, and `compute`'s numbers."""
    from fohflc_gym.provenance import json_safe

    b = compute(results, cfg, out, references, objective,
                flat_records(out, cfg["problems"], references))
    md = markdown(b, cfg, legacy_ranking)
    js = json.dumps(json_safe({"config": {"references": references}, **b}), indent=1,
                    sort_keys=False) + "\n"
    return {"benchmark.md": md, "benchmark.json": js}, b

