"""Shared test fixtures: short scenarios, so a closed-loop test runs in milliseconds."""

from __future__ import annotations

import pytest

from fohflc_gym.scenarios import Scenario, get_scenario


def short_scenario(duration: float = 0.2, name: str = "nominal") -> Scenario:
    """One of the 16 scenarios cut to ``duration`` seconds (everything else unchanged)."""
    return get_scenario(name).replace(duration=duration)


@pytest.fixture
def short():
    """The factory :func:`short_scenario`: ``short(0.05)``, ``short(0.3, "dist-both")``."""
    return short_scenario
