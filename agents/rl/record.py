"""The records of learned models: their SHA-256 digests and their shape.

A model zip written by ``fohflc train-rl`` carries a JSON record, its ``fohflc_gym.json`` member
(`agents.rl.policies.META_NAME`), and the loader trusts it: the architecture, the control
period, the torque limit and a residual agent's base gains all come from it. The shipped models
have a second record beside them, their entry in ``agents/models/shipped.json`` (command, seed,
documented COFs). Both carry a digest, as the tuners' checkpoints do (`tuners.checkpoint`):

- ``weights_sha256`` (in-zip records): the SHA-256 of the zip's ``policy.pth`` member, the
  weights the loader reads (`weights_digest`); `write_meta` computes it from the zip.
- ``record_sha256``: the SHA-256 of the record's own content, the canonical JSON of every other
  key (`digest`), ``weights_sha256`` included, so that it covers the weights too.
  `agents.rl.policies.write_meta` adds it to every record it writes; ``shipped.json`` entries
  carry it too.
- ``file_sha256`` (``shipped.json`` only): the SHA-256 of the shipped zip's bytes, which vouches
  for the zip, the weights and the record inside it. (The shipped zips' records gained their
  ``weights_sha256`` and ``record_sha256`` after shipping: only their ``fohflc_gym.json``
  member was rewritten, ``policy.pth`` and every other member kept byte for byte.)

`agents.rl.policies.load_learned` checks them before it uses a record
(`verify_model`): a record whose digest does not match (it was edited after it was written), or
whose ``weights_sha256`` does not match the zip's ``policy.pth`` (the weights were replaced), is
refused with a ``ValueError``, unless ``trust_edited_record=True`` (``fohflc evaluate
--trust-record``), which loads it with a warning; so is a shipped model that does not match its
``shipped.json`` entry. A record without a digest (written before records had one), or with one
that does not cover the weights (written before ``weights_sha256``), loads with a warning,
unless its zip is a copy of a shipped model. A record of the wrong shape (not a dict,
missing ``algo`` or ``env_kwargs``, a field of the wrong type) is refused with a ``ValueError``
naming the field, trusted or not (`check_shape`).

These digests are an integrity check, not a cryptographic signature: nothing secret goes into
them, so whoever edits a record or replaces the weights can recompute them (``python -m
agents.rl.record sign FILE`` does, for an edit made on purpose). They catch accidental edits,
swapped weights and damage, and make a deliberate edit a visible step; they do not prove who
wrote a file.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import warnings
import zipfile
from numbers import Integral, Real
from pathlib import Path
from typing import Any

from agents.gains import MODELS_DIR
from agents.rl.config import ALGOS
from fohflc_gym import validation as check

META_NAME = "fohflc_gym.json"  # the zip member holding a model's fohflc-gym record
META_FORMAT = 2  # 2: the record holds the policy architecture ("policy")
RECORD_DIGEST = "record_sha256"
FILE_DIGEST = "file_sha256"
WEIGHTS_DIGEST = "weights_sha256"
WEIGHTS_NAME = "policy.pth"  # the zip member holding the policy's weights (a torch state dict)
SHIPPED_RECORDS = "shipped.json"

__all__ = ["FILE_DIGEST", "META_FORMAT", "META_NAME", "RECORD_DIGEST", "SHIPPED_RECORDS",
           "WEIGHTS_DIGEST", "WEIGHTS_NAME", "check_shape", "digest", "file_digest",
           "read_shipped", "sign", "verify_model", "weights_digest", "write_meta",
           "write_shipped"]


def digest(record: dict[str, Any]) -> str:
    """Return the SHA-256 of the canonical JSON of ``record`` without its ``record_sha256`` key.

    Parameters
    ----------
    record : dict of str to Any
        A record (JSON data).

    Returns
    -------
    str
        The digest, in hexadecimal.
    """
    body = {k: v for k, v in record.items() if k != RECORD_DIGEST}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def sign(record: dict[str, Any]) -> dict[str, Any]:
    """Return a copy of ``record`` with its ``record_sha256`` (a stale one replaced).

    Parameters
    ----------
    record : dict of str to Any
        A record (JSON data).

    Returns
    -------
    dict of str to Any
        The copy, with ``record_sha256`` last.
    """
    out = {k: v for k, v in record.items() if k != RECORD_DIGEST}
    out[RECORD_DIGEST] = digest(out)
    return out


def file_digest(path: str | Path) -> str:
    """Return the SHA-256 of a file's bytes.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    str
        The digest, in hexadecimal.
    """
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def weights_digest(path: str | Path) -> str | None:
    """Return the SHA-256 of a model zip's ``policy.pth`` bytes (the weights).

    Parameters
    ----------
    path : str or Path
        The model zip.

    Returns
    -------
    str or None
        The digest, in hexadecimal; None if the zip has no ``policy.pth``.

    Raises
    ------
    ValueError
        ``path`` is not a zip file.
    """
    try:
        with zipfile.ZipFile(path) as z:
            if WEIGHTS_NAME not in z.namelist():
                return None
            return hashlib.sha256(z.read(WEIGHTS_NAME)).hexdigest()
    except (zipfile.BadZipFile, OSError) as exc:
        raise ValueError(f"{path} is not a readable model zip: {exc}") from None


def write_meta(path: str | Path, meta: dict[str, Any]) -> None:
    """Add (or replace) the fohflc-gym record inside a model zip, with its digests.

    The record gets the ``weights_sha256`` of the zip's ``policy.pth`` (if it has one) and its
    ``record_sha256`` over everything, stale ones replaced; ``format`` is `META_FORMAT` unless
    ``meta`` names its own. Every other member is copied byte for byte (an existing record
    keeps its member's date, so re-signing an unchanged record gives the same bytes).

    Parameters
    ----------
    path : str or Path
        The model zip, rewritten in place.
    meta : dict of str to Any
        The record.
    """
    path = Path(path)
    with zipfile.ZipFile(path) as z:
        entries = [(i, z.read(i.filename)) for i in z.infolist() if i.filename != META_NAME]
        old = next((i for i in z.infolist() if i.filename == META_NAME), None)
    body = {"format": META_FORMAT, **meta}
    body.pop(WEIGHTS_DIGEST, None)
    weights = next((payload for info, payload in entries if info.filename == WEIGHTS_NAME), None)
    if weights is not None:
        body[WEIGHTS_DIGEST] = hashlib.sha256(weights).hexdigest()
    info: zipfile.ZipInfo | str = META_NAME
    if old is not None:
        info = zipfile.ZipInfo(META_NAME, date_time=old.date_time)
        info.external_attr = old.external_attr
    tmp = path.with_suffix(".tmp.zip")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for entry, payload in entries:
            z.writestr(entry, payload)
        z.writestr(info, json.dumps(sign(body), indent=2), compress_type=zipfile.ZIP_DEFLATED)
    tmp.replace(path)


# -- shape -------------------------------------------------------------------------------------

def _is_real(v) -> bool:
    return isinstance(v, Real) and not isinstance(v, bool)


def _fail(where: str, key: str, what: str, value) -> None:
    raise ValueError(f"{where}: its fohflc-gym record is malformed: {key} must be {what}, got "
                     f"{value!r}")


def _real(where: str, key: str, v, *, positive: bool = False, allow_inf: bool = False) -> None:
    ok = _is_real(v) and not math.isnan(v) and (allow_inf or math.isfinite(v))
    if ok and positive:
        ok = v > 0
    if not ok:
        what = (("a number" if allow_inf else "a finite number") + (" > 0" if positive else "")
                + (" or inf" if allow_inf else ""))
        _fail(where, key, what, v)


def _reals(where: str, key: str, v) -> None:
    if not isinstance(v, list) or not all(_is_real(x) and math.isfinite(x) for x in v):
        _fail(where, key, "a list of finite numbers", v)


def _kind(where: str, key: str, v, types: tuple, what: str, optional: bool = True) -> None:
    """Refuse ``v`` unless of one of ``types`` (a bool only if ``bool`` is among them).

    None passes if ``optional``.
    """
    if v is None and optional:
        return
    if isinstance(v, types) and (bool in types or not isinstance(v, bool)):
        return
    _fail(where, key, what + (" or null" if optional else ""), v)


def check_shape(meta, where: str | Path) -> None:
    """Check that ``meta`` has the shape of a fohflc-gym record.

    Required: ``algo`` (one of `agents.rl.config.ALGOS`) and ``env_kwargs`` (a dict with
    ``control_dt`` > 0 [s]; ``torque_limit`` > 0 [N m] or inf and ``scenario`` a name, if
    given). Checked when present: ``format`` (an integer), ``env_id``, ``plant_gravity``
    (strings), ``residual`` (``base``, ``params`` of numbers, ``residual_scale`` > 0),
    ``normalize`` (``mean``, ``var``, ``epsilon``, ``clip_obs``), ``obs_asinh_scale`` (numbers),
    ``obs_asinh_in_policy`` (a bool), ``policy`` (``class``, ``observation_shape``,
    ``action_low``, ``action_high``, ``policy_kwargs``), ``hyperparams``, ``train``,
    ``trained_under``, ``repackaged`` (dicts), ``record_sha256``, ``weights_sha256`` (strings).

    Parameters
    ----------
    meta : object
        The record, as read from JSON.
    where : str or Path
        The file it came from, for the error message.

    Raises
    ------
    ValueError
        Naming the field, if ``meta`` does not have that shape.
    """
    where = str(where)
    if not isinstance(meta, dict):
        raise ValueError(f"{where}: its fohflc-gym record is malformed: it must be a JSON "
                         f"object, got {type(meta).__name__}")
    for key in ("algo", "env_kwargs"):
        if key not in meta:
            raise ValueError(f"{where}: its fohflc-gym record is malformed: it lacks {key!r}")
    if meta["algo"] not in ALGOS:
        _fail(where, "algo", f"one of {list(ALGOS)}", meta["algo"])
    env = meta["env_kwargs"]
    _kind(where, "env_kwargs", env, (dict,), "a dict", optional=False)
    if "control_dt" not in env:
        raise ValueError(f"{where}: its fohflc-gym record is malformed: env_kwargs lacks "
                         "'control_dt' (the period [s] the model was trained at)")
    _real(where, "env_kwargs.control_dt", env["control_dt"], positive=True)
    if "torque_limit" in env:
        _real(where, "env_kwargs.torque_limit", env["torque_limit"], positive=True,
              allow_inf=True)
    if "scenario" in env:
        _kind(where, "env_kwargs.scenario", env["scenario"], (str,), "a scenario name", False)
    if "format" in meta:
        _kind(where, "format", meta["format"], (Integral,), "an integer", optional=False)
    for key in ("env_id", "plant_gravity", RECORD_DIGEST, WEIGHTS_DIGEST):
        _kind(where, key, meta.get(key), (str,), "a string")
    for key in ("hyperparams", "train", "trained_under", "repackaged"):
        _kind(where, key, meta.get(key), (dict,), "a dict")
    _kind(where, "obs_asinh_in_policy", meta.get("obs_asinh_in_policy"), (bool,), "a bool")
    if meta.get("obs_asinh_scale") is not None:
        _reals(where, "obs_asinh_scale", meta["obs_asinh_scale"])
    res = meta.get("residual")
    _kind(where, "residual", res, (dict,), "a dict")
    if res:
        _kind(where, "residual.base", res.get("base"), (str,), "a controller kind", False)
        params = res.get("params")
        _kind(where, "residual.params", params, (dict,), "a dict of gains", False)
        for name, v in params.items():
            _real(where, f"residual.params.{name}", v)
        _real(where, "residual.residual_scale", res.get("residual_scale"), positive=True)
        _kind(where, "residual.options", res.get("options"), (dict,), "a dict")
    norm = meta.get("normalize")
    _kind(where, "normalize", norm, (dict,), "a dict")
    if norm:
        for key in ("mean", "var"):
            _reals(where, f"normalize.{key}", norm.get(key))
        for key in ("epsilon", "clip_obs"):
            _real(where, f"normalize.{key}", norm.get(key))
    pol = meta.get("policy")
    _kind(where, "policy", pol, (dict,), "a dict")
    if pol:
        _kind(where, "policy.class", pol.get("class"), (str,), "a class name", False)
        shape = pol.get("observation_shape")
        if not isinstance(shape, list) or not all(
                isinstance(n, Integral) and not isinstance(n, bool) and int(n) > 0 for n in shape):
            _fail(where, "policy.observation_shape", "a list of integers > 0", shape)
        for key in ("action_low", "action_high"):
            _reals(where, f"policy.{key}", pol.get(key))
        _kind(where, "policy.policy_kwargs", pol.get("policy_kwargs"), (dict,), "a dict",
              False)


# -- shipped.json ------------------------------------------------------------------------------

def _edited(message: str, trust: bool, fix: str) -> None:
    if not trust:
        raise ValueError(f"{message}. If you edited it on purpose, re-sign it ({fix}) or load "
                         "it with trust_edited_record=True (fohflc evaluate --trust-record)")
    warnings.warn(f"{message}; loaded anyway (trust_edited_record)", UserWarning, stacklevel=3)


def _read_records(path: Path) -> dict[str, Any]:
    """Read a shipped records file's JSON object, or raise a one-line ``ValueError`` naming it."""
    try:
        records = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"the shipped records {path} cannot be read as JSON: {exc}") from None
    if not isinstance(records, dict):
        raise ValueError(f"the shipped records {path} must be a JSON object {{name: entry}}, "
                         f"got {type(records).__name__}")
    return records


