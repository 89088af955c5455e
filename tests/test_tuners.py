import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from _helpers import numpy_cpu_features, same_run

import tuners
from tuners.base import History
from tuners.checkpoint import Checkpoint
from tuners.cuckoo import CuckooSearch, mantegna_sigma
from tuners.space import Space
from tuners.testfunctions import FUNCTIONS, rastrigin, rosenbrock, sphere

D = 18
# Asymmetric, so that the optimum is not the centre of the cube (where RL's initial policy
# mean sits).
BOX = np.tile([-3.0, 7.0], (D, 1))
FAST = {"cuckoo": {}, "random": {}, "de": {"popsize": 5}, "rl": {"n_envs": 16}}
# (budget, required ratio best / best of the first batch) on the three functions, measured
# on these seeds with room to spare; the ratio shows real progress, not a lucky first batch.
PLAN = {"cuckoo": (1500, 0.75), "random": (1500, 0.85), "de": (1500, 0.6), "rl": (640, 0.75)}


def same(a, b) -> bool:
    """`same_run` over the history's points and values only."""
    return same_run(a, b, history=("x", "fun"))


def run(name, f=sphere, budget=None, seed=0, **kw):
    budget = PLAN[name][0] if budget is None else budget
    return tuners.get(name)(**FAST[name]).minimize(f, BOX, budget=budget, seed=seed, **kw)


def test_registry_lists_builtins_and_refuses_unknown_names():
    assert {"cuckoo", "random", "de", "rl"} <= set(tuners.available())
    with pytest.raises(ValueError, match=r"unknown tuner 'nope'; available: .*cuckoo.*random"):
        tuners.get("nope")
    with pytest.raises(ValueError, match="built-in"):
        tuners.register("cuckoo", CuckooSearch)

    class Half(tuners.Tuner):
        name = "half"

        def search(self, problem):
            problem.evaluate(np.full((problem.remaining, problem.dim), 0.5))

    tuners.register("half-test", Half)
    res = tuners.get("half-test")().minimize(sphere, BOX, budget=3)
    np.testing.assert_array_equal(res.x, np.full(D, 2.0))
    with pytest.raises(ValueError, match="subclass of tuners.Tuner"):
        tuners.register("bad-test", object)


@pytest.mark.parametrize("fname", ["sphere", "rosenbrock", "rastrigin"])
@pytest.mark.parametrize("name", ["cuckoo", "random", "de", "rl"])
def test_tuner_improves_and_respects_bounds_and_budget(name, fname):
    budget, ratio = PLAN[name]
    res = run(name, FUNCTIONS[fname], budget)
    h = res.history
    assert res.nfev == len(h) == budget, "the budget is used exactly"
    assert np.all(h.x >= BOX[:, 0]) and np.all(h.x <= BOX[:, 1])
    np.testing.assert_array_equal(h.fun, FUNCTIONS[fname](h.x))
    initial = h.fun[h.batch == 0].min()
    assert res.fun < ratio * initial
    assert res.fun == h.fun.min() and np.array_equal(res.x, h.x[np.argmin(h.fun)])
    assert res.message.startswith("budget of")


@pytest.mark.parametrize("name", ["cuckoo", "random", "de", "rl"])
def test_same_seed_same_result_other_seed_other_result(name):
    budget = 96 if name == "rl" else 300
    a, b, c = (run(name, rastrigin, budget, seed=s) for s in (7, 7, 8))
    assert same(a, b)
    assert not np.array_equal(a.history.x, c.history.x)
    ss = np.random.SeedSequence(7)
    assert same(a, run(name, rastrigin, budget, seed=ss))
    assert a.seed == {"entropy": 7, "spawn_key": []}


@pytest.mark.parametrize("name", ["cuckoo", "de"])
def test_executors_give_the_same_result(name):
    ref = run(name, rosenbrock, 400)
    with ThreadPoolExecutor(3) as ex:
        threads = run(name, rosenbrock, 400, executor=ex)
    with ProcessPoolExecutor(2) as ex:
        procs = run(name, rosenbrock, 400, executor=ex)
    assert same(ref, threads) and same(ref, procs)
    assert procs.executor == "ProcessPoolExecutor"


def test_budget_cut_inside_a_phase_and_paper_default_budget():
    cs = CuckooSearch(n_nests=10, n_iterations=3)
    assert cs.default_budget(D) == 70 == CuckooSearch.budget_for(3, 10)
    assert CuckooSearch().default_budget(D) == 5025
    res = cs.minimize(sphere, BOX)
    assert res.nfev == 70 and res.nit == 7
    res = cs.minimize(sphere, BOX, budget=37)
    assert res.nfev == 37 and np.bincount(res.history.batch).tolist() == [10, 10, 10, 7]
    assert mantegna_sigma(1.5) == pytest.approx(0.6965745, rel=1e-6)


