"""The fractional-order hybrid fuzzy logic controller paper as software: fohflc-gym.

Importing the package registers its Gymnasium environments (Gymnasium 1.x has no plugin entry
point for environments):

- ``fohflc_gym/TwoLinkArm-v0``: the two-link arm with payload, disturbance and trajectory;
  also a native vector env through ``gym.make_vec(..., vectorization_mode="vector_entry_point")``;
- ``fohflc_gym/GainTuning-v0``: one step per episode, action = normalised controller gains,
  reward derived from -COF (the tuning problem as an RL task).

The public names of the core are importable from the package itself (lazily: importing
``fohflc_gym`` compiles and loads nothing)::

    from fohflc_gym import OperatorOptions, PlantParams, PAPER_PLANT, Deployment, SCENARIOS
    from fohflc_gym import evaluate_batch, ControllerObjective, get_scenario
    from fohflc_gym.evaluate import evaluate     # (fohflc_gym.evaluate is the module)

``PlantParams()`` is eq. 1 as printed (gravity on both joints); the 16 scenarios use
``PAPER_PLANT`` = ``PlantParams(gravity="joint1")`` (g22 = 0), the reading that reproduces the
paper: build a model of the scenarios' arm from ``PAPER_PLANT`` or
``get_scenario(name).plant_params()``.

One process-wide side effect: if the environment variable ``OMP_WAIT_POLICY`` is unset, importing
the package sets it to ``PASSIVE`` (numba's OpenMP threads otherwise spin between parallel
regions; on 2 vCPUs a 64-arm vector-env step took 7.7 ms instead of 0.05 ms). A value the user
set is left alone. Nothing else is changed at import.
"""

import os

# numba's OpenMP threads otherwise spin between parallel regions and, on a small machine, fight
# each other and BLAS's threads: a 64-arm vector-env step took 7.7 ms instead of 0.05 ms on
# 2 vCPUs (benchmarks/README.md). Only takes effect if set before OpenMP starts; a user's own
# setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from gymnasium.envs.registration import register, registry  # noqa: E402

__version__ = "0.1.0"

if "fohflc_gym/TwoLinkArm-v0" not in registry:
    register(
        id="fohflc_gym/TwoLinkArm-v0",
        entry_point="fohflc_gym.envs.two_link_arm:TwoLinkArmEnv",
        vector_entry_point="fohflc_gym.envs.two_link_arm_vector:TwoLinkArmVectorEnv",
    )
if "fohflc_gym/GainTuning-v0" not in registry:
    register(
        id="fohflc_gym/GainTuning-v0",
        entry_point="fohflc_gym.envs.gain_tuning:GainTuningEnv",
    )

#: Public names -> the module that owns them (PEP 562 lazy attributes).
_EXPORTS = {
    "OperatorOptions": "fohflc_gym.control.options",
    "PlantParams": "fohflc_gym.plant",
    "PAPER_PLANT": "fohflc_gym.scenarios",
    "SCENARIOS": "fohflc_gym.scenarios",
    "Scenario": "fohflc_gym.scenarios",
    "get_scenario": "fohflc_gym.scenarios",
    "Deployment": "fohflc_gym.deployment",
    "PROFILES": "fohflc_gym.deployment",
    "encoder_resolution": "fohflc_gym.deployment",
    "evaluate_batch": "fohflc_gym.evaluate",
    "ControllerObjective": "fohflc_gym.objective",
    "Policy": "fohflc_gym.policy",
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str):
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'fohflc_gym' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})
