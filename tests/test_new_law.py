"""The worked example of a new control law (docs/new-law.md): sliding mode with a boundary layer.

The ``SMC`` kernel of `fohflc_gym.control.kernels` and its C generator are in the package; the
kind is a user's module, ``examples/kinds_sliding.py``, registered with ``--kind-module``. These
tests hold the route the docs walk: the kernel computes the law it documents in both timings,
the lane backend hands it to numba and says so, and end to end ``fohflc tune`` -> ``fohflc study
deployment --kinds ... smc`` -> ``fohflc export`` -> ``CPolicy`` equal to the engine bit for bit
-> ``fohflc study score``.
"""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

import fohflc_gym  # noqa: F401  (registers the envs)
from fohflc_gym.control import KINDS, load_module, unregister
from fohflc_gym.control.kernels import SMC, continuous_torque, sampled_torque
from fohflc_gym.scenarios import get_scenario

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = str(ROOT / "examples" / "kinds_sliding.py")


@pytest.fixture
def smc():
    """The example kind, registered for one test."""
    load_module(EXAMPLE)
    yield KINDS["smc"]
    unregister("smc")


def _law(e, de, q):
    """The documented law in NumPy: s = de + lambda e, Kd s + K sat(s / phi), the clip."""
    lam, kd, k, phi, lim = q
    s = de + lam * e
    return np.clip(kd * s + k * np.clip(s / phi, -1.0, 1.0), -lim, lim)


def test_the_kernel_is_the_documented_law_in_both_timings(smc):
    params = smc.params_class(lambda1=40.0, Kd1=5.0, K1=2.0, phi1=0.3,
                              lambda2=20.0, Kd2=2.0, K2=1.5, phi2=0.1)
    pk = smc.pack(params, torque_limit=20.0)
    assert pk.kind == SMC and pk.n_states == 0 and pk.n_sos == 0
    rng = np.random.default_rng(3)
    for _ in range(200):
        e, de = rng.normal(size=2) * rng.choice([1e-3, 1e-1, 10.0]), rng.normal(size=2)
        obs = np.zeros(15)
        obs[0:2], obs[2:4] = e, de
        z = np.zeros((1, 2))
        got = np.array(sampled_torque(SMC, obs, pk.ctrl, z))
        want = np.array([_law(e[0], de[0], (40.0, 5.0, 2.0, 0.3, 20.0)),
                         _law(e[1], de[1], (20.0, 2.0, 1.5, 0.1, 20.0))])
        np.testing.assert_allclose(got, want, rtol=1e-15, atol=0)
        # continuous timing: the same law on the ODE state and the time data
        x = np.zeros(4)
        td = np.zeros(14)
        td[0:2], td[2:4] = e, de  # theta = 0, dtheta = 0: the errors are the references
        dx = np.zeros(4)
        assert np.array_equal(np.array(continuous_torque(SMC, x, td, pk.ctrl, dx)), got)
        assert not dx.any()  # no controller states


def test_the_boundary_layer_must_be_positive(smc):
    with pytest.raises(ValueError, match=r"^phi2 \(the boundary layer\) must be > 0 rad/s"):
        smc.params_class(**{**smc.default_params.to_dict(), "phi2": 0.0})
    with pytest.raises(ValueError, match="^gain K1 must be finite and >= 0"):
        smc.params_class(**{**smc.default_params.to_dict(), "K1": -1.0})


def test_the_design_space_faces_are_physical_or_marked_arbitrary(smc):
    space = smc.search_space()
    assert space is smc.design_space and len(space.bounds) == smc.layout.dim
    arbitrary = [(n, f) for i, n in enumerate(smc.layout.names) for j, f in
                 enumerate(("lower", "upper")) if space.faces[i][j] is None]
    assert arbitrary == [("phi1", "upper"), ("phi2", "upper")]
    # the paper box lies inside the study's box, and holds the default
    assert np.all(space.bounds[:, 0] <= smc.layout.bounds[:, 0])
    assert np.all(smc.layout.bounds[:, 1] <= space.bounds[:, 1])
    x = smc.layout.to_vector(smc.default_params)
    assert np.all((smc.layout.bounds[:, 0] <= x) & (x <= smc.layout.bounds[:, 1]))


