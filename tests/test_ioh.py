"""IOHprofiler: runs logged with ioh's Analyzer read back with iohinspector, tuning problems as
ioh problems, and the refusals (docs/tuners.md, *IOHprofiler*)."""

import argparse
import json
import sys
import warnings

import numpy as np
import pytest

ioh = pytest.importorskip("ioh")
iohinspector = pytest.importorskip("iohinspector")

import tuners  # noqa: E402
from fohflc_gym.ioh_problems import (  # noqa: E402
    function_id,
    ioh_problem,
    problem_name,
    tuning_problem,
)
from fohflc_gym.objective import ControllerObjective, tuning_objective  # noqa: E402
from fohflc_gym.provenance import display_path  # noqa: E402
from fohflc_gym.scenarios import get_scenario  # noqa: E402
from tuners import History, Space  # noqa: E402
from tuners.ioh import SpaceProblem, log_runs, stable_problem_id, tuner_attributes  # noqa: E402
from tuners.testfunctions import rastrigin, sphere  # noqa: E402

#: ioh's Analyzer writes raw_y as "{:.10f}": half a unit of the tenth decimal.
RAW_Y_ATOL = 5e-11


class BoundSphere:
    """Sphere with early stopping: a value above its bound comes back as a lower bound."""

    supports_bound = True

    def __call__(self, X, bound=None):
        y = sphere(X)
        if bound is None:
            return y
        cut = y > bound
        return np.where(cut, (y + np.where(cut, bound, 0.0)) / 2, y), cut


def load(folder, monotonic):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a data set iohinspector skips would only warn
        dm = iohinspector.DataManager()
        dm.add_folder(str(folder))
    return dm, dm.load(monotonic=monotonic, include_meta_data=True)


def reader_curve(rows, n: int, column: str) -> np.ndarray:
    """Best so far after 1..n evaluations from one run's rows (the rows of +inf are absent)."""
    curve = np.full(n, np.inf)
    ev = rows["evaluations"].to_numpy().astype(int)
    curve[ev - 1] = rows[column].to_numpy()
    return np.minimum.accumulate(curve)


def improvements(best: np.ndarray) -> np.ndarray:
    """Evaluation numbers (1-based) at which a best-so-far curve drops."""
    finite = np.isfinite(best)
    first = int(np.argmax(finite))
    steps = np.flatnonzero(best[1:] < best[:-1]) + 2
    return np.concatenate([[first + 1], steps[steps > first + 1]])


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """Cuckoo (3 seeds, rastrigin) and random search (2 seeds, a log box with early stopping),
    logged into one folder as two data sets."""
    root = tmp_path_factory.mktemp("ioh")
    lin = Space(np.tile([-5.12, 5.12], (4, 1)))
    log = Space(np.tile([1e-3, 10.0], (3, 1)), "log")
    cuckoo = tuners.get("cuckoo")(n_nests=5)
    rs = tuners.get("random")(batch_size=10)
    runs = {
        "cuckoo": (lin, cuckoo, [cuckoo.minimize(rastrigin, lin.bounds, budget=105, seed=s)
                                 for s in range(3)]),
        "random": (log, rs, [rs.minimize(BoundSphere(), log.bounds, budget=60, seed=s,
                                         scale="log") for s in (7, 8)]),
    }
    for name, (space, tuner, results) in runs.items():
        seeds = range(3) if name == "cuckoo" else (7, 8)
        log_runs(root / name, [r.history for r in results], space, problem=f"test-{name}",
                 algorithm=name, algorithm_info='settings "quoted" \\ escaped',
                 attributes=tuner_attributes(name, tuner.settings(), results[0].budget),
                 run_attributes=[{"seed": s} for s in seeds])
    return root, runs


