"""The typed study configurations give back, key for key and in order, the configuration each
committed study folder recorded (``study.json`` starts with it; the study appends what it
fixes), so a typed config and a recorded one compare equal and serialise alike."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from fohflc.studies.deployment import DeploymentConfig
from fohflc.studies.robustness import RobustnessConfig
from fohflc.studies.tuner_suite import TunerSuiteConfig

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {"deployment": DeploymentConfig, "robustness": RobustnessConfig,
           "tuner-suite": TunerSuiteConfig}


def _committed() -> list[tuple[str, Path, dict]]:
    out = []
    for path in sorted((ROOT / "docs" / "results").rglob("study.json")):
        rec = json.loads(path.read_text())
        if rec.get("study") in CONFIGS:
            out.append((rec["study"], path.relative_to(ROOT), rec["config"]))
    return out


def _typed(cls: type, recorded: dict):
    """``cls`` from the fields of a recorded configuration (lists as tuples)."""
    kw = {}
    for f in dataclasses.fields(cls):
        if f.name not in recorded:
            continue
        v = recorded[f.name]
        if isinstance(v, list):
            v = tuple(v)
        elif isinstance(v, dict):
            v = {k: tuple(x) for k, x in v.items()}
        kw[f.name] = v
    return cls(**kw)


COMMITTED = _committed()


def test_every_study_has_committed_folders():
    assert {s for s, _, _ in COMMITTED} == set(CONFIGS)


@pytest.mark.parametrize(("study", "path", "recorded"), COMMITTED,
                         ids=[str(p.parent) for _, p, _ in COMMITTED])
def test_to_dict_is_the_head_of_the_recorded_config(study, path, recorded):
    d = _typed(CONFIGS[study], recorded).to_dict()
    head = dict(list(recorded.items())[:len(d)])
    assert list(d) == list(head)  # same keys, same order
    assert json.dumps(d) == json.dumps(head)


def test_deployment_optional_fields_only_when_used():
    base = DeploymentConfig(budget=500, profile="industrial", periods=(1e-3,), seeds=(0,),
                            scenarios=("nominal",), duration=None, reps=100)
    assert list(base.to_dict()) == ["budget", "profile", "periods", "seeds", "scenarios",
                                    "duration", "reps"]
    robust = dataclasses.replace(base, objective="scenarios-mean",
                                 design_scenarios=("dist-both",),
                                 learned_models={"ppo-x": ("a.zip", "b.zip")})
    d = robust.to_dict()
    assert list(d)[7:] == ["learned_models", "objective", "design_scenarios"]
    assert d["learned_models"] == {"ppo-x": ["a.zip", "b.zip"]}
    assert d["design_scenarios"] == ["dist-both"]


def test_configs_are_frozen():
    c = RobustnessConfig(budget=500, seeds=(0,), timing="continuous", control_dt=None,
                         kinds=("pid",), sweeps=("payload",), duration=None, reps=100,
                         learned=False, nmpc=False)
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.budget = 1  # type: ignore[misc]