def test_log_scale_searches_decades_uniformly():
    seen = []
    bounds = [[1e-4, 300.0], [1e-4, 0.9999]]
    tuners.get("random")().minimize(lambda X: seen.append(X) or X[:, 0], bounds, budget=4000,
                                    seed=1, scale=["log", "linear"])
    X = np.concatenate(seen)
    decades = np.log10(X[:, 0])
    # log-uniform: each of the six decades holds about a sixth of the points
    counts = np.histogram(decades, bins=6, range=(-4, np.log10(300)))[0]
    assert counts.min() > 0.8 * len(X) / 6
    assert 0.45 < np.median(X[:, 1]) < 0.55
    s = Space(bounds, ["log", "linear"])
    np.testing.assert_allclose(s.from_unit([[0.5, 0.5]]), [[np.sqrt(0.03), 0.5]])
    np.testing.assert_array_equal(s.from_unit([[1.0, 1.0]]), [[300.0, 0.9999]])
    np.testing.assert_allclose(s.to_unit(s.from_unit([[0.3, 0.7]])), [[0.3, 0.7]])


@pytest.mark.parametrize("bounds, match", [
    ([[0.0, 1.0], [2.0, 1.0]], r"bounds\[1\] = \[2.0, 1.0\] is reversed"),
    ([[0.0, 1.0], [1.0, 1.0]], r"bounds\[1\] = \[1.0, 1.0\] is equal"),
    ([[0.0, np.inf]], r"bounds must be finite; bounds\[0\]"),
    ([[0.0, np.nan]], r"bounds must be finite"),
    ([0.0, 1.0], r"bounds must have shape \(d, 2\)"),
])
def test_bad_bounds(bounds, match):
    with pytest.raises(ValueError, match=match):
        tuners.get("random")().minimize(sphere, bounds, budget=10)


def test_bad_input_errors_name_the_parameter(tmp_path):
    rnd = tuners.get("random")()
    with pytest.raises(ValueError, match=r"scale\[0\] is 'log', which needs a lower bound > 0"):
        rnd.minimize(sphere, BOX, budget=10, scale="log")
    with pytest.raises(ValueError, match=r"scale\[1\] must be one of"):
        rnd.minimize(sphere, BOX[:2], budget=10, scale=["log", "cubic"])
    with pytest.raises(ValueError, match=r"budget \(24\) is smaller than one batch of tuner "
                                         r"'cuckoo' \(25 evaluations"):
        tuners.get("cuckoo")().minimize(sphere, BOX, budget=24)
    with pytest.raises(ValueError, match=r"budget \(100\) is smaller than one batch of tuner 'de'"):
        tuners.get("de")().minimize(sphere, BOX, budget=100)
    with pytest.raises(ValueError, match="budget is required for tuner 'random'"):
        rnd.minimize(sphere, BOX)
    with pytest.raises(ValueError, match="budget must be an integer"):
        rnd.minimize(sphere, BOX, budget=10.5)
    with pytest.raises(ValueError, match="seed must be None, an int >= 0"):
        rnd.minimize(sphere, BOX, budget=10, seed=np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"shape \(n,\) for X of shape \(n, d\) = \(10, 18\); it "
                                         r"returned shape \(10, 1\)"):
        rnd.minimize(lambda X: sphere(X)[:, None], BOX, budget=10, seed=0)
    with pytest.raises(ValueError, match="resume=True needs checkpoint="):
        rnd.minimize(sphere, BOX, budget=10, resume=True)
    for cls, kw, match in [("cuckoo", {"pa": 1.5}, r"pa must be a number in \[0.0, 1.0\]"),
                           ("cuckoo", {"n_nests": 1}, "n_nests must be an integer >= 2"),
                           ("cuckoo", {"replacement": "x"}, "replacement must be one of"),
                           ("de", {"strategy": "best3bin"}, "strategy must be one of"),
                           ("rl", {"algorithm": "DQN"}, "algorithm must be one of"),
                           ("random", {"batch_size": 0}, "batch_size must be an integer >= 1")]:
        with pytest.raises(ValueError, match=match):
            tuners.get(cls)(**kw)


