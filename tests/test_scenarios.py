import json

import numpy as np
import pytest

from fohflc_gym.disturbance import Disturbance
from fohflc_gym.payload import PayloadSchedule
from fohflc_gym.scenarios import SCENARIOS, Scenario, get_scenario
from fohflc_gym.trajectory import Trajectory


def test_trajectory_meets_via_points_with_zero_end_velocities():
    tr = Trajectory()
    q, qd, qdd = tr([0.0, 2.0, 4.0])
    np.testing.assert_allclose(q, [[0, 0], [1, 2], [0.5, 4]], atol=1e-15)
    np.testing.assert_allclose(qd, 0.0, atol=1e-15)
    # Continuous position and velocity across the via-point; acceleration of eq. 17 by finite
    # differences of the velocity.
    t = np.linspace(0.01, 3.99, 1000)  # avoids t = 2 s, where the acceleration jumps
    q, qd, qdd = tr(t)
    h = 1e-6
    np.testing.assert_allclose((tr(t + h)[0] - tr(t - h)[0]) / (2 * h), qd, atol=1e-6)
    np.testing.assert_allclose((tr(t + h)[1] - tr(t - h)[1]) / (2 * h), qdd, atol=1e-5)
    qa, _, _ = tr([2.0 - 1e-9, 2.0 + 1e-9])
    np.testing.assert_allclose(qa[0], qa[1], atol=1e-8)
    # The cubic peaks at mid-segment: theta2 rate 1.5 rad/s at t = 1 s (2 rad in 2 s).
    assert tr(1.0)[1][1] == pytest.approx(1.5)
    with pytest.raises(ValueError, match="strictly increasing"):
        Trajectory(times=(0.0, 2.0, 2.0), positions=((0, 0), (1, 1), (2, 2)))


def test_payload_schedules():
    st = PayloadSchedule.staircase()
    np.testing.assert_allclose(st([0.0, 0.99, 1.0, 2.5, 3.0, 4.0]),
                               [0.56699, 0.56699, 0.42524, 0.28349, 0.14174, 0.14174])
    ramp = PayloadSchedule.ramp()
    assert ramp(2.0) == pytest.approx(0.5 * (0.56699 + 0.14174))
    assert PayloadSchedule.constant(0.3)(3.7) == 0.3
    with pytest.raises(ValueError, match="payload"):
        PayloadSchedule.from_name("sawtooth")
    with pytest.raises(ValueError, match=">= 0 kg"):
        PayloadSchedule((0.0,), (-0.1,))


def test_sixteen_scenarios_differ_as_specified():
    assert len(SCENARIOS) == 16
    nom = SCENARIOS["nominal"]
    base = nom.plant_params()
    for name, sc in SCENARIOS.items():
        assert sc.name == name and sc.duration == 4.0 and sc.sim_dt == 1e-4
        assert sc.n_steps == 40000
        p = sc.plant_params()
        changed = {k for k in ("m1", "m2", "b11", "b21") if getattr(p, k) != getattr(base, k)}
        if name.startswith("dist-"):
            assert not changed
            assert sc.disturbance.amplitude == 1.0 and sc.disturbance.omega == 25.0
            want = {"dist-link1": (1,), "dist-link2": (2,), "dist-both": (1, 2)}[name]
            assert sc.disturbance.links == want
        elif name != "nominal":
            keys = {"m1": {"m1"}, "m2": {"m2"}, "m1m2": {"m1", "m2"}, "b11": {"b11"},
                    "b21": {"b21"}, "b11b21": {"b11", "b21"}}[name[:-3]]
            assert changed == keys
            factor = 0.95 if name[-3] == "-" else 1.05
            for k in keys:
                assert getattr(p, k) == pytest.approx(getattr(base, k) * factor)
            assert sc.disturbance.amplitude == 0.0
        assert sc.payload == nom.payload and sc.trajectory == nom.trajectory
    assert Disturbance(1.0, 25.0, (1, 2))(np.pi / 50)[1] == pytest.approx(1.0)


def test_scenario_json_round_trip_and_lookup():
    for sc in SCENARIOS.values():
        back = Scenario.from_json(sc.to_json())
        assert back == sc
        json.loads(sc.to_json())
    assert get_scenario("m1+5%") is SCENARIOS["m1+5%"]
    with pytest.raises(ValueError, match="nominal"):
        get_scenario("nominall")
    with pytest.raises(ValueError, match="sim_dt"):
        Scenario("x", sim_dt=-1e-4)
    with pytest.raises(ValueError, match="whole multiple"):
        Scenario("x", sim_dt=3e-4 * 1.0001)
