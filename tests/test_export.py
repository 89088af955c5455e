"""``fohflc export``: the exported C computes the sampled engine's torques.

Equality is tested where it is claimed: double precision, the generated module compiled by the
system C compiler with ``-std=c99 -O2 -ffp-contract=off``, every exportable controller kind of
the registry (FOHFLC with both operator discretisations, IOHFLC, PID, CTC, PD with gravity
compensation, and the sliding-mode example of a new law, examples/kinds_sliding.py), ideal
sampling and every deployment condition the controller sees (encoder quantisation, sensor
noise, a measurement delay; a slew limit acts after it): whole episodes in ``TwoLinkArm-v0``
with the project's numba policy and with :class:`agents.exported.CPolicy`, every torque equal
(``np.array_equal``), and the C step on the same observations as the numba kernel.
"""

from __future__ import annotations

import json
import math
import re
import shlex
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import fohflc_gym  # noqa: F401  (registers the envs)
from agents import POLICIES
from agents.exported import (
    CPolicy,
    GainsPeriodWarning,
    export_controller,
    export_policy,
    read_manifest,
)
from agents.gains import policy_from_gains
from fohflc_gym.control import KINDS, load_module, unregister
from fohflc_gym.control.kernels import sampled_torque
from fohflc_gym.control.model_based import CTCParams, DesignerModel
from fohflc_gym.control.options import FO_DISCRETIZATIONS, OperatorOptions
from fohflc_gym.export import (
    STRICT_CFLAGS,
    CompileError,
    compile_object,
    find_compiler,
    generate,
    object_sizes,
)
from fohflc_gym.export.codegen import exportable
from fohflc_gym.scenarios import get_scenario

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "agents" / "models"
CC = find_compiler()
needs_cc = pytest.mark.skipif(
    CC is None, reason="no C compiler found ($CC, cc, gcc or clang on the PATH): the export "
                       "tests compile the generated C; install gcc (CI does)")

DT = 1e-3
DURATION = 0.3
#: The worked example of a new law (docs/new-law.md), a user's kind module: registered while
#: this module's tests run (`_example_kinds`), so the registry's exportable kinds include it.
EXAMPLE_KINDS = str(ROOT / "examples" / "kinds_sliding.py")
_EXAMPLE_NAMES = load_module(EXAMPLE_KINDS)
#: Every exportable kind of the registry (its kernel has a C generator).
EXPORTABLE = [k for k, v in KINDS.items() if exportable(v)]
#: (kind, fo_discretisation): every exportable kind, those with fractional orders to tune
#: (FOHFLC's, linear in its layout) with both operator discretisations.
CASES = [(k, d) for k in EXPORTABLE
         for d in (FO_DISCRETIZATIONS if KINDS[k].takes_options
                   and not KINDS[k].layout.log_scale.all() else (None,))]
CASE_IDS = [k if d is None else f"{k}-{d}" for k, d in CASES]
for _name in _EXAMPLE_NAMES:  # out of the registry again until this module's tests run
    unregister(_name)


@pytest.fixture(scope="module", autouse=True)
def _example_kinds():
    """The example kinds registered for this module's tests only (other modules iterate the
    registry too)."""
    load_module(EXAMPLE_KINDS)
    yield
    for name in _EXAMPLE_NAMES:
        unregister(name)
#: The deployment conditions the controller sees (fohflc.studies.deployment's profiles, the
#: hobby one with a two-period delay), and ideal sampling.
CONDITIONS = {
    "ideal": {},
    "industrial": {"encoder_resolution": 2 * math.pi / 2 ** 16, "sensor_noise": (5e-5, 5e-3),
                   "delay": DT, "torque_rate_limit": 1e4},
    "hobby": {"encoder_resolution": 2 * math.pi / 2 ** 12, "sensor_noise": (5e-4, 5e-2),
              "delay": 2 * DT, "torque_rate_limit": 2e3},
}


def _gains(kind: str) -> str:
    return "paper" if KINDS[kind].paper_params is not None else "default"


def _options(disc):
    return None if disc is None else OperatorOptions(fo_discretization=disc)


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    """(kind, disc, precision) -> an export folder at DT, built once per module."""
    made: dict = {}
    root = tmp_path_factory.mktemp("exports")

    def get(kind, disc, precision="double"):
        key = (kind, disc, precision)
        if key not in made:
            out = root / f"{kind}-{disc}-{precision}"
            export_controller(kind, _gains(kind), control_dt=DT, out=out, precision=precision,
                              fo_discretization=disc, build=True)
            made[key] = out
        return made[key]

    return get


