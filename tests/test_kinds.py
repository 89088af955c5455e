"""A controller kind registered from outside the package (tests/kinds_pd.py) works everywhere."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from kinds_pd import PD_KIND, PDParams

import fohflc_gym  # noqa: F401  (registers the envs)
from fohflc_gym.control import KINDS, get_kind, register, unregister
from fohflc_gym.evaluate import evaluate, evaluate_batch

X_PD = np.array([[120.0, 4.0, 80.0, 2.0], [300.0, 6.0, 150.0, 3.0]])


@pytest.fixture
def pd_kind():
    register(PD_KIND)
    yield PD_KIND
    unregister("pd")


def test_registry_lists_the_kinds_and_names_them_in_errors(pd_kind):
    assert list(KINDS) == ["fohflc", "iohflc", "pid", "ctc", "pd-gravity", "pd"]
    with pytest.raises(ValueError, match=r"controller kind must be one of \['fohflc', "
                                         r"'iohflc', 'pid', 'ctc', 'pd-gravity', 'pd'\], "
                                         r"got 'pdx'"):
        get_kind("pdx")
    with pytest.raises(ValueError, match="already registered"):
        register(PD_KIND.__class__(**{**PD_KIND.__dict__}))


def test_pd_is_pid_with_zero_ki(pd_kind, short):
    X_pid = np.insert(np.insert(X_PD, 1, 0.0, axis=1), 4, 0.0, axis=1)  # Kp1 0 Kd1 Kp2 0 Kd2
    sc = short(0.3)
    for timing, dt in (("continuous", None), ("sampled", 1e-3)):
        pd = evaluate_batch("pd", X_PD, sc, timing=timing, control_dt=dt, return_series=True)
        pid = evaluate_batch("pid", X_pid, sc, timing=timing, control_dt=dt, return_series=True)
        np.testing.assert_array_equal(pd.cof, pid.cof)
        np.testing.assert_array_equal(pd.iae, pid.iae)
        np.testing.assert_array_equal(pd.tau, pid.tau)
        assert np.all(pd.cof < 1.0) and not pd.diverged.any()


def test_pd_policy_in_the_env_equals_sampled_evaluate(pd_kind, short):
    from agents import POLICIES
    from agents.classical import policy_class

    cls = POLICIES["pd"]
    assert cls is policy_class("pd") and cls.__name__ == "PD" and cls.kind == "pd"
    dt = 1e-3
    sc = short(0.3)
    ctrl = cls(PDParams(Kp1=120.0, Kd1=4.0, Kp2=80.0, Kd2=2.0), control_dt=dt)
    with pytest.raises(ValueError, match="^params must be PDParams"):
        cls(get_kind("pid").default_params)
    env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario=sc, control_dt=dt)
    obs, _ = env.reset(seed=0)
    iae = np.zeros(2)
    done = False
    while not done:
        action, _ = ctrl.predict(obs)
        obs, _r, term, trunc, info = env.step(action)
        done = term or trunc
    iae = np.asarray(info["iae"])
    ref = evaluate(ctrl, sc, timing="sampled", control_dt=dt)
    np.testing.assert_allclose(iae, ref.iae, rtol=0, atol=1e-9)


def test_pd_through_gains_and_the_tuning_env(pd_kind, tmp_path, short):
    from agents.gains import policy_from_gains

    f = tmp_path / "pd.json"
    f.write_text(json.dumps({"kind": "pd", "params": dict(zip(PD_KIND.layout.names,
                                                               X_PD[0], strict=True))}))
    pol = policy_from_gains("pd", f, control_dt=1e-3)
    assert pol.params == PDParams(*X_PD[0])
    assert policy_from_gains("pd", "default").params == PD_KIND.default_params
    with pytest.raises(ValueError, match="the paper gives no PD parameters"):
        policy_from_gains("pd", "paper")
    env = gym.make("fohflc_gym/GainTuning-v0", controller="pd", scenario=short(0.2))
    assert env.action_space.shape == (4,)
    env.reset(seed=0)
    _, reward, *_ , info = env.step(np.zeros(4, dtype=np.float32))
    assert np.isfinite(reward) and set(info["params"]) == set(PD_KIND.layout.names)


def test_pd_through_the_cli_tune(pd_kind, tmp_path, capsys):
    from fohflc.cli import main

    out = tmp_path / "tune"
    rc = main(["tune", "--controller", "pd", "--tuner", "random", "--budget", "8",
               "--duration", "0.2", "--out", str(out), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    gains = json.loads((out / "gains.json").read_text())
    assert gains["kind"] == "pd" and set(gains["params"]) == set(PD_KIND.layout.names)


def test_labels_colours_and_baselines_come_from_the_registry(pd_kind):
    import dataclasses

    from fohflc._labels import COLORS, LABELS
    from fohflc.studies import robustness
    from fohflc.studies.toolkit import baselines

    # the shipped labels, exactly as the committed reports print them
    assert {k: LABELS[k] for k in ("fohflc", "iohflc", "pid", "ctc", "pd-gravity")} == {
        "fohflc": "FOHFLC", "iohflc": "IOHFLC", "pid": "PID", "ctc": "CTC",
        "pd-gravity": "PD+gravity"}
    assert LABELS["pd"] == "PD" and list(LABELS)[:6] == list(KINDS)
    assert robustness.LABELS["pd"] == "PD" and "pd" in robustness.LABELS
    assert robustness.LABELS["ctc"] == "CTC (designer's model)"
    assert COLORS["fohflc"] == "tab:blue" and COLORS["pd-gravity"] == "tab:cyan"
    assert COLORS["pd"] not in {COLORS[k] for k in KINDS if k != "pd"}  # a spare of its own
    assert baselines() == ("ctc", "pd-gravity", "nmpc")
    nameless = dataclasses.replace(PD_KIND, name="pd2", label="",
                                   layout=dataclasses.replace(PD_KIND.layout, kind="pd2"),
                                   color="gold", baseline=True)
    register(nameless)
    try:
        assert LABELS["pd2"] == "pd2"  # its name, not a KeyError
        assert COLORS["pd2"] == "gold"
        assert baselines() == ("ctc", "pd-gravity", "pd2", "nmpc")
        assert robustness.LABELS["pd2"] == "pd2 (designer's model)"
    finally:
        unregister("pd2")


def test_study_kinds_default_to_the_documented_list_and_all_takes_every_kind(pd_kind):
    import argparse

    from fohflc.studies import deployment as D
    from fohflc.studies import robustness as R
    from fohflc.studies.toolkit import CONTROLLERS, resolve_kinds

    assert resolve_kinds(list(CONTROLLERS)) == list(CONTROLLERS)
    assert resolve_kinds(["all"]) == list(KINDS) and "pd" in resolve_kinds(["all"])
    assert resolve_kinds(["pd", "fohflc", "pd"]) == ["fohflc", "pd"]  # registration order
    with pytest.raises(ValueError, match=r"--kinds must name some of .*'pd'.* or be 'all', "
                                         r"got \['pdx'\]"):
        resolve_kinds(["pdx"])
    p = argparse.ArgumentParser()
    D.add_arguments(p)
    base = ["--periods", "1e-2", "--scenarios", "nominal", "--seeds", "1"]
    cfg, _ = D.check_args(p.parse_args(base))
    assert "kinds" not in cfg and D.study_kinds(cfg) == CONTROLLERS  # committed folders resume
    cfg, _ = D.check_args(p.parse_args([*base, "--kinds", "all"]))
    assert cfg["kinds"] == list(KINDS) and D.study_kinds(cfg)[-1] == "pd"
    with pytest.raises(ValueError, match="--kinds must take fohflc and a model-based baseline"):
        D.check_args(p.parse_args([*base, "--kinds", "fohflc", "pd"]))
    q = argparse.ArgumentParser()
    R.add_arguments(q)
    assert R.check_args(q.parse_args(["--kinds", "all"]))["kinds"] == list(KINDS)


KINDS_PD = str(Path(__file__).with_name("kinds_pd.py"))


@pytest.mark.parametrize("command", [
    ["tune", "--tuner", "random", "--budget", "8", "--duration", "0.2", "--quiet"],
    ["simulate", "--timing", "sampled", "--control-dt", "1e-3"]])
def test_kind_module_registers_a_file_kind_before_the_parser(command, tmp_path, capsys):
    """``--kind-module FILE`` on a command that takes a kind: ``--controller pd`` is a choice
    (without it, argparse refuses pd), and the run writes pd's parameters."""
    from fohflc.cli import main

    assert "pd" not in KINDS
    with pytest.raises(SystemExit):
        main([command[0], "--controller", "pd", *command[1:], "--out", str(tmp_path / "x")])
    try:
        out = tmp_path / "run"
        rc = main([command[0], "--kind-module", KINDS_PD, "--controller", "pd", *command[1:],
                   "--out", str(out)])
        assert rc == 0, capsys.readouterr().err
        assert "pd" in KINDS and KINDS["pd"].layout.names == PD_KIND.layout.names
        for f in out.glob("*.json"):
            assert '"pd"' in f.read_text()
    finally:
        unregister("pd")