def test_nan_counts_as_worst_and_is_reported_once():
    def f(X):
        y = sphere(X)
        y[::4] = np.nan
        return y

    with pytest.warns(RuntimeWarning, match="NaN counts as \\+inf") as record:
        res = tuners.get("cuckoo")().minimize(f, BOX, budget=200, seed=0)
    assert len([w for w in record if "NaN" in str(w.message)]) == 1
    assert res.n_nan == int(np.isinf(res.history.fun).sum()) > 0
    assert np.isfinite(res.fun) and "NaN" in res.message


@pytest.mark.parametrize("name", ["cuckoo", "random", "de", "rl"])
def test_stopped_and_resumed_run_equals_uninterrupted_run(name, tmp_path):
    budget = 160 if name == "rl" else 600
    full = run(name, rastrigin, budget, seed=3)
    part = run(name, rastrigin, budget, seed=3, checkpoint=tmp_path,
               callback=lambda p: p.n_evals >= budget // 2)
    assert part.message == "stopped by the callback" and part.nfev < budget
    seen = []
    resumed = run(name, rastrigin, budget, seed=3, checkpoint=tmp_path, resume=True,
                  callback=lambda p: seen.append(p.replayed))
    assert same(full, resumed)
    assert any(seen) and not all(seen)
    again = run(name, rastrigin, budget, seed=3, checkpoint=tmp_path, resume=True)
    assert same(full, again)  # a finished checkpoint replays to the same result


def test_checkpoint_is_plain_json_and_npz_and_refuses_other_problems(tmp_path):
    res = run("cuckoo", sphere, 300, seed=1, checkpoint=tmp_path)
    meta = json.loads((tmp_path / "checkpoint.json").read_text())
    assert meta["format"] == "fohflc-gym/tuner-checkpoint" and meta["finished"]
    assert meta["counters"]["n_evals"] == 300 and meta["seed"]["entropy"] == 1
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["checkpoint.json", meta["state_file"]]
    with np.load(tmp_path / meta["state_file"], allow_pickle=False) as z:
        np.testing.assert_array_equal(z["X"], res.history.x)
        assert z["state_nests"].shape == (25, D)
    with pytest.raises(ValueError, match="already holds a run; pass resume=True"):
        run("cuckoo", sphere, 300, seed=1, checkpoint=tmp_path)
    ckpt = tmp_path / "checkpoint.json"
    with pytest.raises(ValueError, match="only extend it to a larger budget, not 275"):
        run("cuckoo", sphere, 275, seed=1, checkpoint=tmp_path, resume=True)
    # (a larger budget extends the finished run: tests/test_extend_budget.py)
    for kw, what in [({"seed": 2}, "seed"), ({"f": rastrigin}, "objective")]:
        args = {"f": sphere, "budget": 300, "seed": 1, **kw}
        with pytest.raises(ValueError, match=f"checkpoint {ckpt} is from another problem "
                                             rf"\({what}\)"):
            run("cuckoo", checkpoint=tmp_path, resume=True, **args)
    with pytest.raises(ValueError, match="bounds and scale"):
        tuners.get("cuckoo")().minimize(sphere, BOX * 2, budget=300, seed=1,
                                        checkpoint=tmp_path, resume=True)
    with pytest.raises(ValueError, match="tuner settings"):
        tuners.get("cuckoo")(pa=0.3).minimize(sphere, BOX, budget=300, seed=1,
                                              checkpoint=tmp_path, resume=True)
    meta["version"] = 99
    ckpt.write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=f"checkpoint file {ckpt} has format version 99"):
        run("cuckoo", sphere, 300, seed=1, checkpoint=tmp_path, resume=True)
    ckpt.write_text("{not json")
    with pytest.raises(ValueError, match=f"checkpoint file {ckpt} cannot be read as JSON"):
        Checkpoint(tmp_path).load()


def _resign(folder: Path, arrays: dict | None = None, **meta_changes) -> None:
    """Rewrite a checkpoint with edited arrays/meta and fresh, valid digests (as a careful
    forger, or another version of the tuners, would)."""
    import hashlib
    import io

    from tuners.checkpoint import meta_digest

    meta = json.loads((folder / "checkpoint.json").read_text())
    npz = folder / meta["state_file"]
    if arrays is not None:
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        npz.write_bytes(buf.getvalue())
    meta.update(meta_changes)
    meta["state_sha256"] = hashlib.sha256(npz.read_bytes()).hexdigest()
    meta["meta_sha256"] = meta_digest(meta)
    (folder / "checkpoint.json").write_text(json.dumps(meta))


def _arrays(folder: Path) -> tuple[dict, Path]:
    meta = json.loads((folder / "checkpoint.json").read_text())
    npz = folder / meta["state_file"]
    with np.load(npz) as z:
        return dict(z), npz