def _rollout(policy, seed=0, duration=DURATION, control_dt=DT, **conditions):
    """Observations the policy saw and the torques it commanded, one episode."""
    env = gym.make("fohflc_gym/TwoLinkArm-v0",
                   scenario=get_scenario("nominal").replace(duration=duration),
                   control_dt=control_dt, **conditions)
    obs, _ = env.reset(seed=seed)
    policy.reset()
    seen, acts, done = [], [], False
    while not done:
        a, _ = policy.predict(obs)
        seen.append(obs.copy())
        acts.append(np.array(a, dtype=np.float64))
        obs, _r, term, trunc, info = env.step(a)
        done = term or trunc
    env.close()
    return np.array(seen), np.array(acts), info


# ---------------------------------------------------------------------------------------------
# The same torques


@needs_cc
@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize(("kind", "disc"), CASES, ids=CASE_IDS)
def test_c_torques_equal_the_engine_bit_for_bit_over_episodes(exports, kind, disc, condition):
    ref = policy_from_gains(kind, _gains(kind), control_dt=DT, options=_options(disc))
    c = CPolicy(exports(kind, disc))
    kw = CONDITIONS[condition]
    obs_ref, tau_ref, info_ref = _rollout(ref, **kw)
    obs_c, tau_c, info_c = _rollout(c, **kw)
    assert tau_ref.shape == (round(DURATION / DT), 2)
    assert np.array_equal(tau_c, tau_ref), np.max(np.abs(tau_c - tau_ref))
    assert np.array_equal(obs_c, obs_ref)
    assert info_c["cof"] == info_ref["cof"]
    # and step by step on the engine's own observation sequence, from a fresh policy
    fresh = CPolicy(exports(kind, disc))
    again = np.array([fresh.predict(o)[0] for o in obs_ref])
    assert np.array_equal(again, tau_ref)


@needs_cc
@pytest.mark.parametrize(("kind", "disc"), CASES, ids=CASE_IDS)
def test_c_step_equals_the_kernel_on_wild_observations(exports, kind, disc):
    """Random measured states far from the reference (saturated fuzzy inputs, large angles
    for cos/sin, huge rates), a sequence of them through the operators: C == numba kernel."""
    ref = policy_from_gains(kind, _gains(kind), control_dt=DT, options=_options(disc))
    c = CPolicy(exports(kind, disc))
    rng = np.random.default_rng(7)
    n = 400
    scale = np.array([1e-3, 1e-1, 1.0, 30.0, 1e3])[rng.integers(0, 5, size=(n, 1))]
    q = rng.normal(size=(n, 2)) * scale
    dq = rng.normal(size=(n, 2)) * scale * 10
    q_ref = rng.normal(size=(n, 2))
    dq_ref = rng.normal(size=(n, 2))
    dd_ref = rng.normal(size=(n, 2)) * 50
    obs = np.zeros((n, 15))
    obs[:, 0:2] = q_ref - q
    obs[:, 2:4] = dq_ref - dq
    obs[:, 4:6], obs[:, 6:8], obs[:, 8:10], obs[:, 10:12], obs[:, 12:14] = (q, dq, q_ref,
                                                                            dq_ref, dd_ref)
    obs[:, 14] = np.arange(n) * DT
    pk = ref._packed
    z = np.zeros((max(pk.n_sos, 1), 2))
    expect = np.array([sampled_torque(pk.kind, row, pk.ctrl, z) for row in obs])
    got = np.array([c.predict(row)[0] for row in obs])
    assert np.array_equal(got, expect)


#: The measurement-path options the exported controller can include (fohflc_gym.deployment).
PIPELINES = {"predictor": {"predictor": "model"},
             "encoder-velocity": {"velocity": "encoder-filter", "velocity_cutoff": 300.0},
             "both": {"predictor": "model", "velocity": "encoder-filter"}}


