"""An export folder is verified before `agents.exported.CPolicy` runs it, and ``fohflc export``
leaves nothing behind that blocks its own retry.

`CPolicy` used to trust ``export.json``: an edited control period ran the 1 ms code at 10 ms, an
edited precision read double torques as floats, an edited torque limit was reported but not
applied, and an edited ``.c`` was rebuilt and run although the manifest holds its SHA-256. Each
edit is refused here with one line naming the file and what overrides it (``rebuild=True``);
an untouched folder still runs bit for bit like the engine.
"""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import fohflc_gym  # noqa: F401  (registers the envs)
from agents.exported import (
    MANIFEST,
    CPolicy,
    FloatPrecisionWarning,
    export_controller,
    read_manifest,
    verify_export,
)
from agents.gains import policy_from_gains
from fohflc_gym.export import CompileError, find_compiler
from fohflc_gym.scenarios import get_scenario

ROOT = Path(__file__).resolve().parents[1]
CC = find_compiler()
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler found ($CC, cc, gcc or clang)")
DT = 1e-3


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A PID export at 1 ms with its library built (copied per test before it is edited)."""
    out = tmp_path_factory.mktemp("verify") / "pid"
    export_controller("pid", "default", control_dt=DT, out=out, build=CC is not None)
    return out


@pytest.fixture
def folder(built, tmp_path):
    dst = tmp_path / "pid"
    shutil.copytree(built, dst)
    return dst


def _edit_manifest(folder: Path, **changes) -> None:
    path = folder / MANIFEST
    m = json.loads(path.read_text())
    m.update(changes)
    path.write_text(json.dumps(m, indent=2) + "\n")


def _one_line(exc: pytest.ExceptionInfo) -> str:
    msg = str(exc.value)
    assert "\n" not in msg, msg
    return msg


def _rollout(policy, duration=0.2):
    env = gym.make("fohflc_gym/TwoLinkArm-v0",
                   scenario=get_scenario("nominal").replace(duration=duration), control_dt=DT)
    obs, _ = env.reset(seed=0)
    policy.reset()
    acts, done = [], False
    while not done:
        a, _ = policy.predict(obs)
        acts.append(np.array(a, dtype=np.float64))
        obs, _r, term, trunc, _info = env.step(a)
        done = term or trunc
    env.close()
    return np.array(acts)


# ---------------------------------------------------------------------------------------------
# Edits are refused


@pytest.mark.parametrize(("field", "value"), [("control_dt", 0.01), ("precision", "float"),
                                              ("torque_limit", 5.0)])
def test_an_edited_run_field_of_the_manifest_is_refused(folder, field, value):
    _edit_manifest(folder, **{field: value})
    with pytest.raises(ValueError) as exc:
        CPolicy(folder)
    msg = _one_line(exc)
    assert MANIFEST in msg and field in msg and "fohflc_pid.h" in msg
    assert "--overwrite" in msg
    # rebuilding does not make the manifest's claim true: still refused
    with pytest.raises(ValueError, match=field):
        CPolicy(folder, rebuild=True)


@pytest.mark.parametrize(("field", "value"), [("control_dt", 0.01), ("precision", "float"),
                                              ("torque_limit", 5.0)])
def test_an_old_manifest_without_digests_is_still_cross_checked(folder, field, value):
    m = json.loads((folder / MANIFEST).read_text())
    for key in ("files_sha256", "manifest_sha256"):
        m.pop(key, None)
    (folder / MANIFEST).write_text(json.dumps(m, indent=2) + "\n")
    verify_export(folder)  # an untouched old manifest is still read
    _edit_manifest(folder, **{field: value})
    with pytest.raises(ValueError, match=field):
        verify_export(folder)


def test_an_edited_record_in_the_manifest_is_refused(folder):
    m = json.loads((folder / MANIFEST).read_text())
    m["gains"]["source"] = "somebody else's gains"
    (folder / MANIFEST).write_text(json.dumps(m, indent=2) + "\n")
    with pytest.raises(ValueError) as exc:
        verify_export(folder)
    msg = _one_line(exc)
    assert MANIFEST in msg and "SHA-256" in msg and "rebuild=True" in msg
    verify_export(folder, rebuild=True)  # asked for: the folder as it is


@needs_cc
@pytest.mark.parametrize("which", ["fohflc_pid.c", "fohflc_pid.h"])
def test_an_edited_source_is_refused_unless_rebuild_is_asked_for(folder, which):
    path = folder / which
    text = path.read_text()
    if which.endswith(".c"):
        edited = text.replace("static const real Kp1 = ", "static const real Kp1 = 2.0 * ", 1)
    else:
        edited = text.replace("Back to rest", "Back to rest (edited)", 1)
    assert edited != text
    path.write_text(edited)
    libs = sorted(folder.glob("libfohflc_pid-*.so"))
    with pytest.raises(ValueError) as exc:
        CPolicy(folder)
    msg = _one_line(exc)
    assert which in msg and "SHA-256" in msg and "rebuild=True" in msg
    assert sorted(folder.glob("libfohflc_pid-*.so")) == libs  # nothing was built
    c = CPolicy(folder, rebuild=True)  # asked for: built from the edited source and run
    ref = policy_from_gains("pid", "default", control_dt=DT)
    if which.endswith(".c"):
        assert not np.array_equal(_rollout(c), _rollout(ref))
    else:
        assert np.array_equal(_rollout(c), _rollout(ref))


def test_a_manifest_without_source_digest_is_refused(folder):
    m = json.loads((folder / MANIFEST).read_text())
    for key in ("files_sha256", "source_sha256"):
        m.pop(key, None)
    (folder / MANIFEST).write_text(json.dumps(m, indent=2) + "\n")
    with pytest.raises(ValueError, match="no SHA-256"):
        verify_export(folder)


@needs_cc
def test_an_untouched_export_loads_and_equals_the_engine(folder):
    c = CPolicy(folder)
    assert (c.control_dt, c.precision, c.torque_limit) == (DT, "double", 20.0)
    ref = policy_from_gains("pid", "default", control_dt=DT)
    assert np.array_equal(_rollout(c), _rollout(ref))


# ---------------------------------------------------------------------------------------------
# A failed --compile leaves nothing that blocks the retry


def test_a_failed_compile_leaves_nothing_behind_and_the_retry_works(tmp_path, monkeypatch,
                                                                     capsys):
    from fohflc.cli import main

    out = tmp_path / "runs" / "pid"
    args = ["export", "--controller", "pid", "--control-dt", "1e-3", "--out", str(out),
            "--compile"]
    monkeypatch.setenv("CC", "false")  # a "compiler" that always fails
    assert main(args) == 2
    assert "failed" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())
    assert not [p for p in tmp_path.rglob("*") if p.name.startswith(".")]  # no temp folders
    if CC is None:
        return
    monkeypatch.setenv("CC", CC)
    assert main(args) == 0, capsys.readouterr().err
    assert list(out.glob("libfohflc_pid-*.so")) and (out / "fohflc_pid.c").is_file()


def test_a_failed_compile_with_overwrite_keeps_the_previous_export(tmp_path, monkeypatch):
    out = tmp_path / "x"
    export_controller("pd-gravity", "default", control_dt=DT, out=out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    monkeypatch.setenv("CC", "false")
    with pytest.raises(CompileError):
        export_controller("pid", "default", control_dt=DT, out=out, overwrite=True, build=True)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["x"]


# ---------------------------------------------------------------------------------------------
# Float where it is known to fail


def test_float_at_a_period_where_it_is_known_to_fail_warns_with_the_evidence(tmp_path, capsys):
    from fohflc.cli import main

    with pytest.warns(FloatPrecisionWarning) as rec:
        export_controller("fohflc", "paper", control_dt=1e-4, out=tmp_path / "a",
                          precision="float")
    msg = str(rec[0].message)
    assert "\n" not in msg and "0.0001 s" in msg and "float_vs_double.json" in msg
    assert "60.6" in msg  # the measured COF in float
    # a period not measured, where rounding to float puts operator poles on |z| = 1
    with pytest.warns(FloatPrecisionWarning, match=r"0\.0002 s.*\|z\| = 1"):
        export_controller("fohflc", "paper", control_dt=2e-4, out=tmp_path / "b",
                          precision="float")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        export_controller("fohflc", "paper", control_dt=1e-4, out=tmp_path / "c")  # double
        export_controller("pid", "default", control_dt=1e-4, out=tmp_path / "d",
                          precision="float")
        export_controller("fohflc", "paper", control_dt=1e-2, out=tmp_path / "e",
                          precision="float")
    assert main(["export", "--controller", "fohflc", "--control-dt", "1e-4", "--precision",
                 "float", "--out", str(tmp_path / "f")]) == 0
    err = [ln for ln in capsys.readouterr().err.splitlines() if "warning" in ln]
    assert len(err) == 1 and "0.0001 s" in err[0] and "float_vs_double.json" in err[0]


def test_the_float_evidence_table_is_the_committed_measurement():
    from fohflc_gym.export.precision import FLOAT_EVIDENCE, FLOAT_EVIDENCE_FILE

    data = json.loads((ROOT / FLOAT_EVIDENCE_FILE).read_text())
    flagged = {(r["kind"], r["fo_discretisation"], r["period"]):
               (r["gains"], r["double"]["cof"], r["float"]["cof"])
               for r in data["runs"] if r["flagged"]}
    assert flagged
    assert {(e.kind, e.fo_discretization, e.period): (e.gains, e.cof_double, e.cof_float)
            for e in FLOAT_EVIDENCE} == flagged


# ---------------------------------------------------------------------------------------------
# Errors advise flags the command has


def test_missing_tuned_gains_advise_the_export_commands_own_flags(tmp_path, capsys):
    from fohflc.cli import main

    rc = main(["export", "--controller", "pid", "--gains", "tuned", "--control-dt", "5e-3",
               "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert rc == 2 and "5e-3" not in err and "0.005 s" in err
    assert "--gains-file" not in err and "agents.rl.tuning" not in err
    assert "--gains " in err and "fohflc tune" in err
    assert not (tmp_path / "x").exists()


def test_read_manifest_still_reads_the_manifest(built):
    m = read_manifest(built)
    assert m["control_dt"] == DT and m["precision"] == "double"
