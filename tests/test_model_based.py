"""The model-based kinds: computed torque (ctc) and PD with gravity compensation (pd-gravity).

Their law against the plant's own public functions, the exact model as the oracle it is, the
designer's model as a parameter, and bad input.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import short_scenario

from agents import POLICIES
from fohflc_gym.control import KINDS, get_kind
from fohflc_gym.control.kernels import MODEL, sampled_torque
from fohflc_gym.control.model_based import (
    CTC_DEFAULT,
    DEFAULT_MODEL,
    MID_PAYLOAD,
    PDG_DEFAULT,
    CTCParams,
    DesignerModel,
    PDGravityParams,
)
from fohflc_gym.evaluate import evaluate, evaluate_batch
from fohflc_gym.payload import PayloadSchedule
from fohflc_gym.plant import PlantParams, coriolis, friction, gravity, mass_matrix
from fohflc_gym.scenarios import PAPER_PLANT, get_scenario
from fohflc_gym.trajectory import Trajectory

CTC = POLICIES["ctc"]
PDG = POLICIES["pd-gravity"]


def test_registered_everywhere():
    assert list(KINDS)[-2:] == ["ctc", "pd-gravity"]
    assert get_kind("ctc").kernel == get_kind("pd-gravity").kernel == MODEL
    assert get_kind("ctc").layout.dim == 6 and get_kind("pd-gravity").layout.dim == 4
    assert CTC().params == CTC_DEFAULT and PDG().params == PDG_DEFAULT
    with pytest.raises(ValueError, match="paper has no computed-torque"):
        CTC.paper()


def test_default_designer_model_does_not_know_the_payload():
    assert DEFAULT_MODEL.plant == PAPER_PLANT and PAPER_PLANT.gravity == "joint1"
    assert DEFAULT_MODEL.payload.values == (MID_PAYLOAD,)
    assert MID_PAYLOAD == pytest.approx(0.354365)
    assert not DEFAULT_MODEL.oracle and DesignerModel.exact("nominal").oracle


@pytest.mark.parametrize("kind", ["ctc", "pd-gravity"])
def test_law_is_inverse_dynamics_of_the_designers_model(kind):
    """The kernel's torque equals M^ (ddq_ref + v) + c^ + b^ dq + g^ (ctc) or v + g^, computed
    with the plant's public array functions on the designer's (deliberately wrong) model."""
    plant = PlantParams(m1=0.5, m2=0.08, b11=0.2, b21=0.3, gravity="vertical")
    model = DesignerModel(plant, 0.2)
    if kind == "ctc":
        params = CTCParams(Kp1=400.0, Ki1=0.0, Kd1=40.0, Kp2=300.0, Ki2=0.0, Kd2=30.0,
                           model=model)
    else:
        params = PDGravityParams(Kp1=50.0, Kd1=2.0, Kp2=20.0, Kd2=1.0, model=model)
    packed = get_kind(kind).pack(params, control_dt=1e-3, torque_limit=np.inf)
    q, dq = np.array([0.3, -1.1]), np.array([0.7, -0.4])
    q_ref, dq_ref, ddq_ref = np.array([0.31, -1.08]), np.array([0.5, 0.1]), np.array([2.0, -3.0])
    obs = np.concatenate([q_ref - q, dq_ref - dq, q, dq, q_ref, dq_ref, ddq_ref, [0.5]])
    z = np.zeros((2, 2))
    tau = np.array(sampled_torque(MODEL, obs, packed.ctrl, z))
    kp = np.array([params.Kp1, params.Kp2])
    kd = np.array([params.Kd1, params.Kd2])
    v = kp * (q_ref - q) + kd * (dq_ref - dq)
    g = gravity(q, plant, 0.2)
    if kind == "ctc":
        want = (mass_matrix(q, plant, 0.2) @ (ddq_ref + v) + coriolis(q, dq, plant, 0.2)
                + friction(dq, plant) + g)
    else:
        want = v + g
    assert np.all(g != 0)
    np.testing.assert_allclose(tau, want, rtol=1e-12, atol=1e-12)


def test_ctc_with_the_exact_model_tracks_to_integration_error():
    """The oracle cancels the dynamics exactly, payload steps included: what is left is RK4's
    error, which falls with the step (measured COF 2.5e-7 over the 4 s nominal run). It falls
    only to first order (1.015e-7 at 1e-4 s, 2.030e-7 at 2e-4 s): the reference acceleration
    steps at the via-points (from 0 to 6/h^2 at t = 0), inside the first RK4 step."""
    sc = short_scenario(1.5)  # the payload steps at t = 1 s
    oracle = CTC(dataclasses.replace(CTC_DEFAULT, model=DesignerModel.exact(sc)))
    coarse = evaluate(oracle, sc, sim_dt=2e-4)
    fine = evaluate(oracle, sc)
    assert coarse.config["model"] == "exact model (oracle)"
    assert fine.cof < 1e-6 and fine.cof < 0.6 * coarse.cof
    designer = evaluate(CTC(), sc)
    assert designer.cof > 100 * fine.cof  # the payload it does not know costs tracking


def test_pd_gravity_with_the_exact_model_holds_a_pose_exactly():
    """At rest on a constant reference, the exact gravity torque leaves no acceleration: the
    error stays exactly zero. A PD without it (pd-gravity with g = 0) sags."""
    pose = (0.6, -0.4)
    sc = get_scenario("nominal").replace(
        duration=0.3, payload=PayloadSchedule.constant(0.3),
        trajectory=Trajectory((0.0, 1.0), (pose, pose)))
    x0 = [pose[0], pose[1], 0.0, 0.0]
    held = evaluate(PDG(dataclasses.replace(PDG_DEFAULT, model=DesignerModel.exact(sc))), sc,
                    x0=x0)
    assert held.iae.tolist() == [0.0, 0.0]
    no_g = DesignerModel(dataclasses.replace(PAPER_PLANT, g=0.0), 0.3)
    sags = evaluate(PDG(dataclasses.replace(PDG_DEFAULT, model=no_g)), sc, x0=x0)
    assert sags.iae[0] > 1e-4


def test_template_carries_the_model_into_a_batch():
    sc = short_scenario(0.3)
    x = get_kind("ctc").layout.to_vector(CTC_DEFAULT)[None, :]
    a = evaluate_batch("ctc", x, sc)
    b = evaluate_batch("ctc", x, sc, template=CTCParams(1, 1, 1, 1, 1, 1, model="exact"))
    c = evaluate(CTC(), sc)
    assert a.cof[0] == c.cof and b.cof[0] < a.cof[0]
    assert b.config["model"] == "exact model (oracle)"
    assert a.config["model"] == "designer's model"


def test_exact_model_needs_a_scenario():
    with pytest.raises(ValueError, match="oracle of a scenario"):
        CTC(dataclasses.replace(CTC_DEFAULT, model="exact"), control_dt=1e-3)


@pytest.mark.parametrize("bad, match", [
    ({"Kp1": -1.0}, "gain Kp1 must be finite and >= 0"),
    ({"Kd2": float("nan")}, "gain Kd2 must be finite and >= 0"),
    ({"Ki1": "3"}, "Ki1 must be a real number"),
    ({"model": "approximate"}, "model must be a DesignerModel or 'exact'"),
])
def test_bad_ctc_params(bad, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(CTC_DEFAULT, **bad)


@pytest.mark.parametrize("make, match", [
    (lambda: DesignerModel(PlantParams(m2=0.0)), r"PlantParams.m2 must be > 0"),
    (lambda: DesignerModel(PlantParams(I11=-1e-3)), r"PlantParams.I11 must be > 0"),
    (lambda: DesignerModel(PAPER_PLANT, -0.1), r"payload must be finite and >= 0 kg"),
    (lambda: DesignerModel(PAPER_PLANT, PayloadSchedule(tuple(range(9)), (0.1,) * 9)),
     "at most 8 breakpoints"),
    (lambda: DesignerModel({"m1": 1.0}), "plant must be a PlantParams"),
    (lambda: DesignerModel.scaled(m1=0.0), "scale factor m1 must be finite and > 0"),
])
def test_bad_designer_model(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_model_round_trips_through_a_dict():
    m = DesignerModel.scaled(payload=0.2, m1=0.9, b21=1.2)
    assert DesignerModel.from_dict(m.to_dict()) == m
    assert CTCParams(1, 2, 3, 4, 5, 6, model=m).to_dict()["model"]["payload"]["values"] == [0.2]
