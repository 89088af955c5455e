"""Moved: the comparison of classical and learned policies is `agents.evaluation`.

It needs no RL library for classical policies, so it lives beside them; this module keeps
the old import path working.
"""

from agents.evaluation import *  # noqa: F401,F403
from agents.evaluation import (  # noqa: F401  (private names some callers import)
    _policy_record,
    _slug,
)
