"""Torque at the bound (`agents.rl.saturation`): the fraction is measured on the torques an
episode applied, on validation episodes only, and the command refuses bad input first."""

from __future__ import annotations

import numpy as np
import pytest

from agents.rl import saturation as sat
from fohflc_gym.scenarios import judged_pairs


class _Constant:
    """A policy with SB3's predict that always commands the same torque."""

    control_dt = 0.01
    torque_limit = 20.0

    def __init__(self, tau):
        self.tau = np.asarray(tau, dtype=np.float64)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.tau.copy(), None


def test_at_bound_fraction_counts_steps_within_the_tolerance():
    tau = np.array([[20.0, 0.0], [-19.9, 5.0], [19.7, -20.0], [0.0, 0.0]])
    np.testing.assert_allclose(sat.at_bound_fraction(tau, 20.0), [0.5, 0.25])
    np.testing.assert_allclose(sat.at_bound_fraction(tau, 20.0, tol=0.02), [0.75, 0.25])
    for bad, match in (((np.zeros((3, 3)), 20.0), "shape"), ((tau, 0.0), "bound"),
                       ((np.zeros((0, 2)), 20.0), "shape")):
        with pytest.raises(ValueError, match=match):
            sat.at_bound_fraction(*bad)
    with pytest.raises(ValueError, match="tol"):
        sat.at_bound_fraction(tau, 20.0, tol=1.0)


@pytest.mark.parametrize("tau, expected", [([20.0, -20.0], [1.0, 1.0]),
                                           ([0.0, 10.0], [0.0, 0.0])])
def test_rows_measure_the_applied_torque_on_validation_episodes(tau, expected):
    rows = sat.saturation_rows(_Constant(tau), "industrial", 0.01, "heldout-noise", 10)
    assert len(rows) == 10
    assert not {(r["scenario"], r["noise_seed"]) for r in rows} & judged_pairs()
    for r in rows:
        # a bang-bang arm spins away: the diverged episode is a row, not an error
        assert np.isfinite(r["cof"])
        np.testing.assert_allclose(r["at_bound"], expected, atol=0.01)
    s = sat.summarise(rows)
    assert s["episodes"] == 10 and s["at_bound"] == pytest.approx(np.mean(expected), abs=0.01)


def test_command_refuses_bad_input_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="--profile"):
        sat.main(["x=nothing*", "--profile", "lab", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="n_episodes"):
        sat.main(["x=nothing*", "--episodes", "3", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="nothing matches"):
        sat.main(["x=nothing*", "--out", str(tmp_path)])
    (tmp_path / "saturation.md").write_text("kept")
    with pytest.raises(ValueError, match="--overwrite"):
        sat.main([f"sac={__file__}", "--out", str(tmp_path)])
    assert (tmp_path / "saturation.md").read_text() == "kept"


def test_command_measures_a_shipped_model_end_to_end(tmp_path):
    """The command as docs/rl.md gives it, on the shipped SAC under ideal sensing: both files
    written, one row per episode, fractions in [0, 1]; a second run without --overwrite is
    refused."""
    import json
    from pathlib import Path

    pytest.importorskip("stable_baselines3")
    sac = Path(__file__).resolve().parents[1] / "agents" / "models" / "sac.zip"
    argv = [f"sac={sac}", "--profile", "ideal", "--episodes", "10", "--out", str(tmp_path)]
    assert sat.main(argv) == 0
    rec = json.loads((tmp_path / "saturation.json").read_text())
    (model,) = rec["entries"]["sac"]["models"].values()
    assert len(model["episodes"]) == 10 and model["summary"]["episodes"] == 10
    assert 0.0 <= model["summary"]["at_bound"] <= 1.0
    assert "| sac |" in (tmp_path / "saturation.md").read_text()
    with pytest.raises(ValueError, match="--overwrite"):
        sat.main(argv)
