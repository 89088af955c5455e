"""The fidelity study's readings change what they say, and the quintic trajectory is right."""

from __future__ import annotations

import numpy as np
import pytest

from fohflc_gym.trajectory import Trajectory


def test_quintic_segments():
    tr = Trajectory(kind="quintic")
    t = np.linspace(0.0, 4.0, 40001)
    q, dq, ddq = tr(t)
    np.testing.assert_allclose(q[[0, 20000, 40000]], [[0, 0], [1, 2], [0.5, 4]], atol=1e-15)
    np.testing.assert_allclose(np.gradient(q, t, axis=0), dq, atol=1e-6)
    np.testing.assert_allclose(np.gradient(dq, t, axis=0), ddq, atol=1e-3)
    assert np.allclose(ddq[[0, 20000, 40000]], 0.0)  # zero acceleration at the via-points
    assert dq[10000, 1] == pytest.approx(15 / 8)  # peak speed 15/8 of the mean (cubic: 3/2)
    with pytest.raises(ValueError, match="Trajectory.kind must be one of"):
        Trajectory(kind="linear")


@pytest.mark.slow
def test_fidelity_readings(tmp_path):
    import json

    from fohflc.cli import main

    out = tmp_path / "fidelity.json"
    assert main(["study", "fidelity", "--out", str(out)]) == 0
    assert main(["study", "fidelity", "--out", str(out)]) == 2  # no overwrite without the flag
    rows = json.loads(out.read_text())["rows"]
    by = {(r["reading"], r["controller"], r["scenario"]): r for r in rows}
    base = by[("defaults", "iohflc", "dist-link2")]
    # IOHFLC's link-2 path tops out below the 1 N m disturbance and sits at its ceiling
    assert base["ceiling2"] < 1.0 and base["time_at_ceiling2"] > 0.5
    assert base["ratio2"] > 10
    assert by[("disturbance 0.1 N m", "iohflc", "dist-link2")]["ratio2"] < 1.0
    # every reading changes something (a reading that changes nothing is a broken reading)
    for rd in {r["reading"] for r in rows} - {"defaults"}:
        changed = [by[(rd, k, s)]["iae2"] != by[("defaults", k, s)]["iae2"]
                   for k in ("fohflc", "iohflc") for s in ("nominal", "dist-link2")]
        assert any(changed), rd


def test_pareto_mask_by_hand():
    from fohflc.studies.pareto import pareto_mask

    cost = [1.0, 2.0, 3.0, 2.5, 1.0]
    effort = [5.0, 2.0, 1.0, 3.0, 5.0]
    # (2.5, 3) is beaten by (2, 2); the two equal points (1, 5) both stay
    assert pareto_mask(cost, effort).tolist() == [True, True, True, False, True]


def test_pareto_sweep_end_to_end(tmp_path):
    import json

    from fohflc.cli import main

    out = tmp_path / "p"
    argv = ["study", "pareto", "--controller", "pid", "--weights", "0", "1e-2", "--budget",
            "30", "--control-dt", "1e-3", "--duration", "0.1", "--out", str(out)]
    assert main(argv) == 0
    res = json.loads((out / "front.json").read_text())
    p0, p1 = res["points"]
    assert p0["effort_weight"] == 0.0 and p1["effort_weight"] == 1e-2
    # weighting the effort buys less effort for more COF (or the same point)
    assert p1["effort"] <= p0["effort"] and p1["cof"] >= p0["cof"]
    assert (out / "front.png").stat().st_size > 5_000
    assert main(argv) == 2  # refuses to replace without --resume or --overwrite
    assert main([*argv, "--resume"]) == 0
    assert json.loads((out / "front.json").read_text())["points"] == res["points"]


@pytest.mark.parametrize("name", ["deployment", "fidelity", "pareto", "step_growth"])
def test_studies_run_as_modules(name, capsys):
    import importlib

    mod = importlib.import_module(f"fohflc.studies.{name}")
    with pytest.raises(SystemExit) as exc:
        mod.main(["--help"])
    assert exc.value.code == 0
    assert f"python -m fohflc.studies.{name}" in capsys.readouterr().out