def test_tampered_history_is_detected_on_replay(tmp_path):
    run("cuckoo", sphere, 300, seed=1, checkpoint=tmp_path,
        callback=lambda p: p.n_evals >= 100)
    arrays, _ = _arrays(tmp_path)
    arrays["U"][3, 0] = 0.123  # as if another tuner version had written it
    _resign(tmp_path, arrays)
    with pytest.raises(ValueError, match="does not match this run: batch 0") as info:
        run("cuckoo", sphere, 300, seed=1, checkpoint=tmp_path, resume=True)
    # the message names the likeliest cause for a per-machine tuner, and the section it points
    # at exists
    assert "other SIMD kernels" in str(info.value)
    docs = Path(__file__).resolve().parents[1] / "docs" / "reproducibility.md"
    assert "## Resuming on another CPU" in docs.read_text()
    # the checkpoint records the kernels it was written on; when they are not this process's,
    # the error names both
    from tuners import _portable

    meta = json.loads((tmp_path / "checkpoint.json").read_text())
    assert meta["kernels"] == _portable.kernels()
    other = {**meta["kernels"], "OPENBLAS_CORETYPE": "Prescott-from-elsewhere"}
    _resign(tmp_path, kernels=other)
    with pytest.raises(ValueError, match="written on other SIMD kernels .*"
                       "OPENBLAS_CORETYPE Prescott-from-elsewhere.*this process: "):
        run("cuckoo", sphere, 300, seed=1, checkpoint=tmp_path, resume=True)


@pytest.fixture
def stopped_run(tmp_path):
    """A cuckoo run on a log-scaled box checkpointed after 100 of 300 evaluations."""
    box, scale = np.tile([1e-3, 10.0], (D, 1)), "log"
    ckpt = tmp_path / "ckpt"

    def go(**kw):
        return tuners.get("cuckoo")().minimize(rosenbrock, box, budget=300, seed=1, scale=scale,
                                               checkpoint=ckpt, **kw)

    part = go(callback=lambda p: p.n_evals >= 100)
    assert part.nfev == 100
    return ckpt, lambda: go(resume=True), part


def test_edited_checkpoint_is_refused_naming_the_file(stopped_run):
    ckpt, resume, part = stopped_run
    meta_path = ckpt / "checkpoint.json"
    good_meta = meta_path.read_bytes()
    arrays, npz = _arrays(ckpt)
    good_npz = npz.read_bytes()

    def restore():
        meta_path.write_bytes(good_meta)
        npz.write_bytes(good_npz)

    # an edited value: the best becomes 1e-12
    edited = {**arrays, "fun": arrays["fun"].copy()}
    edited["fun"][7] = 1e-12
    np.savez(npz, **edited)
    with pytest.raises(ValueError, match=f"state file {npz} does not match the SHA-256"):
        resume()
    restore()
    # an edited point: Kp1 = 123
    edited = {**arrays, "X": arrays["X"].copy()}
    edited["X"][int(np.argmin(arrays["fun"])), 0] = 123.0
    np.savez(npz, **edited)
    with pytest.raises(ValueError, match=f"state file {npz} does not match the SHA-256"):
        resume()
    restore()
    # a truncated state file
    npz.write_bytes(good_npz[: len(good_npz) // 2])
    with pytest.raises(ValueError, match=f"state file {npz} does not match the SHA-256"):
        resume()
    restore()
    # an edited best value in the JSON, and a key dropped from it
    meta = json.loads(good_meta)
    meta["best"]["fun"] = 1e-12
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=f"checkpoint file {meta_path} does not match its SHA"):
        resume()
    meta = json.loads(good_meta)
    del meta["rng_state"]
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=f"checkpoint file {meta_path} does not match its SHA"):
        resume()
    del meta["meta_sha256"]
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=f"checkpoint file {meta_path} lacks its SHA-256"):
        resume()
    # dropped and re-signed: the missing key is named
    restore()
    meta = json.loads(good_meta)
    del meta["rng_state"]
    meta["meta_sha256"] = __import__("tuners.checkpoint").checkpoint.meta_digest(meta)
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=f"checkpoint file {meta_path} lacks rng_state"):
        resume()
    restore()
    npz.unlink()
    with pytest.raises(ValueError, match=f"state file {npz} cannot be read"):
        resume()
    restore()
    # untouched, it still resumes to the uninterrupted result, bit for bit
    full = tuners.get("cuckoo")().minimize(rosenbrock, np.tile([1e-3, 10.0], (D, 1)), budget=300,
                                           seed=1, scale="log")
    assert same(full, resume())