def test_kind_module_refuses_what_it_cannot_register(tmp_path, capsys):
    from fohflc.cli import main
    from fohflc_gym.control import load_module

    empty = tmp_path / "nothing.py"
    empty.write_text("X = 1\n")
    with pytest.raises(ValueError, match="defines no fohflc_gym.control.ControllerKind"):
        load_module(str(empty))
    with pytest.raises(ValueError, match="'NOPE' is missing"):
        load_module(f"{KINDS_PD}:NOPE")
    with pytest.raises(ValueError, match="'PD_GAINS' is a tuple, not a ControllerKind"):
        load_module(f"{KINDS_PD}:PD_GAINS")
    with pytest.raises(ValueError, match="does not exist"):
        load_module(str(tmp_path / "missing.py"))
    clash = tmp_path / "clash.py"
    clash.write_text("import dataclasses\nfrom fohflc_gym.control.pid import PID_KIND\n"
                     "MINE = dataclasses.replace(PID_KIND, summary='another pid')\n")
    before = dict(KINDS)
    with pytest.raises(ValueError, match="controller kind 'pid' is already registered"):
        load_module(str(clash))
    assert KINDS == before  # nothing registered
    assert main(["export", "--kind-module", str(empty), "--controller", "pid",
                 "--control-dt", "1e-3"]) == 2
    assert "--kind-module" in capsys.readouterr().err
    try:  # NAME: that kind only; loading it again is a no-op
        assert load_module(f"{KINDS_PD}:PD_KIND") == ["pd"]
        assert load_module(f"{KINDS_PD}:PD_KIND") == ["pd"]
    finally:
        unregister("pd")