@needs_cc
@pytest.mark.parametrize("condition", ["industrial", "hobby"])
@pytest.mark.parametrize("pipeline", list(PIPELINES))
@pytest.mark.parametrize(("kind", "disc"), CASES, ids=CASE_IDS)
def test_c_with_the_measurement_path_equals_the_engine_bit_for_bit(tmp_path, kind, disc,
                                                                   condition, pipeline):
    """The C controller exported with the predictor and/or the encoder velocity, fed the
    sensors' raw delayed readings, commands the torques the engine's policy commands when the
    env applies the same options (engine.measure): every torque equal, and the same COF."""
    ref = policy_from_gains(kind, _gains(kind), control_dt=DT, options=_options(disc))
    kw = CONDITIONS[condition]
    opts = PIPELINES[pipeline]
    export_policy(ref, tmp_path / "c", build=True, deployment={**kw, **opts})
    c = CPolicy(tmp_path / "c")
    assert read_manifest(tmp_path / "c")["measurement"]["delay"] == kw["delay"]
    _, tau_ref, info_ref = _rollout(ref, **kw, **opts)
    _, tau_c, info_c = _rollout(c, **kw)  # the C does the options itself
    assert np.array_equal(tau_c, tau_ref), np.max(np.abs(tau_c - tau_ref))
    assert info_c["cof"] == info_ref["cof"]
    _, tau_plain, _ = _rollout(ref, **kw)
    # the options did something (FOHFLC's fractional orders read no rate: the encoder
    # velocity alone leaves it as it was)
    assert np.array_equal(tau_plain, tau_ref) == (kind == "fohflc"
                                                  and pipeline == "encoder-velocity")


@needs_cc
@pytest.mark.parametrize(("kind", "source"), [("fohflc", "rate"), ("fohflc", "angle"),
                                              ("iohflc", "rate"), ("iohflc", "angle")])
def test_c_with_another_derivative_source_equals_the_engine(tmp_path, kind, source):
    """The hybrid kinds' derivative source: I^(1-gamma) on the rate, or the backward difference
    of the angle for an order of 1, exported as the engine packs them."""
    export_controller(kind, "paper", control_dt=DT, out=tmp_path / "c", build=True,
                      derivative_source=source)
    assert read_manifest(tmp_path / "c")["options"]["derivative_source"] == source
    ref = policy_from_gains(kind, "paper", control_dt=DT,
                            options=OperatorOptions(derivative_source=source))
    c = CPolicy(tmp_path / "c")
    kw = CONDITIONS["industrial"]
    _, tau_ref, _ = _rollout(ref, **kw)
    _, tau_c, _ = _rollout(c, **kw)
    assert np.array_equal(tau_c, tau_ref)


def test_measurement_path_export_refuses_bad_options(tmp_path):
    ref = policy_from_gains("pid", "default", control_dt=DT)
    with pytest.raises(ValueError, match="predictor must be one of"):
        export_policy(ref, tmp_path / "c", deployment={"predictor": "smith"})
    with pytest.raises(ValueError, match="control_dt"):
        export_policy(ref, tmp_path / "c", deployment={"predictor": "model"}, sim_dt=3e-4)
    assert not (tmp_path / "c").exists()


@needs_cc
def test_model_kinds_with_a_payload_schedule_and_no_torque_limit(tmp_path):
    """The designer's payload table (a staircase of the scenario: payload_at's branches) and an
    unlimited actuator (INFINITY in C) on computed torque, tuned-length episode at 10 ms."""
    params = CTCParams(Kp1=900.0, Ki1=2000.0, Kd1=50.0, Kp2=900.0, Ki2=2000.0, Kd2=50.0,
                       model=DesignerModel.exact("nominal"))
    ref = POLICIES["ctc"](params, control_dt=1e-2, torque_limit=np.inf)
    export_policy(ref, tmp_path / "ctc", build=True)
    c = CPolicy(tmp_path / "ctc")
    assert "INFINITY" in (tmp_path / "ctc" / "fohflc_ctc.h").read_text()
    _, tau_ref, _ = _rollout(ref, duration=4.0, control_dt=1e-2, torque_limit=np.inf)
    _, tau_c, _ = _rollout(c, duration=4.0, control_dt=1e-2, torque_limit=np.inf)
    assert np.array_equal(tau_c, tau_ref)


@needs_cc
@pytest.mark.parametrize("kind", [k for k in EXPORTABLE
                                  if (MODELS / f"{k}_tuned_dt0.01.json").is_file()])