def read_shipped(path: str | Path | None = None, trust: bool = False) -> dict[str, dict]:
    """Read the entries of ``shipped.json``, each checked against its ``record_sha256``.

    Parameters
    ----------
    path : str or Path, optional
        The file (default: ``agents/models/shipped.json``).
    trust : bool, default False
        Warn instead of refusing an entry that does not match its digest.

    Returns
    -------
    dict of str to dict
        The entries by shipped name.

    Raises
    ------
    ValueError
        The file is missing or not JSON, not ``{name: entry}``, an entry lacks ``file``,
        ``file_sha256`` or ``record_sha256``, or (without ``trust``) does not match its
        digest.
    """
    path = Path(path) if path is not None else MODELS_DIR / SHIPPED_RECORDS
    records = _read_records(path)
    for name, entry in records.items():
        where = f"{path} [{name!r}]"
        if not isinstance(entry, dict):
            raise ValueError(f"{where}: an entry must be a JSON object, got "
                             f"{type(entry).__name__}")
        for key in ("file", FILE_DIGEST, RECORD_DIGEST):
            if not isinstance(entry.get(key), str):
                if key == RECORD_DIGEST and trust:
                    warnings.warn(f"{where} carries no {RECORD_DIGEST}; used anyway "
                                  "(trust_edited_record)", UserWarning, stacklevel=2)
                    continue
                raise ValueError(f"{where} lacks {key!r} (a string); "
                                 + ("it was written before shipped records carried digests, or "
                                    "edited: re-sign it with `python -m agents.rl.record sign "
                                    f"{path}`" if key != "file" else "which zip is it the "
                                    "record of?"))
        if Path(entry["file"]).name != entry["file"]:
            raise ValueError(f"{where}: file must name a zip beside {path.name}, got "
                             f"{entry['file']!r}")
        if RECORD_DIGEST in entry and digest(entry) != entry[RECORD_DIGEST]:
            _edited(f"{where} does not match its SHA-256 digest ({RECORD_DIGEST}): it was "
                    "edited or damaged after it was written", trust,
                    f"python -m agents.rl.record sign {path}")
    return records