def test_logged_runs_read_back_with_the_same_best_so_far(logged):
    root, runs = logged
    assert runs["random"][2][0].history.is_bound.any()  # the +inf (None) rows are exercised
    dm, every = load(root, monotonic=False)
    _, improved = load(root, monotonic=True)
    assert sorted(set(dm.overview["algorithm_name"])) == ["cuckoo", "random"]
    for name, (space, tuner, results) in runs.items():
        ov = dm.overview.filter(dm.overview["algorithm_name"] == name).sort("run_id")
        assert ov["function_id"].to_list() == [stable_problem_id(f"test-{name}")] * len(results)
        assert ov["algorithm_info"][0] == 'settings "quoted" \\ escaped'  # escaped for ioh
        assert ov["tuner"][0] == name and ov["budget"][0] == results[0].budget
        key = "batch_size" if name == "random" else "n_nests"
        assert ov[f"setting.{key}"][0] == tuner.settings()[key]
        assert ov["evals"].to_list() == [len(r.history) for r in results]
        # the run's best: exact (the JSON holds the shortest round-trip text)
        assert ov["best_y"].to_list() == [float(r.history.true_fun().min()) for r in results]
        for k, (data_id, r) in enumerate(zip(ov["data_id"], results, strict=True)):
            h = r.history
            true = h.true_fun()
            rows = every.filter(every["data_id"] == data_id).sort("evaluations")
            # every evaluation with a true value, in order; +inf (bound values) is ioh's None,
            # a row iohinspector drops
            assert np.array_equal(rows["evaluations"].to_numpy(),
                                  np.flatnonzero(np.isfinite(true)) + 1)
            assert np.array_equal(rows["raw_y_exact"].to_numpy(), true[np.isfinite(true)])
            assert np.all(rows["is_bound"].to_numpy() == 0)
            assert np.array_equal(rows["batch"].to_numpy(), h.batch[np.isfinite(true)])
            best = h.best_so_far()
            assert np.array_equal(reader_curve(rows, len(h), "raw_y_exact"), best)
            np.testing.assert_allclose(reader_curve(rows, len(h), "raw_y"), best,
                                       rtol=0, atol=RAW_Y_ATOL)
            # the fixed-budget view iohinspector plots: exactly the improvements of the history
            # (no improvement here is below the format's 1e-10 resolution)
            drops = improvements(best)
            assert np.all(-np.diff(best[drops - 1]) > 1e-9)
            mono = improved.filter(improved["data_id"] == data_id)
            assert np.array_equal(mono["evaluations"].to_numpy(), drops)
            ds = next(d for d in dm.data_sets if d.algorithm.name == name)
            run = ds.scenarios[0].runs[k]
            i = int(np.argmin(true))
            assert run.best.evals == i + 1
            assert np.array_equal(run.best.x, space.to_unit(h.x[i]))  # unit-cube points
    info = json.loads(next((root / "random").glob("IOHprofiler_f*.json")).read_text())
    assert [r["seed"] for r in info["scenarios"][0]["runs"]] == [7, 8]
    assert info["attributes"] == ["evaluations", "raw_y", "raw_y_exact", "batch", "is_bound"]
    assert info["maximization"] is False
    dat = next((root / "random").glob("data_f*/*.dat")).read_text().splitlines()
    h = runs["random"][2][0].history
    j = int(np.flatnonzero(h.is_bound)[0])
    assert dat[1 + j].split()[1:3] == ["None", "None"]
    assert float(dat[1 + j].split()[4]) == 1.0  # is_bound


