"""Physics of eq. 1 checked from the outside: energy, work, mass matrix, gravity by hand."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from fohflc_gym.control.kernels import no_controller
from fohflc_gym.engine import WORK_ROWS, rk4_step
from fohflc_gym.plant import (
    PlantParams,
    coriolis,
    forward_dynamics,
    friction,
    gravity,
    kinetic_energy,
    mass_matrix,
    potential_energy,
)

MO = 0.56699


def energy(x, params, mo=MO):
    return kinetic_energy(x[:2], x[2:4], params, mo) + potential_energy(x[:2], params, mo)


def test_energy_conserved_without_friction_and_torque():
    p = PlantParams(b11=0.0, b21=0.0)
    x0 = np.array([0.3, -0.8, 1.5, -2.0])

    def rhs(_t, x):
        return np.concatenate([x[2:], forward_dynamics(x[:2], x[2:], [0.0, 0.0], p, MO)])

    sol = solve_ivp(rhs, (0, 3.0), x0, method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=True)
    e = np.array([energy(sol.sol(t), p) for t in np.linspace(0, 3.0, 50)])
    assert np.ptp(e) < 1e-8 * np.max(np.abs(e))
    # The project's own RK4 at its 1e-4 s step conserves it too, and lands where DOP853 does.
    x, out, work = x0.copy(), np.empty(4), np.empty((WORK_ROWS, 4))
    pay = np.array([0.0, 1.0, 0.0, MO])
    dist = np.zeros(5)
    traj = np.array([2.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    for k in range(10000):
        rk4_step(k * 1e-4, x, 1e-4, 0.0, 0.0, p.as_array(), pay, dist, traj, 0, no_controller(),
                 work, out)
        x[:] = out
    assert abs(energy(x, p) - e[0]) < 1e-9 * abs(e[0])
    np.testing.assert_allclose(x, sol.sol(1.0), rtol=1e-7, atol=1e-9)


def test_energy_change_equals_work_of_torques_minus_friction_losses():
    p = PlantParams()
    tau = np.array([1.2, -0.4])
    x0 = np.array([0.1, 0.5, 0.0, 0.0, 0.0, 0.0])  # last two: work of torques, friction loss

    def rhs(_t, s):
        q, qd = s[:2], s[2:4]
        qdd = forward_dynamics(q, qd, tau, p, MO)
        return np.concatenate([qd, qdd, [tau @ qd, qd @ friction(qd, p)]])

    sol = solve_ivp(rhs, (0, 2.0), x0, method="DOP853", rtol=1e-12, atol=1e-12)
    s = sol.y[:, -1]
    d_energy = energy(s[:4], p) - energy(x0[:4], p)
    assert s[5] > 0.01  # friction actually did something
    assert d_energy == pytest.approx(s[4] - s[5], rel=1e-8, abs=1e-10)


@settings(max_examples=200, deadline=None)
@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(0, 2.0))
def test_mass_matrix_symmetric_positive_definite(q1, q2, mo):
    m = mass_matrix([q1, q2], PlantParams(), mo)
    assert m[0, 1] == m[1, 0]
    assert np.all(np.linalg.eigvalsh(m) > 0)


def test_gravity_at_hand_computed_poses():
    p = PlantParams()
    g = 9.81
    # theta1 = theta2 = 0: both links horizontal, every lever arm at full length.
    g11 = (0.392924 * 0.104648 + 0.094403 * (0.2032 + 0.081788) + MO * (0.2032 + 0.1524)) * g
    g22 = (0.094403 * 0.081788 + MO * 0.1524) * g
    np.testing.assert_allclose(gravity([0.0, 0.0], p, MO), [g11, g22], rtol=1e-12)
    # theta1 = pi/3, theta2 = pi/6: link 2 points straight up, so it carries no gravity torque.
    g11 = (0.392924 * 0.104648 + (0.094403 + MO) * 0.2032) * g * 0.5
    np.testing.assert_allclose(gravity([np.pi / 3, np.pi / 6], p, MO), [g11, 0.0],
                               rtol=1e-12, atol=1e-14)
    assert np.all(gravity([0.3, 0.2], PlantParams(gravity="horizontal"), MO) == 0.0)
    gj = gravity([0.3, 0.2], PlantParams(gravity="joint1"), MO)
    assert gj[1] == 0.0 and gj[0] == gravity([0.3, 0.2], p, MO)[0]


def test_forward_dynamics_solves_eq1_and_broadcasts():
    rng = np.random.default_rng(0)
    q, qd, tau = rng.normal(size=(3, 7, 5, 2))
    mo = rng.uniform(0, 1, size=(7, 5))
    p = PlantParams()
    qdd = forward_dynamics(q, qd, tau, p, mo)
    assert qdd.shape == (7, 5, 2)
    lhs = (np.einsum("...ij,...j->...i", mass_matrix(q, p, mo), qdd) + coriolis(q, qd, p, mo)
           + friction(qd, p) + gravity(q, p, mo))
    np.testing.assert_allclose(lhs, tau, rtol=1e-10, atol=1e-10)
    # A single state against a batch of torques.
    assert forward_dynamics([0.0, 0.0], [0.0, 0.0], tau[0], p, MO).shape == (5, 2)


def test_scaled_params_and_bad_input():
    p = PlantParams().scaled(m1=1.05, b21=0.95)
    assert p.m1 == pytest.approx(0.392924 * 1.05) and p.b21 == pytest.approx(0.3530776 * 0.95)
    assert p.m2 == PlantParams().m2
    with pytest.raises(ValueError, match="m1"):
        PlantParams(m1=-0.1)
    with pytest.raises(ValueError, match="gravity"):
        PlantParams(gravity="sideways")
    with pytest.raises(ValueError, match="m2"):
        PlantParams().scaled(m2=0.0)
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 2\)"):
        forward_dynamics([0.0, 0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="tau"):
        forward_dynamics([0.0, 0.0], [0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="payload"):
        forward_dynamics([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], payload=-1.0)
