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
def test_fidelity_readings():
    from fohflc.studies.fidelity import run_readings

    rows = run_readings()["rows"]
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