def test_an_ioh_algorithm_on_a_tuning_problem_gets_the_objectives_values(tmp_path):
    sc = get_scenario("nominal").replace(duration=0.2)
    p = tuning_problem("pid", scenario=sc, torque_limit=20.0)
    f = ControllerObjective("pid", sc, torque_limit=20.0)
    assert isinstance(p, ioh.problem.RealSingleObjective)
    assert p.meta_data.name == problem_name(f) == "pid_continuous_cof-nominal"
    assert p.meta_data.problem_id == function_id(f)
    assert p.meta_data.n_variables == 6
    assert list(p.bounds.lb) == [0.0] * 6 and list(p.bounds.ub) == [1.0] * 6
    # a condition the name does not show still changes the id
    assert function_id(ControllerObjective("pid", sc, torque_limit=5.0)) != function_id(f)
    assert problem_name(tuning_objective("fohflc", objective="scenarios-worst",
                                         design_scenarios=["m1+5%", "nominal"])) \
        == "fohflc_continuous_scenarios-worst"

    class RandomSearch:
        """An IOHexperimenter-style algorithm: a callable that takes an ioh problem."""

        def __init__(self, budget, seed):
            self.budget, self.rng = budget, np.random.default_rng(seed)
            self.points, self.values = [], []

        def __call__(self, problem):
            lb, ub = np.asarray(problem.bounds.lb), np.asarray(problem.bounds.ub)
            for _ in range(self.budget):
                x = lb + self.rng.random(problem.meta_data.n_variables) * (ub - lb)
                self.points.append(x)
                self.values.append(problem(x))

    logger = ioh.logger.Analyzer(root=str(tmp_path), folder_name="rs", algorithm_name="rs",
                                 triggers=[ioh.logger.trigger.ALWAYS])
    p.attach_logger(logger)
    algo = RandomSearch(6, seed=3)
    algo(p)
    U = np.array(algo.points)
    assert p.state.evaluations == 6
    assert np.array_equal(algo.values, f(p.to_box(U)))  # the project's objective, same points
    assert p.state.current_best.y == min(algo.values)
    # a batch is one call of the objective, counted and logged point by point by ioh
    assert np.array_equal(p(U[:3]), algo.values[:3]) and p.state.evaluations == 9
    p.reset()
    logger.close()
    _, rows = load(tmp_path / "rs", monotonic=False)
    assert rows["function_name"][0] == "pid_continuous_cof-nominal"
    np.testing.assert_allclose(rows["raw_y"].to_numpy(), algo.values + algo.values[:3],
                               rtol=0, atol=RAW_Y_ATOL)


def call(*argv) -> int:
    from fohflc.tune import add_subcommands

    parser = argparse.ArgumentParser(prog="fohflc")
    add_subcommands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args([str(a) for a in argv])
    return args.func(args)


def test_tune_and_compare_tuners_log_every_run(tmp_path):
    ioh_dir = tmp_path / "ioh"
    tune = ["tune", "--controller", "pid", "--tuner", "random", "--budget", 30, "--seed", 4,
            "--duration", 0.2, "--set", "batch_size=10", "--out", tmp_path / "tune",
            "--log-ioh", ioh_dir, "--quiet"]
    assert call(*tune) == 0
    h = History.load(tmp_path / "tune" / "history.npz")
    dm, rows = load(ioh_dir, monotonic=False)
    assert dm.overview["function_name"].to_list() == ["pid_continuous_cof-nominal"]
    assert dm.overview["controller"][0] == "pid" and dm.overview["duration_s"][0] == 0.2
    assert dm.overview["setting.batch_size"][0] == 10 and dm.overview["budget"][0] == 30
    assert np.array_equal(reader_curve(rows, len(h), "raw_y_exact"), h.best_so_far())
    info = json.loads(next((ioh_dir / "random").glob("*.json")).read_text())
    assert info["scenarios"][0]["runs"][0]["seed"] == 4
    record = json.loads((tmp_path / "tune" / "tune.json").read_text())
    assert record["config"]["log_ioh"] == display_path(ioh_dir / "random")

    # the data set is not replaced silently; --overwrite replaces it
    again = [a if a != tmp_path / "tune" else tmp_path / "tune2" for a in tune]
    with pytest.raises(ValueError, match=r"--log-ioh .*ioh already holds random; pass "
                                         r"--overwrite"):
        call(*again)
    assert not (tmp_path / "tune2" / "checkpoint").exists()  # refused before any work
    assert call(*again, "--overwrite") == 0

    cmp_dir = tmp_path / "ioh-cmp"
    assert call("compare-tuners", "--controller", "pid", "--tuners", "cuckoo,random",
                "--budget", 20, "--seeds", 2, "--duration", 0.2, "--set", "cuckoo.n_nests=5",
                "--set", "random.batch_size=5", "--out", tmp_path / "cmp",
                "--log-ioh", cmp_dir, "--quiet") == 0
    dm, rows = load(cmp_dir, monotonic=False)
    assert sorted(dm.overview["algorithm_name"].to_list()) == ["cuckoo"] * 2 + ["random"] * 2
    for t in ("cuckoo", "random"):
        info = json.loads(next((cmp_dir / t).glob("*.json")).read_text())
        assert [r["seed"] for r in info["scenarios"][0]["runs"]] == [0, 1]
        for k, r in enumerate(info["scenarios"][0]["runs"]):
            npz = tmp_path / "cmp" / "runs" / f"{t}-seed{k}"
            assert r["evals"] == 20 and npz.is_dir()


