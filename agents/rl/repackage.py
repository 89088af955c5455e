"""Re-package a model zip of record format 1 as a self-contained format-2 zip.

Format 1 (the shipped models before this change) applied the asinh observation map outside the
network, so plain ``PPO.load(zip)`` + ``evaluate_policy`` fed it raw observations (COF 3.1
instead of 0.023), and its record lacked the architecture, so loading meant unpickling.
Re-packaging builds a new SB3 model whose policy has the map as its features extractor
(`agents.rl.features.AsinhObs`), copies the *same* weights (and the optimiser states and
SAC's entropy coefficient), and writes a format-2 record with the architecture as data::

    python -m agents.rl.repackage agents/models/sac.zip agents/models/sac.zip --overwrite

Nothing is unpickled: the old weights come from ``policy.pth`` (``weights_only=True``).
"""

from __future__ import annotations

import argparse
import io
import shlex
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from agents.rl.config import parse_section
from agents.rl.policies import build_policy, inspect_model, policy_record, write_meta
from fohflc_gym.provenance import display_path


def _torch_member(path: Path, name: str):
    import torch

    with zipfile.ZipFile(path) as z:
        if name not in z.namelist():
            return None
        return torch.load(io.BytesIO(z.read(name)), map_location="cpu", weights_only=True)


def relative_command(cmd: str) -> str:
    """Make the training machine's absolute paths in a command relative.

    A path inside a ``runs*`` folder (``<anything>/runs_rl/sac``) becomes ``runs/sac``, any
    other absolute path its file name. Records are read on other machines, where those paths
    mean nothing.

    Parameters
    ----------
    cmd : str
        A shell command line.

    Returns
    -------
    str
        The command with its absolute paths made relative, shell-quoted.
    """
    out = []
    for tok in shlex.split(cmd):
        if tok.startswith("/"):
            parts = Path(tok).parts
            runs = [i for i, part in enumerate(parts) if part.startswith("runs")]
            tok = str(Path("runs", *parts[runs[-1] + 1:])) if runs else Path(tok).name
        out.append(tok)
    return shlex.join(out)


def repackage(src: str | Path, dst: str | Path, overwrite: bool = False) -> dict[str, Any]:
    """Write ``dst``: ``src``'s weights in a self-contained SB3 model with a format-2 record.

    The weights are checked to be the same, bit for bit, before ``dst`` is written.

    Parameters
    ----------
    src : str or Path
        A model zip with a fohflc-gym record (format 1).
    dst : str or Path
        The zip to write.
    overwrite : bool, default False
        Replace an existing ``dst``.

    Returns
    -------
    dict of str to Any
        The new record.

    Raises
    ------
    ValueError
        If ``dst`` exists without ``overwrite`` or ``src`` has no fohflc-gym record.
    RuntimeError
        If a weight changed while re-packaging.
    """
    from stable_baselines3.common.vec_env import VecEnv

    from agents.rl.policies import classical_policy
    from agents.rl.train import algo_class
    from agents.rl.vec_env import ArmVecEnv, ResidualVecEnv

    src, dst = Path(src), Path(dst)
    if dst.exists() and dst != src and not overwrite:
        raise ValueError(f"{dst} exists; pass --overwrite to replace it")
    info = inspect_model(src)
    meta = dict(info.meta or {})
    if not meta:
        raise ValueError(f"{src} has no fohflc-gym record")
    old = build_policy(info)
    hp = parse_section(info.algo, dict(meta["hyperparams"]), f"{src} record")
    env_kwargs = dict(meta["env_kwargs"])
    venv: VecEnv = ArmVecEnv(1, **env_kwargs)
    res = meta.get("residual")
    if res:
        gains = {**res["params"], "__options__": res.get("options")}
        base = classical_policy(res["base"], env_kwargs["control_dt"], gains,
                                env_kwargs["torque_limit"])
        venv = ResidualVecEnv(venv, base, float(res["residual_scale"]))
    cls = algo_class(info.algo)
    kwargs = dict(hp.algo_kwargs)
    train = dict(meta.get("train", {}))
    new = cls(hp.policy, venv, seed=int(train.get("seed", 0)), device="cpu",
              policy_kwargs=hp.sb3_policy_kwargs(), **kwargs)
    new.policy.load_state_dict(old.state_dict())
    copied = ["policy"]
    for name in ("actor.optimizer", "critic.optimizer", "policy.optimizer"):
        state = _torch_member(src, f"{name}.pth")
        owner, attr = name.split(".")
        target = getattr(getattr(new, owner, None), attr, None)
        if state is not None and target is not None:
            target.load_state_dict(state)
            copied.append(name)
    variables = _torch_member(src, "pytorch_variables.pth") or {}
    if "log_ent_coef" in variables and getattr(new, "log_ent_coef", None) is not None:
        import torch

        with torch.no_grad():
            new.log_ent_coef.copy_(variables["log_ent_coef"])
        copied.append("log_ent_coef")
    new.num_timesteps = int(train.get("num_timesteps", 0))
    tmp = dst.with_name(f".{dst.stem}.repack.zip")
    new.save(tmp)
    venv.close()
    cmd = train.get("command")
    if isinstance(cmd, str):
        train["command"] = relative_command(cmd)
    meta.update({"train": train, "obs_asinh_in_policy": meta.get("obs_asinh_scale") is not None,
                 "policy": policy_record(new, info.algo),
                 "repackaged": {"from_format": int(meta.get("format", 1)),
                                "copied": copied,
                                "command": "python -m agents.rl.repackage " + shlex.join(
                                    [display_path(src), display_path(dst)])}})
    meta.pop("format", None)
    write_meta(tmp, meta)
    for k, v in old.state_dict().items():  # the weights are the same, bit for bit
        if not np.array_equal(v.numpy(), new.policy.state_dict()[k].numpy()):
            raise RuntimeError(f"weight {k} changed while re-packaging")
    tmp.replace(dst)
    return meta


def main(argv: list[str] | None = None) -> int:
    """Run the command line (``python -m agents.rl.repackage``).

    Parameters
    ----------
    argv : list of str, optional
        The arguments; None: ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status, 0.
    """
    p = argparse.ArgumentParser(prog="python -m agents.rl.repackage", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("src")
    p.add_argument("dst")
    p.add_argument("--overwrite", action="store_true")
    a = p.parse_args(argv)
    repackage(a.src, a.dst, a.overwrite)
    print(f"wrote {a.dst}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