def test_the_lane_backend_leaves_the_new_kernel_to_numba_and_says_so(smc):
    """A kernel lanes.cpp does not transcribe runs on numba, with the same numbers, and the
    result's ``config["backend"]`` names why (``FOHFLC_BACKEND``'s default is the lanes)."""
    from fohflc_gym.backend import coverage
    from fohflc_gym.engine import CONTINUOUS, SAMPLED
    from fohflc_gym.evaluate import evaluate_batch

    sc = get_scenario("nominal").replace(duration=0.1)
    x = np.array([smc.layout.to_vector(smc.default_params)])
    for timing, code, dt in (("continuous", CONTINUOUS, None), ("sampled", SAMPLED, 1e-3)):
        why = f"kernel {SMC} in {timing} timing is not covered"
        assert coverage(SMC, code, np.zeros((1, 1, 6)), np.zeros(1)) == why
        default = evaluate_batch("smc", x, sc, timing=timing, control_dt=dt)
        lanes = evaluate_batch("smc", x, sc, timing=timing, control_dt=dt, backend="c")
        ref = evaluate_batch("smc", x, sc, timing=timing, control_dt=dt, backend="numba")
        assert default.config["backend"] == lanes.config["backend"] == f"numba ({why})"
        assert ref.config["backend"] == "numba"
        np.testing.assert_array_equal(lanes.cof, ref.cof)
        np.testing.assert_array_equal(default.iae, ref.iae)
        assert np.all(ref.cof < 1.0) and not ref.diverged.any()


def test_the_pages_commands_and_snippet_run_end_to_end(tmp_path, monkeypatch, capsys):
    """docs/new-law.md as written, at its tiny budget: ``--kind-module`` registers the kind,
    ``fohflc tune`` tunes it, it enters the deployment study beside FOHFLC and a baseline (the
    two the study compares) in every table, and its tuned gains export to C whose torques equal
    the engine's, torque for torque, under industrial sensing (the page's snippet) and in the
    scorecard against the study."""
    pytest.importorskip("stable_baselines3")  # the deployment study imports the RL side
    from agents.exported import compiler_available, read_manifest
    from fohflc.cli import main

    if not compiler_available():
        pytest.skip("no C compiler: the export builds the generated C")
    page = (ROOT / "docs" / "new-law.md").read_text()
    shell = re.search(r"```bash\n(.*?)```", page, re.S).group(1).splitlines()
    code = re.search(r"```python\n(import math.*?)```", page, re.S).group(1)
    assert [line.split()[1] for line in shell] == ["tune", "study", "export", "study"]
    assert "smc" not in KINDS  # registered by --kind-module alone
    monkeypatch.chdir(tmp_path)
    try:
        for line in shell:
            argv = [EXAMPLE if a == "examples/kinds_sliding.py" else a
                    for a in shlex.split(line)[1:]]
            assert main(argv) == 0, line
        gains = json.loads(Path("runs/smc/tune/gains.json").read_text())
        assert gains["kind"] == "smc" and set(gains["params"]) == set(KINDS["smc"].layout.names)
        dep = Path("runs/smc/deployment")
        study = json.loads((dep / "study.json").read_text())
        kinds = {"fohflc", "pd-gravity", "smc"}
        assert set(study["summary"]["continuous"]["controllers"]) == kinds
        assert set(study["summary"]["0.001"]["controllers"]) == kinds | {"fohflc (GL)"}
        cell = json.loads((dep / "cells" / "smc-0.001-seed0.json").read_text())
        assert cell["tune"]["nfev"] == 25 and cell["rows"][0]["scenario"] == "nominal"
        md = (dep / "report.md").read_text()
        assert "| 0.001 | smc |" in md and "### smc" in md and "| lambda1 |" in md
        assert (dep / "cof_vs_period.png").stat().st_size > 10_000
        assert read_manifest("runs/smc/c")["kernel"] == "SMC"
        assert "s1 = de1 + lambda1 * e1;" in Path("runs/smc/c/fohflc_smc.c").read_text()
        # the scorecard: the tuned gains (engine) and their C export under the study's exact
        # conditions give the same rows
        score = json.loads(Path("runs/smc/score/study.json").read_text())["newcomers"]
        assert set(score["smc-tuned"]) == {"continuous", "0.001"} and set(score["smc-c"]) == {
            "0.001"}
        assert score["smc-c"]["0.001"][0]["rows"] == score["smc-tuned"]["0.001"][0]["rows"]
        namespace: dict = {}
        exec(compile(code.replace('"examples/kinds_sliding.py"', repr(EXAMPLE)),  # noqa: S102
                     "new-law.md", "exec"), namespace)
        tau_c, tau_engine = namespace["tau_c"], namespace["tau_engine"]
        assert tau_engine.shape == (4000, 2) and np.abs(tau_engine).max() > 0
        assert np.array_equal(tau_c, tau_engine)
        assert namespace["cof_c"] == namespace["cof_engine"]
        assert capsys.readouterr().out.strip().endswith("True True")
    finally:
        unregister("smc")