def test_shipped_tuned_gains_at_10_ms_bit_for_bit(tmp_path, kind):
    path = MODELS / f"{kind}_tuned_dt0.01.json"
    export_controller(kind, path, control_dt=1e-2, out=tmp_path / kind)
    ref = policy_from_gains(kind, path, control_dt=1e-2)
    c = CPolicy(tmp_path / kind)
    kw = CONDITIONS["industrial"] | {"delay": 1e-2}
    _, tau_ref, _ = _rollout(ref, duration=1.0, control_dt=1e-2, **kw)
    _, tau_c, _ = _rollout(c, duration=1.0, control_dt=1e-2, **kw)
    assert np.array_equal(tau_c, tau_ref)


@needs_cc
def test_batches_of_rows_keep_one_state_per_row(exports):
    ref = policy_from_gains("fohflc", "paper", control_dt=DT)
    c = CPolicy(exports("fohflc", "tustin-oustaloup"))
    seqs = [_rollout(ref, seed=s, **CONDITIONS["industrial"])[0] for s in (1, 2, 3)]
    batch = np.stack(seqs, axis=1)  # (steps, 3 rows, 15)
    ref.reset()
    k = len(batch) // 2
    for rows in batch[:k]:
        assert np.array_equal(c.predict(rows)[0], ref.predict(rows)[0])
    # row 1 starts a new episode (t = 0): its state is reset, the others run on
    for j, rows in enumerate((batch[k].copy(), batch[k + 1].copy())):
        rows[1] = batch[j][1]
        assert np.array_equal(c.predict(rows)[0], ref.predict(rows)[0])


# ---------------------------------------------------------------------------------------------
# Float precision


@needs_cc
@pytest.mark.parametrize(("kind", "disc"), CASES, ids=CASE_IDS)
def test_float_precision_runs_and_stays_close(exports, kind, disc):
    c = CPolicy(exports(kind, disc, "float"))
    assert c.precision == "float"
    d = CPolicy(exports(kind, disc))
    _, tau_f, info_f = _rollout(c, **CONDITIONS["ideal"])
    _, tau_d, info_d = _rollout(d, **CONDITIONS["ideal"])
    assert not info_f["diverged"] and np.all(np.isfinite(tau_f))
    assert not np.array_equal(tau_f, tau_d)  # it really is another arithmetic
    assert abs(info_f["cof"] - info_d["cof"]) <= 0.05 * info_d["cof"]
    text = (exports(kind, disc, "float") / f"fohflc_{kind.replace('-', '_')}.h").read_text()
    assert f"typedef float fohflc_{kind.replace('-', '_')}_real;" in text


# ---------------------------------------------------------------------------------------------
# The module itself


@needs_cc
@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize(("kind", "disc"), CASES, ids=CASE_IDS)
def test_module_is_strict_c99_without_mutable_globals(exports, tmp_path, kind, disc, precision):
    folder = exports(kind, disc, precision)
    m = read_manifest(folder)
    src = (folder / m["source"]).read_text()
    hdr = (folder / m["header"]).read_text()
    includes = set(re.findall(r"#include\s+[<\"]([^>\"]+)[>\"]", src + hdr))
    assert includes <= {"math.h", "string.h", "stddef.h", m["header"]}
    assert not re.search(r"\b(malloc|calloc|realloc|free|printf)\b", src)
    assert not re.search(r"^static (?!const )[^(]*=", src, re.M)  # no mutable globals
    obj = compile_object(folder / m["source"], tmp_path / "x.o", extra=STRICT_CFLAGS)
    sizes = object_sizes(obj)
    if sizes is not None:
        assert sizes["data"] == 0 and sizes["bss"] == 0, sizes  # no global mutable state
        assert sizes["text"] > 0
    for fn in ("init", "reset", "step", "step_obs", "state_size"):
        assert f"fohflc_{m['name']}_{fn}(" in hdr


