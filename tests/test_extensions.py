"""A user's own kinds and tuners: from an installed package's entry points (loaded lazily, a
broken one a warning), recorded in every result's provenance, and a resume with other code
refused; ``export --gains tuned`` and ``train-rl --residual`` say which gains file they use."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import fohflc_gym.control as control
from fohflc_gym.control import KINDS, KindPluginWarning, origin, unregister

TESTS = Path(__file__).parent
KINDS_PD = str(TESTS / "kinds_pd.py")
PLUGIN = '''\
import dataclasses

from kinds_pd import PD_GAINS, PD_KIND, PDParams

from fohflc_gym.control import Layout

PD_EP_KIND = dataclasses.replace(PD_KIND, name="pd-ep", label="PD (plugin)",
                                 layout=Layout.of("pd-ep", PD_GAINS, PDParams))
'''


def fake_distribution(root: Path, entry_points: dict[str, str], name: str = "fohflc-fake-kinds",
                      version: str = "0.3") -> Path:
    """An installed distribution on ``root`` (a folder for sys.path) declaring ``entry_points``
    in the group ``fohflc_gym.kinds``: what ``pip install`` of a package with
    ``[project.entry-points."fohflc_gym.kinds"]`` leaves behind."""
    info = root / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text(
        "[fohflc_gym.kinds]\n" + "".join(f"{k} = {v}\n" for k, v in entry_points.items()))
    return root


@pytest.fixture
def plugins(tmp_path, monkeypatch):
    """A fresh look at the entry points (as in a new process) with ``tmp_path/site`` on
    sys.path; the kinds it registers are removed afterwards."""
    site = tmp_path / "site"
    site.mkdir()
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.syspath_prepend(str(TESTS))
    monkeypatch.setattr(control, "_plugins_pending", True)
    before = set(dict.keys(KINDS))
    yield site
    for name in set(dict.keys(KINDS)) - before:
        unregister(name)
        control._from_entry_point.pop(name, None)
    sys.modules.pop("fohflc_fake_kinds", None)


def test_an_installed_package_registers_its_kinds_when_the_registry_is_first_read(plugins):
    (plugins / "fohflc_fake_kinds.py").write_text(PLUGIN)
    fake_distribution(plugins, {"pd-ep": "fohflc_fake_kinds:PD_EP_KIND"})
    assert "fohflc_fake_kinds" not in sys.modules  # installing imports nothing
    assert list(KINDS)[-1] == "pd-ep"  # the first listing loads it
    assert "fohflc_fake_kinds" in sys.modules
    assert KINDS["pd-ep"].label == "PD (plugin)"
    o = origin("pd-ep")
    assert o["source"] == "entry-point" and o["package"] == "fohflc-fake-kinds" \
        and o["version"] == "0.3" and "fohflc_fake_kinds:PD_EP_KIND" in o["entry_point"]
    from fohflc_gym.provenance import provenance

    assert provenance()["extensions"]["kinds"] == [o]
    assert control.code_identity("pd-ep") == {"source": "entry-point",
                                              "package": "fohflc-fake-kinds", "version": "0.3"}


def test_an_entry_point_module_registers_every_kind_it_defines(plugins):
    (plugins / "fohflc_fake_kinds.py").write_text(PLUGIN)
    fake_distribution(plugins, {"mine": "fohflc_fake_kinds"})
    assert "pd-ep" in KINDS and origin("pd-ep")["source"] == "entry-point"
    assert origin("pd-ep")["entry_point"] == "mine = fohflc_fake_kinds"


def test_a_broken_entry_point_is_one_warning_and_the_rest_loads(plugins):
    (plugins / "fohflc_fake_kinds.py").write_text(PLUGIN)
    fake_distribution(plugins, {"broken": "fohflc_no_such_module:KIND",
                                "notakind": "fohflc_fake_kinds:PD_GAINS",
                                "nokinds": "dataclasses",
                                "pid": "fohflc_fake_kinds:PD_EP_KIND"}, name="broken-kinds")
    with pytest.warns(KindPluginWarning) as caught:
        names = list(KINDS)
    messages = [str(w.message) for w in caught]
    assert any("broken = 'fohflc_no_such_module:KIND'" in m and "failed to load" in m
               and "ModuleNotFoundError" in m for m in messages), messages
    assert any("notakind" in m and "loads a tuple, not a ControllerKind" in m
               for m in messages), messages
    assert any("nokinds" in m and "defines no ControllerKind" in m for m in messages), messages
    assert "pd-ep" in names  # under the entry point "pid", but its kind's own name
    assert names[:5] == ["fohflc", "iohflc", "pid", "ctc", "pd-gravity"]
    assert KINDS["pid"].label == "PID"


def test_a_broken_entry_point_does_not_break_fohflc_help(tmp_path):
    """In a new process: ``fohflc --help`` exits 0 and the broken entry point is one line."""
    site = fake_distribution(tmp_path, {"broken": "fohflc_no_such_module:KIND"})
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(site), str(TESTS.parent), os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([sys.executable, "-m", "fohflc", "export", "--help"], env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "--controller" in r.stdout
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "broken = 'fohflc_no_such_module:KIND'" in lines[0], r.stderr


# -- provenance and resume ----------------------------------------------------------------------

def test_kind_and_tuner_modules_are_in_the_provenance_of_what_a_command_writes(tmp_path,
                                                                              capsys):
    import hashlib

    import tuners
    from fohflc.cli import main

    tuner = tmp_path / "my_tuner.py"
    tuner.write_text("from tuners.random_search import RandomSearch\n\n"
                     "class MyRandom(RandomSearch):\n    name = 'my-random'\n")
    try:
        rc = main(["tune", "--kind-module", KINDS_PD, "--controller", "pd", "--tuner-module",
                   str(tuner), "--tuner", "my-random", "--budget", "8", "--duration", "0.2",
                   "--quiet", "--out", str(tmp_path / "t")])
        assert rc == 0, capsys.readouterr().err
        rec = [json.loads(f.read_text()) for f in (tmp_path / "t").glob("*.json")
               if "provenance" in json.loads(f.read_text())]
        assert rec, "no result with provenance"
        ext = rec[0]["provenance"]["extensions"]
        (kind,) = ext["kinds"]
        assert kind["name"] == "pd" and kind["source"] == "module" \
            and kind["sha256"] == hashlib.sha256(Path(KINDS_PD).read_bytes()).hexdigest() \
            and kind["module"].endswith("kinds_pd.py")
        (tun,) = [t for t in ext["tuners"] if t["name"] == "my-random"]
        assert tun["sha256"] == hashlib.sha256(tuner.read_bytes()).hexdigest()
        # export and simulate too
        assert main(["export", "--kind-module", KINDS_PD, "--controller", "pd", "--control-dt",
                     "1e-3", "--out", str(tmp_path / "c")]) == 0
        m = json.loads((tmp_path / "c" / "export.json").read_text())
        assert m["provenance"]["extensions"]["kinds"][0]["sha256"] == kind["sha256"]
    finally:
        unregister("pd")
        tuners.registry._registered.pop("my-random", None)
        tuners.registry._loaded_from.pop("my-random", None)
        tuners.registry.load_specs.pop("my-random", None)


def test_a_resume_with_another_kind_module_is_refused(tmp_path, capsys):
    from fohflc.cli import main

    a = tmp_path / "a" / "kinds_pd.py"
    b = tmp_path / "b" / "kinds_pd.py"
    for f, extra in ((a, ""), (b, "# a changed law\n")):
        f.parent.mkdir()
        f.write_text(Path(KINDS_PD).read_text() + extra)
    run = ["tune", "--controller", "pd", "--tuner", "random", "--budget", "8", "--duration",
           "0.2", "--quiet", "--out", str(tmp_path / "t")]
    try:
        assert main([*run, "--kind-module", str(a)]) == 0, capsys.readouterr().err
        unregister("pd")
        capsys.readouterr()
        assert main([*run, "--kind-module", str(b), "--resume"]) == 2
        err = capsys.readouterr().err
        assert "another problem (objective)" in err and "kind_code" in err, err
        unregister("pd")
        assert main([*run, "--kind-module", str(a), "--resume"]) == 0, \
            capsys.readouterr().err
    finally:
        unregister("pd")


def test_a_resume_with_another_tuner_module_is_refused(tmp_path, capsys):
    import tuners
    from fohflc.cli import main

    a, b = tmp_path / "a" / "my_tuner.py", tmp_path / "b" / "my_tuner.py"
    for f, extra in ((a, ""), (b, "# changed\n")):
        f.parent.mkdir()
        f.write_text("from tuners.random_search import RandomSearch\n\n"
                     "class MyRandom(RandomSearch):\n    name = 'my-random2'\n" + extra)
    run = ["tune", "--controller", "pid", "--tuner", "my-random2", "--budget", "8",
           "--duration", "0.2", "--quiet", "--out", str(tmp_path / "t")]
    try:
        assert main([*run, "--tuner-module", str(a)]) == 0, capsys.readouterr().err
        capsys.readouterr()
        assert main([*run, "--tuner-module", str(b), "--resume"]) == 2
        err = capsys.readouterr().err
        assert "the tuner's code" in err and "--tuner-module" in err, err
    finally:
        tuners.registry._registered.pop("my-random2", None)
        tuners.registry._loaded_from.pop("my-random2", None)
        tuners.registry.load_specs.pop("my-random2", None)


def test_a_study_resume_refuses_a_record_made_with_other_kind_code(tmp_path):
    from fohflc.studies.toolkit import StudyFolder
    from fohflc_gym.control import load_module

    out = tmp_path / "s"
    out.mkdir()
    recorded = {"name": "pd", "source": "module", "module": "kinds_pd.py", "file": "kinds_pd.py",
                "sha256": "0" * 64}
    (out / "study.json").write_text(json.dumps({
        "study": "deployment", "config": {"a": 1},
        "provenance": {"extensions": {"kinds": [recorded]}}}))
    folder = StudyFolder(out, "deployment", ("study.json",), resume=True, config={"a": 1})
    with pytest.raises(ValueError, match=r"made with kind 'pd' from kinds_pd\.py .*this run "
                                         r"does not have it; pass the same --kind-module"):
        folder.check()
    try:
        load_module(KINDS_PD)
        with pytest.raises(ValueError, match="this run has it from .*kinds_pd.py"):
            folder.check()
        recorded["sha256"] = origin("pd")["sha256"]
        (out / "study.json").write_text(json.dumps({
            "study": "deployment", "config": {"a": 1},
            "provenance": {"extensions": {"kinds": [recorded]}}}))
        folder.check()  # the same code, wherever the file sits
    finally:
        unregister("pd")


# -- gains files the commands name ------------------------------------------------------------

def test_export_gains_tuned_names_the_file_and_refuses_listing_what_exists(tmp_path, capsys):
    from fohflc.cli import main

    assert main(["export", "--controller", "ctc", "--gains", "tuned", "--control-dt", "0.01",
                 "--profile", "industrial", "--out", str(tmp_path / "a")]) == 0
    io = capsys.readouterr()
    assert "--gains tuned: " in io.out and "ctc-industrial-0.01.json" in io.out, io
    m = json.loads((tmp_path / "a" / "export.json").read_text())
    assert m["gains"]["source"].endswith("ctc-industrial-0.01.json")
    assert main(["export", "--controller", "ctc", "--gains", "tuned", "--control-dt", "0.01",
                 "--out", str(tmp_path / "b")]) == 0
    assert "ctc_tuned_dt0.01.json" in capsys.readouterr().out
    assert main(["export", "--controller", "pid", "--gains", "tuned", "--control-dt", "0.01",
                 "--profile", "hobby", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert "no pid gains tuned at control_dt = 0.01 s under the hobby profile" in err \
        and "pid_tuned_dt0.01.json" in err and "--profile hobby" in err, err
    assert not (tmp_path / "c").exists()
    assert main(["export", "--controller", "pid", "--profile", "hobby", "--control-dt", "0.01",
                 "--out", str(tmp_path / "d")]) == 2
    assert "--profile picks the file of --gains tuned" in capsys.readouterr().err


def test_train_rl_residual_names_the_default_base_gains_file(tmp_path, capsys, monkeypatch):
    pytest.importorskip("stable_baselines3")
    import agents.rl.train as train
    from fohflc.cli import main

    def stop(*a, **k):
        raise ValueError("stopped before training")

    monkeypatch.setattr(train, "train", stop)
    assert main(["train-rl", "--algo", "sac", "--residual", "pid", "--timesteps", "10",
                 "--out", str(tmp_path / "r")]) == 2
    out = capsys.readouterr().out
    assert "--residual pid: base gains 'tuned' (the default" in out \
        and "pid_tuned_dt0.01.json" in out and out.count("\n") == 1, out
    assert main(["train-rl", "--algo", "sac", "--residual", "pid", "--residual-gains", "paper",
                 "--timesteps", "10", "--out", str(tmp_path / "r")]) == 2
    assert "base gains" not in capsys.readouterr().out


def test_a_study_of_a_file_kind_needs_that_file_to_resume_or_be_scored(tmp_path, capsys):
    """The deployment study with a --kind-module kind: a cell of other code is not reused on
    --resume (an edit that changes no number included), and the scorecard and the
    re-summary of the folder ask for the module instead of failing on an unknown kind."""
    from fohflc.cli import main

    a, b = tmp_path / "a" / "my_pd.py", tmp_path / "b" / "my_pd.py"
    for f, extra in ((a, ""), (b, "# a comment: the same law, other code\n")):
        f.parent.mkdir()
        f.write_text(Path(KINDS_PD).read_text() + extra)
    out = tmp_path / "dep"
    study = ["study", "deployment", "--kinds", "fohflc", "ctc", "pd", "--budget", "25",
             "--seeds", "1", "--periods", "0.01", "--scenarios", "nominal", "--duration", "0.2",
             "--reps", "100", "--no-rl", "--no-nmpc", "--profile", "industrial", "--quiet",
             "--out", str(out)]
    try:
        assert main([*study, "--kind-module", str(a)]) == 0, capsys.readouterr().err
        rec = json.loads((out / "cells" / "pd-0.01-seed0.json").read_text())
        assert rec["config"]["kind_code"]["sha256"] == origin("pd")["sha256"]
        assert "kind_code" not in json.loads(
            (out / "cells" / "ctc-0.01-seed0.json").read_text())["config"]
        unregister("pd")
        capsys.readouterr()
        assert main(["study", "score", "--study", str(out), "--add", "mine=" + str(
            out / "cells" / "ctc-0.01-seed0.json"), "--out", str(tmp_path / "s")]) == 2
        err = capsys.readouterr().err
        assert "was made with kind 'pd' from" in err and "pass the same --kind-module" in err
        from fohflc.studies.resummarise import main as resummarise

        assert resummarise([str(out), "--check"]) == 2  # was a bare KeyError
        assert "pass the same --kind-module" in capsys.readouterr().out
        assert resummarise([str(out), "--check", "--kind-module", str(a)]) == 0
        assert "report.md: same" in capsys.readouterr().out
        unregister("pd")
        (out / "study.json").unlink()  # a run that stopped before its report
        assert main([*study, "--kind-module", str(b), "--resume"]) == 2
        err = capsys.readouterr().err
        assert "pd-continuous-seed0.json is from another configuration" in err \
            and "kind_code" in err, err
    finally:
        unregister("pd")


def test_a_broken_tuner_entry_point_is_listed_not_loaded_and_named_when_used(tmp_path,
                                                                             monkeypatch,
                                                                             capsys):
    """The tuners' group (``fohflc_gym.tuners``) is as lazy: listing imports nothing, so
    ``--help`` works; using the broken one is a one-line refusal naming its entry point."""
    import tuners
    from fohflc.cli import main

    info = tmp_path / "broken_tuners-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-tuners\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[fohflc_gym.tuners]\nbroken-es = fohflc_no_such_tuner_module:ES\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "broken-es" in tuners.available()
    with pytest.raises(SystemExit) as exit_:
        main(["tune", "--help"])
    assert exit_.value.code == 0 and "broken-es" in capsys.readouterr().out
    with pytest.raises(ValueError, match=r"tuner 'broken-es': entry point "
                                         r"'fohflc_no_such_tuner_module:ES' .* failed to load"):
        tuners.get("broken-es")
    assert main(["tune", "--tuner", "broken-es", "--controller", "pid", "--budget", "8",
                 "--out", str(tmp_path / "t")]) == 2
    assert "failed to load" in capsys.readouterr().err


def test_a_tuner_suite_run_of_other_tuner_code_is_not_reused(tmp_path, capsys):
    import tuners
    from fohflc.cli import main

    a, b = tmp_path / "a" / "my_tuner.py", tmp_path / "b" / "my_tuner.py"
    for f, extra in ((a, ""), (b, "# changed\n")):
        f.parent.mkdir()
        f.write_text("from tuners.random_search import RandomSearch\n\n"
                     "class MyRandom(RandomSearch):\n    name = 'my-random3'\n" + extra)
    out = tmp_path / "suite"
    suite = ["study", "tuner-suite", "--tuners", "random", "my-random3", "--problems",
             "pid-nominal", "--budget", "30", "--seeds", "2", "--duration", "0.2", "--report",
             "legacy", "--quiet", "--out", str(out)]
    try:
        assert main([*suite, "--tuner-module", str(a)]) == 0, capsys.readouterr().err
        rec = json.loads((out / "runs" / "pid-nominal" / "my-random3-seed0.json").read_text())
        assert rec["config"]["tuner_code"]["source"] == "module"
        (out / "study.json").unlink()  # a run that stopped before its report
        capsys.readouterr()
        assert main([*suite, "--tuner-module", str(b), "--resume"]) == 2
        err = capsys.readouterr().err
        assert "my-random3-seed0.json is from another configuration" in err \
            and "tuner_code" in err, err
    finally:
        tuners.registry._registered.pop("my-random3", None)
        tuners.registry._loaded_from.pop("my-random3", None)
        tuners.registry.load_specs.pop("my-random3", None)
