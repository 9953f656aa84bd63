from __future__ import annotations

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
# a test worker loads numba's code once, so even its short simulations are compiled (the
# default, short runs in numpy, is tested on its own in test_sim; the two paths agree to
# rounding, and both are tested)
os.environ.setdefault("BALLBOT_NUMBA", "always")


@pytest.fixture(scope="session")
def simbot():
    from ballbot_analysis import profiles

    return profiles.load("simbot")


@pytest.fixture(scope="session")
def ball_rider():
    from ballbot_analysis import profiles

    return profiles.load("ball_rider")


@pytest.fixture(scope="session")
def simbot_exact_cpi():
    """``simbot`` whose profile states its mouse CPIs as exact (``cpi_tolerance`` 0): the
    profile to identify with when the logs are simulated with its CPIs as the sensors'
    true ones (``cpi_true=simbot.odometry.cpi()``)."""
    from ballbot_analysis import profiles

    p = profiles.load("simbot")
    return p.model_copy(update={"odometry": p.odometry.model_copy(
        update={"cpi_tolerance": 0.0})})


@pytest.fixture(scope="session")
def simbot_params(simbot):
    from ballbot_analysis.model import PlanarParams

    return PlanarParams.from_profile(simbot)


# numpy's scalar repr (``np.float64(1.0)``) or an empty part ("damaged ()") in one of
# the project's messages is a message that does not say what it found: every error the
# suite provokes is checked as it is made
_NOT_WORDS = ("np.float64(", "np.int64(", "np.float32(", "np.int32(", "np.bool(",
              "np.str_(", " ()", "(: ", ": ;")


@pytest.fixture(autouse=True)
def _messages_in_words(monkeypatch):
    from ballbot_analysis.errors import BallbotError

    def init(self, *args):
        text = str(args[0]) if args else ""
        bad = [w for w in _NOT_WORDS if w in text]
        assert not bad, f"a message with {bad}: {text}"
        Exception.__init__(self, *args)

    monkeypatch.setattr(BallbotError, "__init__", init)