def test_re_signed_edits_are_caught_by_the_replay(stopped_run):
    ckpt, resume, part = stopped_run
    meta_path = ckpt / "checkpoint.json"
    good_meta = meta_path.read_text()
    arrays, npz = _arrays(ckpt)
    good_npz = npz.read_bytes()
    best = int(np.argmin(arrays["fun"]))
    # a point that is not the image of its cube point (Kp1 = 123)
    edited = {**arrays, "X": arrays["X"].copy()}
    edited["X"][best, 0] = 123.0
    _resign(ckpt, edited)
    with pytest.raises(ValueError, match=f"checkpoint {meta_path} does not match this run: the "
                                         "box points recorded for batch 0"):
        resume()
    # a best value nobody computed: caught by re-evaluating the best point
    meta_path.write_text(good_meta)
    npz.write_bytes(good_npz)
    edited = {**arrays, "fun": arrays["fun"].copy()}
    edited["fun"][best] = 1e-12
    _resign(ckpt, edited)
    with pytest.raises(ValueError, match=rf"checkpoint {meta_path} does not match this run: its "
                                         rf"best point \(evaluation {best}\) re-evaluates to"):
        resume()


PORTABLE_SCRIPT = textwrap.dedent("""
    import sys
    import numpy as np
    import tuners
    from tuners.testfunctions import rosenbrock

    bounds = np.tile([1e-4, 300.0], (6, 1))
    out = {}
    for name, kw in (("cuckoo", {"n_nests": 10}), ("random", {})):
        r = tuners.get(name)(**kw).minimize(rosenbrock, bounds, budget=410, seed=5, scale="log")
        out[name + "_x"], out[name + "_fun"] = r.history.x, r.history.fun
    np.savez(sys.argv[1], **out)
""")


