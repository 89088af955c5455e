"""fohflc-gym: the fractional-order hybrid fuzzy logic controller paper as software.

Importing the package registers its Gymnasium environments (Gymnasium 1.x has no plugin entry
point for environments):

- ``fohflc_gym/TwoLinkArm-v0``: the two-link arm with payload, disturbance and trajectory;
  also a native vector env through ``gym.make_vec(..., vectorization_mode="vector_entry_point")``;
- ``fohflc_gym/GainTuning-v0``: one step per episode, action = normalised controller gains,
  reward derived from -COF (the tuning problem as an RL task).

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

__all__ = ["__version__"]
