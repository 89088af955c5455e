import numpy as np
import pytest

from fohflc_gym import metrics


def test_indices_against_closed_forms():
    t = np.linspace(0.0, 4.0, 40001)
    e = np.stack([np.sin(np.pi * t), 0.1 * t], axis=1)
    np.testing.assert_allclose(metrics.iae(t, e), [8 / np.pi, 0.8], rtol=1e-7)
    np.testing.assert_allclose(metrics.ise(t, e), [2.0, 0.01 * 64 / 3], rtol=1e-7)
    np.testing.assert_allclose(metrics.itae(t, e)[1], 0.1 * 64 / 3, rtol=1e-7)
    assert metrics.cof([1.0, 2.0], (0.5, 2.0)) == 4.5
    tau = np.stack([np.full_like(t, -3.0), np.sin(t)], axis=1)
    np.testing.assert_allclose(metrics.peak_torque(tau), [3.0, 1.0], rtol=1e-6)
    assert metrics.rms_torque(t, tau)[0] == pytest.approx(3.0)
    np.testing.assert_allclose(metrics.peak_error(e), [1.0, 0.4], rtol=1e-6)


def test_divergence_penalty_ranks_by_survival():
    early, late = metrics.divergence_penalty([0.1, 3.9], 4.0)
    assert early > late >= metrics.DIVERGENCE_PENALTY


def test_bad_series():
    with pytest.raises(ValueError, match="shape"):
        metrics.iae(np.arange(3.0), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="increasing"):
        metrics.iae(np.array([0.0, 1.0, 1.0]), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="weights"):
        metrics.cof([1.0, 2.0], (1.0,))