def test_tuning_is_bit_identical_without_avx512(tmp_path):
    """A seeded run gives the same bits whether numpy dispatches AVX-512 or not."""
    script, out = tmp_path / "run.py", tmp_path / "out.npz"
    script.write_text(PORTABLE_SCRIPT)
    env = dict(os.environ)
    if numpy_cpu_features().get("X86_V4"):  # else this machine compares two plain runs
        env["NPY_DISABLE_CPU_FEATURES"] = "X86_V4"
    r = subprocess.run([sys.executable, str(script), str(out)], env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    bounds = np.tile([1e-4, 300.0], (6, 1))
    with np.load(out) as z:
        for name, kw in (("cuckoo", {"n_nests": 10}), ("random", {})):
            h = tuners.get(name)(**kw).minimize(rosenbrock, bounds, budget=410, seed=5,
                                                scale="log").history
            assert z[name + "_x"].tobytes() == h.x.tobytes(), name
            assert z[name + "_fun"].tobytes() == h.fun.tobytes(), name


def test_portable_functions_follow_numpy_conventions():
    from tuners import _portable

    x = np.array([[0.0, 1.0], [-1.0, np.inf]])
    np.testing.assert_array_equal(_portable.log10(x), [[-np.inf, 0.0], [np.nan, np.inf]])
    np.testing.assert_array_equal(_portable.log(x), [[-np.inf, 0.0], [np.nan, np.inf]])
    np.testing.assert_array_equal(_portable.exp([0.0, 1000.0, -np.inf]), [1.0, np.inf, 0.0])
    np.testing.assert_array_equal(_portable.pow([4.0, -8.0, 0.0, 10.0], [0.5, 1 / 3, -1.0, 400]),
                                  [2.0, np.nan, np.inf, np.inf])
    np.testing.assert_array_equal(_portable.exp10([2.0, -1.0]), [100.0, 0.1])
    assert _portable.log10(np.ones((2, 3))).shape == (2, 3)
    rng = np.random.default_rng(0)
    t = rng.random(1000) * 6 - 3
    # agrees with numpy to the last bit or two, whatever numpy dispatches to
    np.testing.assert_allclose(_portable.exp10(t), 10.0 ** t, rtol=1e-15)
    np.testing.assert_allclose(_portable.pow(np.abs(t), 1 / 1.5), np.abs(t) ** (1 / 1.5),
                               rtol=1e-15)
    import math
    assert _portable.log10(t + 4).tolist() == [math.log10(v) for v in (t + 4).tolist()]


KILL_SCRIPT = textwrap.dedent("""
    import sys, time
    import numpy as np
    import tuners
    from tuners.testfunctions import rastrigin

    def slow(X):
        time.sleep(0.004)  # long enough that the kill lands mid-run
        return rastrigin(X)

    bounds = np.tile([-3.0, 7.0], (18, 1))
    res = tuners.get("cuckoo")(n_nests=10).minimize(slow, bounds, budget=2010, seed=11,
                                                   checkpoint=sys.argv[1], resume=True)
    np.savez(sys.argv[2], x=res.x, fun=res.fun, hx=res.history.x, hf=res.history.fun,
             nfev=res.nfev)
""")


def _kill_when(proc, ckpt: Path, n_evals: int) -> int:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            done = json.loads((ckpt / "checkpoint.json").read_text())["counters"]["n_evals"]
        except (OSError, ValueError, KeyError):
            done = 0
        if done >= n_evals:
            break
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    return done


@pytest.mark.slow
def test_sigkilled_run_resumes_to_the_uninterrupted_result(tmp_path):
    script, ckpt, out = tmp_path / "run.py", tmp_path / "ckpt", tmp_path / "out.npz"
    script.write_text(KILL_SCRIPT)
    cmd = [sys.executable, str(script), str(ckpt), str(out)]
    for target in (500, 1200):  # killed twice, at moments not synchronised with the writes
        proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
        done = _kill_when(proc, ckpt, target)
        assert proc.returncode == -signal.SIGKILL and target <= done < 2010
        meta, _ = Checkpoint(ckpt).load()  # whatever instant the kill hit, it loads
        assert not meta["finished"] and meta["counters"]["n_evals"] >= done
    subprocess.run(cmd, check=True, capture_output=True)
    full = tuners.get("cuckoo")(n_nests=10).minimize(rastrigin, BOX, budget=2010, seed=11)
    with np.load(out) as z:
        assert int(z["nfev"]) == full.nfev == 2010
        assert float(z["fun"]) == full.fun
        np.testing.assert_array_equal(z["x"], full.x)
        np.testing.assert_array_equal(z["hx"], full.history.x)
        np.testing.assert_array_equal(z["hf"], full.history.fun)


@pytest.mark.slow
def test_dask_local_cluster_gives_the_in_process_result():
    distributed = pytest.importorskip("distributed")
    from tuners.compare import compare

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        ref = run("cuckoo", rastrigin, 300, seed=4)
        assert same(ref, run("cuckoo", rastrigin, 300, seed=4, executor=client))
        by_address = run("cuckoo", rastrigin, 300, seed=4, executor=cluster.scheduler_address)
        assert same(ref, by_address) and by_address.executor == "dask"
        specs = {"cuckoo": {}, "random": {}}
        local = compare(rastrigin, BOX, specs, 100, [0, 1])
        spread = compare(rastrigin, BOX, specs, 100, [0, 1], executor=client, distribute="runs")
        for t in specs:
            for a, b in zip(local.results[t], spread.results[t], strict=True):
                assert same(a, b)
        assert spread.summary["cuckoo"]["median"] == local.summary["cuckoo"]["median"]


@pytest.mark.slow
def test_entry_point_plugin_is_found_and_runs(tmp_path, monkeypatch):
    # Built from a copy: pip leaves build/ and *.egg-info beside the sources it builds.
    plugin = tmp_path / "src"
    shutil.copytree(Path(__file__).parent / "plugins" / "fohflc_example_tuner", plugin)
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--no-build-isolation", "--no-index", "--target", str(site), str(plugin)],
                   check=True, capture_output=True)
    monkeypatch.syspath_prepend(str(site))
    assert "example-es" in tuners.available()
    cls = tuners.get("example-es")
    assert cls.__module__ == "fohflc_example_tuner"
    res = cls(n_offspring=8).minimize(sphere, BOX, budget=401, seed=0)
    assert res.nfev == 401 and res.fun < 0.5 * res.history.fun[0]
    assert same(res, cls(n_offspring=8).minimize(sphere, BOX, budget=401, seed=0))


def test_random_replacement_variant_of_cuckoo():
    same_nest = tuners.get("cuckoo")().minimize(rastrigin, BOX, budget=1025, seed=0)
    rand_nest = tuners.get("cuckoo")(replacement="random").minimize(rastrigin, BOX, budget=1025,
                                                                   seed=0)
    assert rand_nest.nfev == 1025 and not np.array_equal(same_nest.history.x,
                                                         rand_nest.history.x)
    h = rand_nest.history
    assert rand_nest.fun < 0.9 * h.fun[h.batch == 0].min()