def test_bad_input_is_refused_naming_the_parameter(tmp_path, monkeypatch):
    space = Space(np.tile([-1.0, 1.0], (2, 1)))
    h = tuners.get("random")(batch_size=5).minimize(sphere, space.bounds, budget=10,
                                                    seed=0).history
    ok = dict(problem="p", algorithm="a")
    log_runs(tmp_path / "a", [h], space, **ok)
    with pytest.raises(ValueError, match="folder .* already exists; pass overwrite=True"):
        log_runs(tmp_path / "a", [h], space, **ok)
    log_runs(tmp_path / "a", [h, h], space, **ok, overwrite=True)
    assert len(load(tmp_path / "a", monotonic=False)[0].overview) == 2
    bad = [({"histories": h}, "histories must be a non-empty sequence"),
           ({"histories": [h.x]}, r"histories\[0\] must be a tuners.History"),
           ({"space": space.bounds}, "space must be a tuners.Space"),
           ({"space": Space(np.tile([-1.0, 1.0], (3, 1)))}, r"histories\[0\] has points"),
           ({"problem": "a/b"}, "problem must be a non-empty str of letters"),
           ({"algorithm": ""}, "algorithm must be a non-empty str"),
           ({"attributes": {"instance": "1"}}, "attributes: 'instance' is a column"),
           ({"attributes": {"k": 1}}, r"attributes\['k'\] must be a str"),
           ({"run_attributes": [{"seed": 0}, {"seed": 1}]}, "run_attributes must be a sequence"),
           ({"run_attributes": [{"seed": "0"}]}, r"run_attributes\[0\]\['seed'\] must be a "),
           ({"problem_id": 0}, "problem_id must be an integer in"),
           ({"instance": 0}, "instance must be an integer >= 1")]
    for change, message in bad:
        kw = {"histories": [h], "space": space, **ok, **change}
        with pytest.raises(ValueError, match=message):
            log_runs(tmp_path / "b", kw.pop("histories"), kw.pop("space"), **kw)
        assert not (tmp_path / "b").exists()  # nothing written
    inf = History(x=h.x, fun=np.full(len(h), np.inf), batch=h.batch, time=h.time)
    with pytest.raises(ValueError, match=r"histories\[0\] has no finite value"):
        log_runs(tmp_path / "b", [inf], space, **ok)

    with pytest.raises(ValueError, match="f must be callable"):
        SpaceProblem(None, space, "p")
    with pytest.raises(ValueError, match="space must be a tuners.Space"):
        SpaceProblem(sphere, space.bounds, "p")
    p = SpaceProblem(sphere, space, "p")
    for x in ([0.5], [[0.5, 0.5, 0.5]], "ab", [np.nan, 0.5]):
        with pytest.raises(ValueError, match="x must"):
            p(x)
    assert p.state.evaluations == 0
    with pytest.raises(ValueError, match="f must be a fohflc_gym.objective.ControllerObjective"):
        ioh_problem(sphere)
    with pytest.raises(ValueError, match="objective must be one of"):
        tuning_problem("pid", objective="best")
    with pytest.raises(ValueError, match="design_scenarios belongs to objective"):
        tuning_problem("pid", design_scenarios=["nominal"])

    # without the ioh package the flag is refused before any run
    monkeypatch.delitem(sys.modules, "tuners.ioh")
    monkeypatch.setitem(sys.modules, "ioh", None)
    with pytest.raises(ValueError, match=r"--log-ioh needs the ioh package \(pip install"):
        call("tune", "--controller", "pid", "--tuner", "random", "--budget", 10,
             "--duration", 0.1, "--out", tmp_path / "t", "--log-ioh", tmp_path / "i", "--quiet")
    assert not (tmp_path / "t" / "checkpoint").exists() and not (tmp_path / "i").exists()
