from __future__ import annotations

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def simbot():
    from ballbot_analysis import profiles

    return profiles.load("simbot")


@pytest.fixture(scope="session")
def ball_rider():
    from ballbot_analysis import profiles

    return profiles.load("ball_rider")


@pytest.fixture(scope="session")
def simbot_params(simbot):
    from ballbot_analysis.model import PlanarParams

    return PlanarParams.from_profile(simbot)