def test_executor_specs_from_the_command_line():
    from tuners.executors import make_executor

    ref = run("cuckoo", sphere, 100)
    for spec in ("none", "threads:2", "processes:2"):
        ex, close = make_executor(spec)
        try:
            assert same(ref, run("cuckoo", sphere, 100, executor=ex))
        finally:
            close()
    for bad in ("gpu", "threads:0", "processes:x"):
        with pytest.raises(ValueError, match="executor"):
            make_executor(bad)
    with pytest.raises(ValueError, match="must be a Dask scheduler address"):
        run("cuckoo", sphere, 100, executor="localhost")


@pytest.mark.slow
def test_dask_local_workers_run_one_numba_thread_each():
    pytest.importorskip("distributed")
    import os

    from tuners.executors import make_executor

    before = os.environ.get("NUMBA_NUM_THREADS")
    client, close = make_executor("dask-local:2")
    try:
        def threads():
            import numba
            return numba.get_num_threads()

        assert set(client.run(threads).values()) == {1}
        assert client.submit(threads, pure=False).result() == 1
    finally:
        close()
    assert os.environ.get("NUMBA_NUM_THREADS") == before  # the caller's environment is restored


def test_comparison_statistics_against_hand_computed_values():
    from tuners.compare import a12, a12_magnitude, holm, min_mann_whitney_p

    # A12 over all 9 pairs: a beats b in 8, ties in 1 -> (8 + 0.5) / 9
    assert a12([1.0, 2.0, 3.0], [3.0, 4.0, 5.0]) == pytest.approx(8.5 / 9)
    assert a12([1.0, 2.0], [1.0, 2.0]) == 0.5 and a12([5.0], [1.0]) == 0.0
    assert [a12_magnitude(v) for v in (0.5, 0.6, 0.69, 0.9, 0.1)] == \
        ["negligible", "small", "medium", "large", "large"]
    # Holm: sorted 0.01, 0.02, 0.04 -> 0.03, 0.04, 0.04 (monotone), back in input order
    assert holm([0.04, 0.01, 0.02]) == pytest.approx([0.04, 0.03, 0.04])
    assert holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    assert min_mann_whitney_p(3, 3) == pytest.approx(0.1)
    assert min_mann_whitney_p(10, 10) == pytest.approx(2 / 184756)


def test_comparison_warns_when_seeds_cannot_reach_significance():
    from tuners.compare import compare

    few = compare(sphere, BOX, {"cuckoo": {}, "random": {}, "de": {"popsize": 1}}, 60, [0, 1, 2])
    assert any("no pair can be significant" in w for w in few.warnings)
    assert few.friedman is not None and few.friedman["blocks"] == 3
    assert sum(few.friedman["mean_ranks"].values()) == pytest.approx(1 + 2 + 3)
    enough = compare(sphere, BOX, ["cuckoo", "random"], 60, list(range(6)))
    assert enough.warnings == [] and enough.friedman is None
    (a, b), v = next(iter(enough.pairwise.items()))
    assert v["p_holm"] == v["p"]  # one pair: Holm changes nothing


def test_runtime_ecdf_counts_first_hits_and_ignores_bounds():
    from tuners.plots import ecdf_targets, runtime_ecdf

    def hist(values, bound=None):
        v = np.asarray(values, dtype=float)
        return History(x=np.zeros((len(v), 1)), fun=v, batch=np.arange(len(v)),
                       time=np.zeros(len(v)), is_bound=bound)

    a = hist([8.0, 4.0, 2.0, 1.0])
    # the 0.5 at evaluation 2 is only a lower bound: it reaches no target
    b = hist([8.0, 0.5, 8.0, 2.0], bound=np.array([False, True, False, False]))
    targets = np.array([4.0, 1.0])
    np.testing.assert_allclose(runtime_ecdf([a], targets, 4), [0.0, 0.5, 0.5, 1.0])
    np.testing.assert_allclose(runtime_ecdf([b], targets, 4), [0.0, 0.0, 0.0, 0.5])
    np.testing.assert_allclose(runtime_ecdf([a, b], targets, 5), [0, 0.25, 0.25, 0.75, 0.75])
    t = ecdf_targets({"a": [a], "b": [b]}, n_targets=5)
    assert t[0] == 8.0 and t[-1] == 1.0 and np.all(np.diff(t) < 0)