def write_shipped(path: str | Path, records: dict[str, dict],
                  names: list[str] | None = None) -> dict[str, dict]:
    """Write ``shipped.json`` with each entry's digests; returns what was written.

    The one writer of the file: `agents.rl.ship` (one entry) and ``python -m agents.rl.record
    sign`` (all) use it.

    Parameters
    ----------
    path : str or Path
        The file; the zips its entries name lie beside it.
    records : dict of str to dict
        ``{name: entry}``; an entry's keys are kept as they are, in their order.
    names : list of str, optional
        The entries whose zips changed: their ``file_sha256`` is computed from the zip (all of
        them if None); the others keep theirs. Every entry's ``record_sha256`` is recomputed.

    Returns
    -------
    dict
        The entries as written, digests included.
    """
    path = Path(path)
    out = {}
    for name, entry in records.items():
        body = {k: v for k, v in entry.items() if k not in (FILE_DIGEST, RECORD_DIGEST)}
        if names is None or name in names:
            body[FILE_DIGEST] = file_digest(path.parent / str(entry["file"]))
        else:
            body[FILE_DIGEST] = entry[FILE_DIGEST]
        out[name] = sign(body)
    path.write_text(json.dumps(out, indent=2) + "\n")
    return out


# -- verification at load time -----------------------------------------------------------------

