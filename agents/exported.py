"""Exported controllers: write a classical policy as C99 (``fohflc export``) and run the C back.

`export_controller` resolves gains (``"paper"``, ``"default"``, ``"tuned"``, a gains file
or a mapping) the way ``fohflc simulate`` does, packs the controller for sampled timing at the
export's control period and writes ``DIR/fohflc_<name>.h``, ``DIR/fohflc_<name>.c`` (the code
generator of `fohflc_gym.export`) and ``DIR/export.json`` (what was exported, from which
gains, by which command, with the SHA-256 of each source and of itself). `CPolicy` loads
such a folder: it refuses one edited since the export (`verify_export`; ``rebuild=True`` runs
edited sources on purpose), builds the shared library with the system C compiler on first use
(``-std=c99 -O2 -ffp-contract=off``), loads it through `ctypes` and exposes SB3's
``predict``, so the C code runs in ``TwoLinkArm-v0`` like any policy::

    import gymnasium as gym
    import fohflc_gym
    from agents.exported import CPolicy, export_controller

    export_controller("fohflc", "paper", control_dt=1e-3, out="runs/export/fohflc")
    policy = CPolicy("runs/export/fohflc")
    env = gym.make("fohflc_gym/TwoLinkArm-v0", control_dt=1e-3)
    obs, _ = env.reset(seed=0)
    done = False
    while not done:
        action, _ = policy.predict(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    print(info["cof"])
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import json
import math
import os
import re
import shlex
import shutil
import tempfile
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

import numpy as np

from agents.base import ClassicalPolicy, check_period
from agents.classical import SampledController
from agents.gains import (
    GAINS_WORDS,
    policy_from_gains,
    read_gains,
    read_options,
    tuned_gains_path,
)
from fohflc_gym import validation as check
from fohflc_gym.control import ControllerKind, get_kind
from fohflc_gym.control.kernels import kernel_name
from fohflc_gym.control.options import DEFAULT_OPTIONS, FO_DISCRETIZATIONS
from fohflc_gym.deployment import Deployment
from fohflc_gym.engine import OBS_T
from fohflc_gym.export import (
    CFLAGS,
    PRECISIONS,
    ExportSpec,
    c_identifier,
    compile_shared,
    generate,
    header_name,
    library_name,
    source_name,
)
from fohflc_gym.export.codegen import c_generator, state_len
from fohflc_gym.export.precision import float_hazard
from fohflc_gym.provenance import display_path, json_safe, provenance, write_json
from fohflc_gym.scenarios import DEFAULT_SIM_DT
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

#: The manifest every export folder holds.
MANIFEST = "export.json"
MANIFEST_FORMAT = "fohflc-export/1"


class GainsPeriodWarning(UserWarning):
    """The gains were tuned at another control period than the one exported for."""


class FloatPrecisionWarning(UserWarning):
    """A float export at a control period where float is measured or known to fail."""



# ---------------------------------------------------------------------------------------------
# Export


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _manifest_digest(manifest: Mapping[str, Any]) -> str:
    """Return the SHA-256 of a manifest's content (every field but ``manifest_sha256``).

    The content is taken as compact JSON with sorted keys: what `export_policy` records and
    `verify_export` recomputes.
    """
    body = {k: v for k, v in manifest.items() if k != "manifest_sha256"}
    text = json.dumps(json_safe(body), sort_keys=True, allow_nan=False, separators=(",", ":"))
    return _sha256(text.encode())


def _scratch_folder(out: Path) -> Path:
    """Make a hidden temporary folder beside ``out``.

    It is made in ``out``'s nearest existing ancestor, so the finished files are renamed into
    place on the same file system.
    """
    anchor = out.absolute().parent
    while not anchor.is_dir():
        anchor = anchor.parent
    return Path(tempfile.mkdtemp(prefix=f".{out.name or 'export'}.", suffix=".tmp", dir=anchor))


def _tuned_period(path: Path) -> float | None:
    """Return the control period a gains file says it was tuned at [s], or None.

    The period is ``config.control_dt``, else a top-level ``control_dt``.
    """
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if not isinstance(data, dict):
        return None
    cfg = data.get("config")
    dt = cfg.get("control_dt") if isinstance(cfg, dict) else None
    if dt is None:
        dt = data.get("control_dt")
    if isinstance(dt, (int, float)) and not isinstance(dt, bool) and math.isfinite(dt) and dt > 0:
        return float(dt)
    return None


def _check_out(out: Path, overwrite: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise ValueError(f"--out {out} already exists and is not empty; pass --overwrite to "
                         "replace the export in it, or choose another folder")


def _clear_previous(out: Path) -> None:
    """Remove what an earlier export left in ``out`` (its sources and libraries).

    Called with ``overwrite``, so that the folder holds one export.
    """
    for pattern in ("fohflc_*.h", "fohflc_*.c", "libfohflc_*.so", MANIFEST):
        for f in out.glob(pattern):
            if f.is_file():
                f.unlink()


def export_command(kind: str, gains_label: str, control_dt: float, precision: str,
                   out: str | Path, fo_discretization: str | None = None,
                   torque_limit: float = DEFAULT_TORQUE_LIMIT, name: str | None = None) -> str:
    """Return the ``fohflc export`` command line that makes this export (recorded in its files).

    Parameters
    ----------
    kind : str
        The controller kind's name.
    gains_label : str
        The ``--gains`` value (a word or a file).
    control_dt : float
        The sample period [s].
    precision : str
        ``"double"`` or ``"float"``.
    out : str or Path
        The export folder.
    fo_discretization : str, optional
        The fractional operators' discretisation, if given.
    torque_limit : float, default DEFAULT_TORQUE_LIMIT
        Output clip [N m]; written only when it is not the default.
    name : str, optional
        The C names' middle part, if given.

    Returns
    -------
    str
        The command, shell-quoted.
    """
    args = ["fohflc", "export", "--controller", kind, "--gains", gains_label,
            "--control-dt", repr(float(control_dt)), "--precision", precision]
    if fo_discretization is not None:
        args += ["--fo-discretization", fo_discretization]
    if torque_limit != DEFAULT_TORQUE_LIMIT:
        args += ["--torque-limit", repr(float(torque_limit))]
    if name is not None:
        args += ["--name", name]
    args += ["--out", display_path(out)]
    return shlex.join(args)


def export_policy(policy: SampledController, out: str | Path, precision: str = "double",
                  name: str | None = None, overwrite: bool = False,
                  gains: Mapping[str, Any] | None = None, command: str | None = None,
                  build: bool = False, deployment=None, sim_dt: float | None = None) -> Path:
    """Write the C99 module of a sampled ``policy`` into the folder ``out``.

    Parameters
    ----------
    policy : SampledController
        A `agents.classical.SampledController` (FOHFLC, IOHFLC, PID, CTC,
        PDGravity, any kind whose kernel has a C generator,
        `fohflc_gym.export.codegen.C_GENERATORS`); exported at its own
        ``control_dt``, ``torque_limit`` and options.
    out : str or Path
        The export folder (created).
    precision : str, default "double"
        ``"double"`` (the engine's torques bit for bit) or ``"float"``.
    name : str, optional
        The C names' middle part (``fohflc_<name>_step``); default: the kind's name
        with ``-`` as ``_``.
    overwrite : bool, default False
        Replace an earlier export in ``out`` (else a non-empty ``out`` is refused).
    gains : Mapping of str to Any, optional
        Where the gains came from, for the comments: ``{"source": ..., "sha256": ...}``.
    command : str, optional
        The command line recorded in the files.
    build : bool, default False
        Also compile the shared library `CPolicy` loads.
    deployment : Deployment, str or dict, optional
        Conditions whose measurement-path options (``predictor``, ``velocity``; as
        ``Deployment.resolve`` takes them) become part of the C controller: its step then
        takes the sensors' delayed readings, runs the encoder velocity filter and the
        predictor in front of the law and models the actuator's clip and slew limit behind
        it, as `fohflc_gym.engine.measure` and ``actuate`` do (bit for bit in double
        precision). None, or conditions without those options: the law alone.
    sim_dt : float, optional
        The predictor's RK4 step [s] (the engine's plant step); default 1e-4 s.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    ValueError
        Bad precision or name, ``out`` not usable, a policy not sampled; a
        `fohflc_gym.export.CompileError` (a ValueError) if ``build`` and the compiler fails.

    Warns
    -----
    FloatPrecisionWarning
        ``precision="float"`` where float is measured to lose more than 1 % of the COF
        (``docs/results/export/float_vs_double.json``) or where rounding to float makes
        operator sections marginal or unstable.

    Notes
    -----
    The files are written into a hidden temporary folder beside ``out`` (and built there
    with ``build``) and moved into ``out`` only when all of them are done, so a failed
    call (a compiler error, say) leaves ``out`` as it was and the same call can be repeated.
    """
    if not isinstance(policy, SampledController):
        raise ValueError(f"policy must be a sampled classical policy (agents.POLICIES), got "
                         f"{type(policy).__name__}")
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {list(PRECISIONS)}, got {precision!r}")
    spec_kind = policy.controller_kind()
    try:  # a law without C is refused before any work, naming what is missing
        c_generator(spec_kind.kernel)
    except ValueError as exc:
        raise ValueError(f"kind {spec_kind.name} cannot be exported: {exc}") from None
    cname = c_identifier(name if name is not None else spec_kind.name)
    measurement, meas_record = None, None
    if deployment is not None:
        dep = Deployment.resolve(deployment, float(policy.control_dt))
        if dep.pipeline_dict():
            pdt = (DEFAULT_SIM_DT if sim_dt is None
                   else check.real("sim_dt", sim_dt, low=0.0, unit="s"))
            measurement = dep.as_array(float(policy.control_dt), pdt)
            meas_record = {**dep.pipeline_dict(), "delay": dep.delay,
                           "torque_rate_limit": json_safe(dep.torque_rate_limit),
                           "sim_dt": pdt}
    out = Path(out)
    _check_out(out, overwrite)
    gains = dict(gains or {"source": "given parameters"})
    params = policy.params.to_dict()
    if "sha256" not in gains:
        gains["sha256"] = _sha256(json.dumps(params, sort_keys=True).encode())
        gains["sha256_of"] = "the parameters as JSON with sorted keys"
    if command is None:
        command = (f"agents.exported.export_policy({type(policy).__name__}(...), "
                   f"{display_path(out)!r}, precision={precision!r})")
    options = policy.options if spec_kind.takes_options else None
    banner = [f"gains: {gains['source']}",
              f"gains sha256: {gains['sha256']}"
              + (f" ({gains['sha256_of']})" if "sha256_of" in gains else ""),
              f"export command: {command}"]
    if gains.get("tuned_control_dt") is not None:
        banner.append(f"gains tuned at control_dt = {gains['tuned_control_dt']!r} s")
    if options is not None:
        opts = options.to_dict()
        opts.setdefault("fo_discretization", "tustin-oustaloup")
        banner.append("operator options: " + ", ".join(f"{k}={v}" for k, v in opts.items()))
    if precision == "float":
        hazard = float_hazard(policy._packed, spec_kind.name,
                              None if options is None else options.fo_discretization,
                              float(policy.control_dt))
        if hazard is not None:
            warnings.warn(hazard, FloatPrecisionWarning, stacklevel=2)
    if meas_record is not None:
        banner.append("measurement path: " + ", ".join(f"{k}={v}"
                                                       for k, v in meas_record.items()))
    spec = ExportSpec(cname, spec_kind.name, spec_kind.label, policy._packed,
                      float(policy.control_dt), precision, tuple(banner), measurement)
    files = generate(spec)
    tag = _sha256("".join(files[k] for k in sorted(files)).encode())
    manifest = {
        "format": MANIFEST_FORMAT,
        "name": cname,
        "kind": spec_kind.name,
        "label": spec_kind.label,
        "kernel": kernel_name(policy._packed.kind),
        "precision": precision,
        "control_dt": float(policy.control_dt),
        "torque_limit": float(policy.torque_limit),
        "state_len": state_len(spec),
        "header": header_name(cname),
        "source": source_name(cname),
        "source_sha256": tag,
        "files_sha256": {k: _sha256(files[k].encode()) for k in sorted(files)},
        "gains": {**gains, "params": params},
        "options": None if options is None else options.to_dict(),
        **({} if meas_record is None else {"measurement": meas_record}),
        "command": command,
        "cflags": list(CFLAGS),
        "provenance": provenance({"timing": "sampled", "control_dt": float(policy.control_dt),
                                  "torque_limit": float(policy.torque_limit),
                                  "precision": precision}),
    }
    manifest["manifest_sha256"] = _manifest_digest(manifest)
    scratch = _scratch_folder(out)
    try:
        for fname, text in files.items():
            (scratch / fname).write_text(text)
        write_json(scratch / MANIFEST, manifest)
        if build:
            build_library(scratch)
        out.mkdir(parents=True, exist_ok=True)
        if overwrite:
            _clear_previous(out)
        for f in sorted(scratch.iterdir()):
            os.replace(f, out / f.name)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return out


def export_controller(kind: str | ControllerKind, gains: str | Path | Mapping[str, Any] = "default",
                      control_dt: float = 1e-3, out: str | Path = "runs/export",
                      precision: str = "double", fo_discretization: str | None = None,
                      gl_memory: float | None = None,
                      torque_limit: float = DEFAULT_TORQUE_LIMIT, name: str | None = None,
                      overwrite: bool = False, command: str | None = None,
                      build: bool = False, *, fo_discretisation: str | None = None,
                      derivative_source: str | None = None, deployment=None,
                      sim_dt: float | None = None, profile: str | None = "ideal") -> Path:
    """Export the controller ``kind`` with ``gains`` at ``control_dt`` as C99 into ``out``.

    Parameters
    ----------
    kind : str or ControllerKind
        A registered controller kind (``fohflc``, ``iohflc``, ``pid``, ``ctc``,
        ``pd-gravity``), or the `ControllerKind` itself.
    gains : str, Path or Mapping of str to Any, default "default"
        ``"paper"``, ``"default"``, ``"tuned"`` (the shipped or committed file tuned at
        ``control_dt`` under ``profile``: `agents.gains.tuned_gains_path`), a gains file
        (``fohflc tune``'s ``gains.json``; its kind must be ``kind``) or a mapping.
    control_dt : float, default 0.001
        The sample period the C code will run at [s]; a gains file that records
        another tuned period gets a `GainsPeriodWarning` naming both.
    out : str or Path, default "runs/export"
        The export folder (created).
    precision : str, default "double"
        ``"double"`` or ``"float"``.
    fo_discretization : str, optional
        ``"tustin-oustaloup"`` or ``"grunwald-letnikov"`` for the
        fractional operators; None: the gains file's options (else Tustin-Oustaloup). Kinds
        without fractional operators ignore it.
    gl_memory : float, optional
        The Grunwald-Letnikov memory [s]; None: the gains file's (else 1 s).
    torque_limit : float, default DEFAULT_TORQUE_LIMIT
        Output clip [N m] (``inf``: none).
    name : str, optional
        C names' middle part; default the kind's name (``pd-gravity`` -> ``pd_gravity``).
    overwrite : bool, default False
        Replace an export already in ``out``.
    command : str, optional
        The command line recorded in the files (default: the equivalent
        ``fohflc export`` line).
    build : bool, default False
        Also compile the shared library.
    fo_discretisation : str, optional
        The old spelling of ``fo_discretization`` (a ``FutureWarning``; both given must agree).
    derivative_source : str, optional
        The hybrid kinds' derivative source (``"mixed"``, ``"rate"``, ``"angle"``,
        `fohflc_gym.control.options.DERIVATIVE_SOURCES`); None: the gains file's (else
        ``"mixed"``). Other kinds ignore it.
    deployment, sim_dt : optional
        The measurement-path options exported with the law, as in `export_policy`.
    profile : str or None, default "ideal"
        The profile ``"tuned"`` gains must have been tuned under.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    ValueError
        Unknown kind or precision, a gains file of another kind or missing,
        a bad control period, an existing ``out`` without ``overwrite``.
    """
    spec = get_kind(kind)
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {list(PRECISIONS)}, got {precision!r}")
    control_dt = check.real("control_dt", control_dt, low=0.0, unit="s")
    torque_limit = check.torque_limit(torque_limit)
    if name is not None:
        c_identifier(name)
    if fo_discretisation is not None:  # the old spelling
        warnings.warn("export_controller(fo_discretisation=...) is now spelled "
                      "fo_discretization=...", FutureWarning, stacklevel=2)
        if fo_discretization not in (None, fo_discretisation):
            raise ValueError("give fo_discretization or its old spelling fo_discretisation, "
                             "not both")
        fo_discretization = fo_discretisation
    if fo_discretization is not None and fo_discretization not in FO_DISCRETIZATIONS:
        raise ValueError(f"fo_discretization must be one of {list(FO_DISCRETIZATIONS)}, got "
                         f"{fo_discretization!r}")
    out = Path(out)
    _check_out(out, overwrite)
    label = gains if isinstance(gains, str) and gains in GAINS_WORDS else None
    info: dict[str, Any]
    if isinstance(gains, str) and gains == "tuned":
        # the one matcher `evaluate` and `simulate` use: kind, period and profile, or a
        # refusal listing the files there are
        gains = tuned_gains_path(spec.name, control_dt, profile)
    if isinstance(gains, Mapping):
        info = {"source": "a mapping of parameters"}
        label = label or "MAPPING"
    elif isinstance(gains, str) and gains in ("paper", "default"):
        info = {"source": "the paper's parameters (Table 4)" if gains == "paper"
                else f"the {spec.label} default parameters"}
    else:
        path = Path(gains)
        read_gains(path, spec.name)  # missing, malformed or another kind: ValueError
        info = {"source": display_path(path), "sha256": _sha256(path.read_bytes()),
                "sha256_of": "the gains file"}
        label = label or display_path(path)
        tuned = _tuned_period(path)
        if tuned is not None:
            info["tuned_control_dt"] = tuned
            if abs(tuned - control_dt) > 1e-12 * max(tuned, control_dt):
                warnings.warn(f"gains file {display_path(path)} was tuned at control_dt = "
                              f"{tuned:g} s but is exported for control_dt = {control_dt:g} s; "
                              "its operators are rediscretised, its gains are not retuned",
                              GainsPeriodWarning, stacklevel=2)
    options = None
    if spec.takes_options:
        base = (read_options(gains) if not (isinstance(gains, str) and gains in GAINS_WORDS)
                else DEFAULT_OPTIONS)
        changes: dict[str, Any] = {}
        if fo_discretization is not None:
            changes["fo_discretization"] = fo_discretization
        if gl_memory is not None:
            changes["gl_memory"] = gl_memory
        if derivative_source is not None:
            changes["derivative_source"] = derivative_source
        options = dataclasses.replace(base, **changes) if changes else base
    policy = policy_from_gains(spec, gains, control_dt=control_dt,
                               torque_limit=torque_limit, options=options)
    if command is None:
        command = export_command(spec.name, label or str(gains), control_dt, precision, out,
                                 fo_discretization, torque_limit, name)
    return export_policy(policy, out, precision=precision, name=name, overwrite=overwrite,
                         gains=info, command=command, build=build, deployment=deployment,
                         sim_dt=sim_dt)


# ---------------------------------------------------------------------------------------------
# Load and run


def read_manifest(folder: str | Path) -> dict[str, Any]:
    """Read the ``export.json`` of an export folder.

    Parameters
    ----------
    folder : str or Path
        The export folder.

    Returns
    -------
    dict of str to Any
        The manifest.

    Raises
    ------
    ValueError
        If the folder has no manifest, or it is not one of this format.
    """
    folder = Path(folder)
    path = folder / MANIFEST
    if not path.is_file():
        raise ValueError(f"{folder} is not an export folder (no {MANIFEST}); make one with "
                         "`fohflc export --control-dt DT --out DIR`")
    try:
        m = json.loads(path.read_text())
        if m.get("format") != MANIFEST_FORMAT:
            raise ValueError(f"format {m.get('format')!r}, expected {MANIFEST_FORMAT!r}")
        for key in ("name", "kind", "precision", "control_dt", "header", "source"):
            m[key]  # noqa: B018
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ValueError(f"{path} is not a fohflc export manifest: {exc}") from None
    return m


def _header_facts(text: str, name: str) -> dict[str, Any]:
    """Read what a generated header declares about the code it goes with.

    The arithmetic, the period, the torque limit, the state length and the kind (None where
    it says nothing).
    """
    up = name.upper()
    pats = {"precision": rf"^typedef (double|float) fohflc_{name}_real;",
            "control_dt": rf"^#define FOHFLC_{up}_CONTROL_DT (\S+)",
            "torque_limit": rf"^#define FOHFLC_{up}_TORQUE_LIMIT (\S+)",
            "state_len": rf"^#define FOHFLC_{up}_STATE_LEN (\d+)",
            "kind": r"\(kind '([^']+)', "}
    facts: dict[str, Any] = {}
    for key, pat in pats.items():
        hit = re.search(pat, text, re.M)
        facts[key] = None if hit is None else hit.group(1)
    literals = {"INFINITY": math.inf, "-INFINITY": -math.inf, "NAN": math.nan}
    for key in ("control_dt", "torque_limit"):
        v = facts[key]
        if v is not None:
            facts[key] = literals[v] if v in literals else float(v)
    if facts["state_len"] is not None:
        facts["state_len"] = int(facts["state_len"])
    return facts


def _same(field: str, claimed: Any, declared: Any) -> bool:
    if field in ("control_dt", "torque_limit"):
        try:
            return float(claimed) == declared
        except (TypeError, ValueError):
            return False
    if field == "state_len":
        return isinstance(claimed, int) and not isinstance(claimed, bool) and claimed == declared
    return bool(claimed == declared)


def verify_export(folder: str | Path, rebuild: bool = False) -> dict[str, Any]:
    """Return the manifest of an export folder, once the folder is shown to be what was exported.

    Three checks, in this order, each refusing with one line that names the file:

    1. every source against the SHA-256 the manifest records for it (``files_sha256``;
       manifests written before it record only ``source_sha256``, over header and source
       together);
    2. the manifest's run fields -- ``precision``, ``control_dt``, ``torque_limit``,
       ``state_len``, ``kind`` and the file names, what `CPolicy` acts on -- against what the
       generated header declares (``typedef ... _real``, ``#define ..._CONTROL_DT`` and so
       on): the header is covered by step 1, so this ties the manifest to the code that runs,
       old manifests included;
    3. the whole manifest against its own ``manifest_sha256`` (the records -- gains, options,
       command, provenance -- that step 2 does not reach; absent from older manifests).

    These are integrity checks against edits and accidents, not signatures.

    Parameters
    ----------
    folder : str or Path
        An export folder (``fohflc export --out DIR``).
    rebuild : bool, default False
        Accept sources and records edited since the export (skip steps 1 and 3): the caller
        means to build and run the folder as it is now. Step 2 still applies, since `CPolicy`
        reads the period, precision and limit from the manifest.

    Returns
    -------
    dict
        The manifest.

    Raises
    ------
    ValueError
        Not an export folder, a source missing or edited, a manifest edited or disagreeing
        with its header.
    """
    folder = Path(folder)
    m = read_manifest(folder)
    where = display_path(folder / MANIFEST)
    again = "export again (`fohflc export ... --overwrite`)"
    for f in (m["header"], m["source"]):
        if not isinstance(f, str) or Path(f).name != f or not (folder / f).is_file():
            raise ValueError(f"export folder {display_path(folder)} lacks {f} (named in "
                             f"{MANIFEST}); {again}")
    texts = {f: (folder / f).read_text() for f in (m["header"], m["source"])}
    if not rebuild:
        per_file = m.get("files_sha256")
        if isinstance(per_file, Mapping):
            for f, text in texts.items():
                if per_file.get(f) != _sha256(text.encode()):
                    raise ValueError(
                        f"{display_path(folder / f)}: its SHA-256 differs from the one "
                        f"{MANIFEST} records (edited after export); {again}, or pass "
                        "rebuild=True to CPolicy to build and run the edited source")
        elif "source_sha256" in m:
            joined = "".join(texts[k] for k in sorted(texts))
            if m["source_sha256"] != _sha256(joined.encode()):
                raise ValueError(
                    f"{display_path(folder / m['header'])} or {m['source']}: their SHA-256 "
                    f"differs from the one {MANIFEST} records (edited after export); "
                    f"{again}, or pass rebuild=True to CPolicy to build and run the edited "
                    "source")
        else:
            raise ValueError(f"{where} records no SHA-256 of its sources, so they cannot be "
                             f"checked; {again}, or pass rebuild=True to CPolicy to build "
                             "and run them unchecked")
    name = m["name"]
    if not isinstance(name, str) or m["header"] != header_name(name) \
            or m["source"] != source_name(name):
        raise ValueError(f"{where}: name = {name!r} does not match its files {m['header']}, "
                         f"{m['source']}; restore {MANIFEST} or {again}")
    facts = _header_facts(texts[m["header"]], name)
    claims = {"precision": m["precision"], "control_dt": m["control_dt"],
              "torque_limit": m.get("torque_limit", facts["torque_limit"]),
              "state_len": m.get("state_len", facts["state_len"]), "kind": m["kind"]}
    for field, claimed in claims.items():
        declared = facts[field]
        if declared is None:
            raise ValueError(f"{display_path(folder / m['header'])} declares no {field} (not "
                             f"a header fohflc export wrote); {again}")
        if not _same(field, claimed, declared):
            unit = {"control_dt": " s", "torque_limit": " N m"}.get(field, "")
            raise ValueError(f"{where}: {field} = {claimed!r}{unit} but {m['header']} (the "
                             f"code that runs) is for {declared!r}{unit}; restore {MANIFEST} "
                             f"or {again}")
    if not rebuild and "manifest_sha256" in m and m["manifest_sha256"] != _manifest_digest(m):
        raise ValueError(f"{where}: its content differs from the SHA-256 it records "
                         f"(manifest_sha256; edited after export); restore it or {again}, or "
                         "pass rebuild=True to CPolicy to use the folder as it is")
    return m


def library_path(folder: str | Path) -> Path:
    """Return where the shared library of an export folder is (or will be) built.

    Its name carries the SHA-256 of the sources as they are now, so an edited source never
    loads an old build.

    Parameters
    ----------
    folder : str or Path
        The export folder.

    Returns
    -------
    Path
        The library's path in ``folder``.

    Raises
    ------
    ValueError
        If ``folder`` is not an export folder (`read_manifest`).
    """
    folder = Path(folder)
    m = read_manifest(folder)
    text = "".join((folder / f).read_text() for f in sorted((m["header"], m["source"])))
    return folder / library_name(m["name"], _sha256(text.encode())[:12])


def build_library(folder: str | Path, cc: str | None = None, force: bool = False) -> Path:
    """Compile the verified export in ``folder`` into its shared library.

    Parameters
    ----------
    folder : str or Path
        An export folder.
    cc : str, optional
        The C compiler (default ``$CC``, else ``cc``/``gcc``/``clang``).
    force : bool, default False
        Accept sources edited since the export (`verify_export`'s ``rebuild``) and
        compile even if the library is already built.

    Returns
    -------
    Path
        The library.

    Raises
    ------
    ValueError
        The folder fails `verify_export`; a `fohflc_gym.export.CompileError` (a
        ValueError) if there is no compiler or it fails.
    """
    folder = Path(folder)
    m = verify_export(folder, rebuild=force)
    lib = library_path(folder)
    if force or not lib.is_file():
        compile_shared(folder / m["source"], lib, cc=cc)
    return lib


class CPolicy(ClassicalPolicy):
    """An exported controller's C code as a policy (SB3's ``predict``).

    Verifies the folder first (`verify_export`: the sources against their SHA-256, the
    manifest's period, precision and torque limit against the generated header, the manifest
    against its own SHA-256) and refuses one that was edited; then builds the folder's shared
    library with the system C compiler on first use, loads it with
    `ctypes` and runs ``fohflc_<name>_step`` for every observation row, one caller-owned
    state struct per row (allocated here). Like the project's own sampled policies it resets a
    row's state where the observation time is 0 and refuses observations that are not
    ``control_dt`` apart. In float precision the observation is rounded to float before the
    call and the torques come back as float64.

    Parameters
    ----------
    folder : str or Path
        An export folder (``fohflc export --out DIR``).
    cc : str, optional
        The C compiler (default ``$CC``, else ``cc``/``gcc``/``clang``).
    rebuild : bool, default False
        Run sources edited since the export: skip the SHA-256 checks and compile the
        folder as it is now (the manifest must still agree with the header).

    Raises
    ------
    ValueError
        Not an export folder; a source or the manifest edited (unless ``rebuild``); the
        manifest disagreeing with the header; no compiler (and no library built yet).
    """

    def __init__(self, folder: str | Path, cc: str | None = None,
                 rebuild: bool = False) -> None:
        self.folder = Path(folder)
        self.library = build_library(self.folder, cc=cc, force=rebuild)
        self.manifest = read_manifest(self.folder)
        m = self.manifest
        self.name: str = m["name"]
        self.kind: str = m["kind"]
        self.precision: str = m["precision"]
        if self.precision not in PRECISIONS:
            raise ValueError(f"{self.folder}: unknown precision {self.precision!r}")
        self.control_dt: float = float(m["control_dt"])
        self.torque_limit: float = float(m.get("torque_limit", DEFAULT_TORQUE_LIMIT))
        self._lib = ctypes.CDLL(str(self.library.resolve()))
        self._real = ctypes.c_double if self.precision == "double" else ctypes.c_float
        self._dtype = np.float64 if self.precision == "double" else np.float32
        pre = f"fohflc_{self.name}_"
        vp = ctypes.c_void_p
        self._init = getattr(self._lib, pre + "init")
        self._reset = getattr(self._lib, pre + "reset")
        self._step = getattr(self._lib, pre + "step")
        size = getattr(self._lib, pre + "state_size")
        for f in (self._init, self._reset):
            f.argtypes, f.restype = [vp], None
        self._step.argtypes = [vp, vp, vp, vp, vp, vp, self._real, vp]
        self._step.restype = None
        size.argtypes, size.restype = [], ctypes.c_size_t
        self.state_size: int = int(size())
        expected = int(m.get("state_len", self.state_size)) * ctypes.sizeof(self._real)
        if self.state_size != expected:
            raise ValueError(f"{display_path(self.library)} was not built from this export "
                             f"(state of {self.state_size} bytes, the export's is {expected}); "
                             "delete it, or pass rebuild=True to CPolicy")
        self._words = -(-self.state_size // 8)
        self.reset()

    def reset(self) -> None:
        """Forget the controller states of every row and the last observation time."""
        self._states: np.ndarray | None = None
        self._t_prev: np.ndarray | None = None

    def _reset_rows(self, rows: np.ndarray) -> None:
        if self._states is not None and rows.shape[0] == self._states.shape[0]:
            for i in np.flatnonzero(rows):
                self._reset(self._state_ptr(int(i)))
        else:
            self.reset()

    def _state_ptr(self, i: int) -> int:
        # only called once `_act` has allocated the states (`_reset_rows` checks them first)
        states = cast(np.ndarray, self._states)
        return states.ctypes.data + int(i) * self._words * 8

    def _act(self, obs: np.ndarray) -> np.ndarray:
        n = obs.shape[0]
        t = obs[:, OBS_T]
        if self._states is None or self._states.shape[0] != n:
            self._states = np.zeros((n, self._words), dtype=np.float64)
            for i in range(n):
                self._init(self._state_ptr(i))
            self._t_prev = None
        fresh = t == 0.0
        for row in np.flatnonzero(fresh):
            self._reset(self._state_ptr(int(row)))
        check_period(t, self._t_prev, fresh, self.control_dt, f"CPolicy({self.folder})",
                     "export it with --control-dt equal to the env's")
        self._t_prev = t.copy()
        x = np.ascontiguousarray(obs, dtype=self._dtype)
        tau = np.zeros((n, 2), dtype=self._dtype)
        isz = x.itemsize
        step = self._step
        for i in range(n):
            b = x.ctypes.data + i * 15 * isz
            step(self._state_ptr(i), b + 4 * isz, b + 6 * isz, b + 8 * isz, b + 10 * isz,
                 b + 12 * isz, float(x[i, 14]), tau.ctypes.data + i * 2 * isz)
        return tau.astype(np.float64)

    def __repr__(self) -> str:
        """Return the folder, kind, precision and control period."""
        return (f"CPolicy({display_path(self.folder)!r}: {self.kind}, {self.precision}, "
                f"control_dt={self.control_dt})")


def compiler_available() -> bool:
    """Say whether a C compiler is found (what `CPolicy` needs for a folder not built yet).

    Returns
    -------
    bool
        True if `fohflc_gym.export.find_compiler` finds one.
    """
    from fohflc_gym.export import find_compiler

    return find_compiler() is not None


__all__ = ["MANIFEST", "CPolicy", "FloatPrecisionWarning", "GainsPeriodWarning", "build_library",
           "compiler_available", "export_command", "export_controller", "export_policy",
           "library_path", "read_manifest", "verify_export"]