def test_a_checkpointed_run_holds_a_lock_that_a_second_run_of_it_respects(tmp_path):
    import socket
    import threading

    from tuners.checkpoint import RunLock, RunLocked

    ckpt = tmp_path / "run"
    lock = tmp_path / "run.lock"
    host = socket.gethostname()
    # held by a live process (this one, through the file only): refused before anything is read
    # or written
    lock.write_text(json.dumps({"pid": os.getpid(), "host": host}))
    with pytest.raises(RunLocked, match=f"being run by process {os.getpid()} on host {host}"):
        run("cuckoo", sphere, 100, seed=1, checkpoint=ckpt)
    assert not ckpt.exists() and lock.read_text() == json.dumps({"pid": os.getpid(),
                                                                 "host": host})
    # a lock whose process is gone is taken over; the run's own lock is removed when it ends
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    lock.write_text(json.dumps({"pid": int(gone.stdout), "host": host}))
    seen = []
    run("cuckoo", sphere, 100, seed=1, checkpoint=ckpt,
        callback=lambda p: seen.append(json.loads(lock.read_text())["pid"]))
    assert seen and set(seen) == {os.getpid()} and not lock.exists()
    # nested in the same thread: allowed, and the file stays until the outermost release;
    # another thread of this process is refused like another process
    errors = []
    with RunLock(ckpt):
        with RunLock(ckpt):
            pass
        assert lock.is_file()

        def other():
            try:
                RunLock(ckpt).acquire()
            except RunLocked as exc:
                errors.append(str(exc))

        t = threading.Thread(target=other)
        t.start()
        t.join()
    assert not lock.exists() and len(errors) == 1 and "another thread" in errors[0]


def test_taking_over_a_stale_lock_never_removes_one_taken_meanwhile(tmp_path):
    from tuners.checkpoint import RunLock

    lk = RunLock(tmp_path / "run")
    stale = json.dumps({"pid": 999999999, "host": "h"})
    fresh = json.dumps({"pid": os.getpid(), "host": "h"})
    # another process replaced the stale file after this one read it: the fresh one stays
    lk.path.write_text(fresh)
    assert not lk._take_over(stale)
    assert lk.path.read_text() == fresh and len(list(tmp_path.iterdir())) == 1
    # still the stale file: removed
    lk.path.write_text(stale)
    assert lk._take_over(stale) and not list(tmp_path.iterdir())
    # gone meanwhile: nothing to do
    assert not lk._take_over(stale)


def test_objective_returning_minus_inf_is_refused_naming_the_point(tmp_path):
    # -inf used to become the best value (success=True, fun=-inf) without a word.
    calls = []
    broken = [True]

    def f(X):
        calls.append(len(X))
        y = sphere(X)
        if len(calls) == 3 and broken[0]:
            y[4] = -np.inf
        return y

    with pytest.raises(ValueError, match=r"returned -inf for the point x = \[.*\(evaluation "
                                         r"54, batch 2\): values must be > -inf"):
        run("random", f, 300, seed=1, checkpoint=tmp_path)
    # the checkpoint holds the two batches before the refused one, and resumes from there
    meta = json.loads((tmp_path / "checkpoint.json").read_text())
    assert not meta["finished"] and meta["counters"]["n_evals"] == 50
    broken[0] = False
    assert run("random", f, 300, seed=1, checkpoint=tmp_path, resume=True).nfev == 300
    # +inf and NaN keep their meaning: the worst value
    def g(X):
        y = sphere(X)
        y[X[:, 0] > 6.0] = np.inf
        y[X[:, 0] < -2.0] = np.nan
        return y

    with pytest.warns(RuntimeWarning, match="NaN counts as"):
        res = run("random", g, 300, seed=1)
    assert np.isfinite(res.fun) and res.n_nan > 0


def test_resume_refusal_names_the_differing_key_not_the_dicts(tmp_path):
    def described(X):
        return sphere(X)

    # a long description, as the arm's objective records its scenario and conditions
    described.describe = lambda: {"name": "arm", "weights": list(range(200)),
                                  "scenario": {"payload": 1.0, "delay": 0.002}}
    run("cuckoo", described, 300, seed=1, checkpoint=tmp_path)
    with pytest.raises(ValueError) as info:
        tuners.get("cuckoo")(pa=0.3).minimize(described, BOX, budget=300, seed=1,
                                              checkpoint=tmp_path, resume=True)
    msg = str(info.value)
    assert "settings.pa 0.25 (checkpoint) vs 0.3 (this run)" in msg and "\n" not in msg
    assert len(msg) < 300, msg

    def other(X):
        return sphere(X)

    other.describe = lambda: {"name": "arm", "weights": list(range(200)),
                              "scenario": {"payload": 2.0, "delay": 0.002}}
    with pytest.raises(ValueError) as info:
        tuners.get("cuckoo")().minimize(other, BOX, budget=300, seed=1,
                                        checkpoint=tmp_path, resume=True)
    msg = str(info.value)
    assert "objective.scenario.payload 1.0 (checkpoint) vs 2.0 (this run)" in msg
    assert "weights" not in msg and len(msg) < 300, msg