def verify_model(path: Path, meta: dict[str, Any], shipped: str | None = None,
                 trust: bool = False, records: str | Path | None = None) -> None:
    """Check a model zip's record before it is used (module docstring).

    Parameters
    ----------
    path : Path
        The zip.
    meta : dict of str to Any
        Its fohflc-gym record (``fohflc_gym.json``).
    shipped : str, optional
        The shipped name it was loaded by (``"sac"``, ...), or None for a path.
    trust : bool, default False
        ``trust_edited_record``: warn instead of refusing a record (or a shipped model) that
        does not match its digest.
    records : str or Path, optional
        The shipped records file (default: ``agents/models/shipped.json``).

    Raises
    ------
    ValueError
        The record is malformed (`check_shape`, always); without ``trust``: its
        ``record_sha256`` does not match, its ``weights_sha256`` does not match the zip's
        ``policy.pth``, or a shipped model's zip does not match the ``file_sha256`` of its
        ``shipped.json`` entry.

    Warns
    -----
    UserWarning
        A record without ``record_sha256``, or without ``weights_sha256`` (its digest does not
        cover the weights), that no shipped entry vouches for; with ``trust``, each refusal
        above.
    """
    where = str(path)
    if isinstance(meta, dict) and RECORD_DIGEST in meta and digest(meta) != meta[RECORD_DIGEST]:
        _edited(f"{where}: its fohflc-gym record does not match its SHA-256 digest "
                f"({RECORD_DIGEST}): it was edited or damaged after it was written", trust,
                f"python -m agents.rl.record sign {where}")
    check_shape(meta, where)
    if WEIGHTS_DIGEST in meta and weights_digest(path) != meta[WEIGHTS_DIGEST]:
        _edited(f"{where}: its weights ({WEIGHTS_NAME}) do not match the SHA-256 digest its "
                f"record holds ({WEIGHTS_DIGEST}): they were replaced or damaged after the "
                "record was written", trust, f"python -m agents.rl.record sign {where}")
    if shipped is not None:
        entry = read_shipped(records, trust).get(shipped)
        if entry is None:
            _edited(f"the shipped model {shipped!r} has no entry in the shipped records", trust,
                    "python -m agents.rl.ship")
        elif entry.get(FILE_DIGEST) != file_digest(path):
            _edited(f"{where} does not match the SHA-256 ({FILE_DIGEST}) its entry in "
                    f"{SHIPPED_RECORDS} records: the model or its record was edited after it "
                    "was shipped", trust, "python -m agents.rl.ship, which re-records it")
        return
    if RECORD_DIGEST in meta and (WEIGHTS_DIGEST in meta or weights_digest(path) is None):
        return
    try:
        known = {e.get(FILE_DIGEST) for e in read_shipped(records).values()}
    except ValueError:  # a damaged shipped.json does not stop loading one's own model
        known = set()
    if file_digest(path) in known:  # a copy of a shipped model, vouched for by its entry
        return
    if RECORD_DIGEST in meta:
        warnings.warn(f"{where}: its fohflc-gym record's digest does not cover its weights (no "
                      f"{WEIGHTS_DIGEST}; written before records had one): replaced weights "
                      f"cannot be detected. `python -m agents.rl.record sign {where}` adds it",
                      UserWarning, stacklevel=3)
        return
    warnings.warn(f"{where}: its fohflc-gym record carries no SHA-256 digest ({RECORD_DIGEST}; "
                  "written before records had one): it cannot be checked for edits. "
                  f"`python -m agents.rl.record sign {where}` adds one", UserWarning,
                  stacklevel=3)