@needs_cc
def test_header_names_gains_file_hash_and_command(tmp_path, capsys):
    from fohflc.cli import main

    path = MODELS / "pid_tuned_dt0.01.json"
    out = tmp_path / "pid"
    rc = main(["export", "--controller", "pid", "--gains", str(path), "--control-dt", "0.01",
               "--out", str(out), "--compile"])
    assert rc == 0
    hdr = (out / "fohflc_pid.h").read_text()
    import hashlib

    assert path.name in hdr
    assert hashlib.sha256(path.read_bytes()).hexdigest() in hdr
    assert "fohflc export --controller pid" in hdr
    m = read_manifest(out)
    assert m["gains"]["tuned_control_dt"] == 0.01 and m["precision"] == "double"
    assert list(out.glob("libfohflc_pid-*.so"))
    src = (out / "fohflc_pid.c").read_text()
    gains = json.loads(path.read_text())["params"]
    assert f"static const real Kp1 = {gains['Kp1']!r};" in src


def test_generate_is_deterministic_and_emits_exact_doubles():
    from fohflc_gym.export import ExportSpec

    pol = POLICIES["fohflc"](control_dt=DT)
    spec = ExportSpec("fohflc", "fohflc", "FOHFLC", pol._packed, DT)
    a, b = generate(spec), generate(spec)
    assert a == b
    m = int(pol._packed.ctrl[0][24])  # sections of D^gamma1 (kernels.H_NSOS)
    body = a["fohflc_fohflc.c"].split(f"static const real D1[{6 * m}] = {{")[1].split("};")[0]
    nums = np.array([float(x) for x in body.replace("\n", " ").split(",")])
    assert np.array_equal(nums, pol._packed.ctrl[2][:m].reshape(-1))  # every bit


# ---------------------------------------------------------------------------------------------
# Bad input


def test_gains_file_of_another_kind_is_refused(tmp_path):
    with pytest.raises(ValueError, match="holds fohflc gains, not pid"):
        export_controller("pid", MODELS / "fohflc_tuned_dt0.01.json", control_dt=0.01,
                          out=tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_unknown_precision_is_refused(tmp_path, capsys):
    from fohflc.cli import main

    with pytest.raises(ValueError, match="precision must be one of"):
        export_controller("pid", "default", control_dt=DT, out=tmp_path / "x",
                          precision="half")
    with pytest.raises(SystemExit) as exc:
        main(["export", "--controller", "pid", "--control-dt", "1e-3", "--precision", "half",
              "--out", str(tmp_path / "y")])
    assert exc.value.code == 2 and "--precision" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_existing_out_needs_overwrite(tmp_path, capsys):
    from fohflc.cli import main

    out = tmp_path / "x"
    export_controller("pid", "default", control_dt=DT, out=out)
    before = (out / "fohflc_pid.c").read_text()
    args = ["export", "--controller", "pd-gravity", "--control-dt", "1e-3", "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "already exists" in err and "--overwrite" in err
    assert (out / "fohflc_pid.c").read_text() == before
    assert main([*args, "--overwrite"]) == 0
    assert not (out / "fohflc_pid.c").exists() and (out / "fohflc_pd_gravity.c").exists()
    assert read_manifest(out)["kind"] == "pd-gravity"
    f = tmp_path / "afile"
    f.write_text("keep")
    with pytest.raises(ValueError, match="is a file"):
        export_controller("pid", "default", control_dt=DT, out=f)


def test_control_period_the_gains_were_not_tuned_for_warns_naming_both(tmp_path, capsys):
    from fohflc.cli import main

    path = MODELS / "iohflc_tuned_dt0.01.json"
    with pytest.warns(GainsPeriodWarning, match=r"tuned at control_dt = 0\.01 s.*"
                                                r"control_dt = 0\.001 s"):
        export_controller("iohflc", path, control_dt=1e-3, out=tmp_path / "a")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        export_controller("iohflc", path, control_dt=1e-2, out=tmp_path / "b")
        export_controller("iohflc", "tuned", control_dt=1e-2, out=tmp_path / "c")
    assert main(["export", "--controller", "iohflc", "--gains", str(path), "--control-dt",
                 "1e-3", "--out", str(tmp_path / "d")]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "0.01 s" in err and "0.001 s" in err


def test_other_bad_inputs(tmp_path):
    with pytest.raises(ValueError, match="controller kind must be one of"):
        export_controller("nmpc", "default", control_dt=DT, out=tmp_path / "a")
    with pytest.raises(ValueError, match="control_dt"):
        export_controller("pid", "default", control_dt=0.0, out=tmp_path / "a")
    with pytest.raises(ValueError, match="C identifier"):
        export_controller("pid", "default", control_dt=DT, out=tmp_path / "a", name="9lives")
    with pytest.raises(ValueError, match="does not exist"):
        export_controller("pid", tmp_path / "missing.json", control_dt=DT, out=tmp_path / "a")
    with pytest.raises(ValueError, match="fo_discretization"):
        export_controller("fohflc", "paper", control_dt=DT, out=tmp_path / "a",
                          fo_discretization="euler")
    with pytest.raises(ValueError, match="not an export folder"):
        CPolicy(tmp_path)
    assert not (tmp_path / "a").exists()


@needs_cc
def test_cpolicy_refuses_another_period_and_reports_compile_errors(exports, tmp_path):
    c = CPolicy(exports("pid", None))
    obs = np.zeros(15)
    c.predict(obs)
    obs[14] = 2 * DT
    with pytest.raises(ValueError, match="control_dt = 0.001 s"):
        c.predict(obs)
    bad = tmp_path / "broken.c"
    bad.write_text("int f(void) { return }\n")
    with pytest.raises(CompileError, match="failed"):
        compile_object(bad, tmp_path / "broken.o")


def test_no_compiler_is_a_clear_error(tmp_path, monkeypatch):
    from fohflc_gym.export import toolchain

    export_controller("pid", "default", control_dt=DT, out=tmp_path / "a")
    monkeypatch.setattr(toolchain, "find_compiler", lambda: None)
    with pytest.raises(CompileError, match="no C compiler found"):
        CPolicy(tmp_path / "a")


# ---------------------------------------------------------------------------------------------
# The README's instructions work


@needs_cc
@pytest.mark.slow
def test_readme_instructions_run(tmp_path, monkeypatch):
    """The shell command and the Python snippet of docs/results/export/README.md, as written
    (run in a scratch folder, the gains file path made absolute)."""
    from fohflc.cli import main

    readme = (ROOT / "docs" / "results" / "export" / "README.md").read_text()
    shell = re.search(r"```bash\n(fohflc export [^\n]+)\n```", readme).group(1)
    code = re.search(r"```python\n(.*?)```", readme, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    argv = [str(ROOT / a) if a.startswith("agents/") else a for a in shlex.split(shell)[1:]]
    assert main(argv) == 0
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102
    assert namespace["info"]["cof"] > 0 and not namespace["info"]["diverged"]


@needs_cc
def test_a_kind_from_a_module_on_an_exportable_kernel_exports_bit_for_bit(tmp_path):
    """tests/kinds_pd.py (on the PID kernel) needs nothing else to export."""
    try:
        load_module(str(Path(__file__).with_name("kinds_pd.py")))
        assert exportable(KINDS["pd"])
        export_controller("pd", "default", control_dt=DT, out=tmp_path / "pd", build=True)
        ref = policy_from_gains("pd", "default", control_dt=DT)
        assert read_manifest(tmp_path / "pd")["kernel"] == "PID"
        _, tau_ref, _ = _rollout(ref, **CONDITIONS["industrial"])
        _, tau_c, _ = _rollout(CPolicy(tmp_path / "pd"), **CONDITIONS["industrial"])
        assert np.array_equal(tau_c, tau_ref)
    finally:
        unregister("pd")


def test_a_kernel_without_c_is_refused_in_one_line_naming_what_is_missing(tmp_path,
                                                                            monkeypatch, capsys):
    """The exporter dispatches on the kernel: a law whose kernel has no C generator is refused
    before any work (it used to get the computed-torque generator's C, or a KeyError)."""
    import dataclasses

    from fohflc.cli import main
    from fohflc_gym.export import ExportSpec, codegen

    packed = KINDS["pid"].pack(KINDS["pid"].default_params, control_dt=DT)
    new_law = dataclasses.replace(packed, kind=99)  # a kernel code with no C
    with pytest.raises(ValueError, match=r"the kernel 99 kernel has no C generator, so its laws "
                                         r"cannot be exported: register one beside its numba "
                                         r"kernel with fohflc_gym.export.codegen."
                                         r"register_c_generator"):
        ExportSpec("x", "new", "New", new_law, DT)
    monkeypatch.delitem(codegen.C_GENERATORS, KINDS["pid"].kernel)
    assert not exportable(KINDS["pid"])
    out = tmp_path / "pid"
    assert main(["export", "--controller", "pid", "--control-dt", "1e-3", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "kind pid cannot be exported: the PID kernel has no C generator" in err
    assert not out.exists()