def _sign_zip(path: Path) -> None:
    try:
        with zipfile.ZipFile(path) as z:
            if META_NAME not in z.namelist():
                raise ValueError(f"{path} has no fohflc-gym record ({META_NAME}) to sign: only "
                                 "a model written by fohflc train-rl (or a shipped one) has one")
            text = z.read(META_NAME)
    except (zipfile.BadZipFile, OSError) as exc:
        raise ValueError(f"{path} is not a readable zip file ({exc}); sign takes a model .zip "
                         "or a shipped.json") from None
    try:
        meta = json.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: its fohflc-gym record ({META_NAME}) is not JSON: "
                         f"{exc}") from None
    check_shape(meta, path)
    write_meta(path, meta)  # its own format kept, its digests recomputed


def _sign_shipped(path: Path) -> None:
    records = _read_records(path)
    for name, entry in records.items():
        zp = entry.get("file") if isinstance(entry, dict) else None
        if not isinstance(zp, str) or Path(zp).name != zp or not (path.parent / zp).is_file():
            raise ValueError(f"{path} [{name!r}]: an entry must be a JSON object whose file "
                             f"names a zip beside {path.name}, got "
                             f"{zp if isinstance(entry, dict) else entry!r}")
    write_shipped(path, records)


def main(argv: list[str] | None = None) -> int:
    """Run ``python -m agents.rl.record sign FILE``.

    It (re-)signs a model zip's record or a shipped records file after an edit made on
    purpose.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: the process's).

    Returns
    -------
    int
        0 when signed; 2 (a one-line error naming the file on stderr, nothing written) for a
        file that is missing, a folder, neither a ``.zip`` nor a ``.json``, unreadable, or a
        record of the wrong shape.
    """
    p = argparse.ArgumentParser(prog="python -m agents.rl.record", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("action", choices=["sign"])
    p.add_argument("file", help="a model .zip (its fohflc_gym.json record) or a shipped.json")
    a = p.parse_args(argv)
    try:
        path = check.existing_file("the file to sign", a.file)
        if path.suffix == ".zip":
            _sign_zip(path)
        elif path.suffix == ".json":
            _sign_shipped(path)
        else:
            raise ValueError(f"{path} is neither a model .zip nor a shipped records .json "
                             "(shipped.json): sign takes one of those")
    except ValueError as exc:
        print(f"{p.prog}: error: {exc}", file=sys.stderr)
        return 2
    print(f"signed {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
