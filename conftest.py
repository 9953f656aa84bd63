"""Doctest collection: the validation modules' examples need MuJoCo (the ``mujoco``
extra, which ``make test`` installs); without it they are not collected."""

from __future__ import annotations

import importlib.util

collect_ignore_glob = ([] if importlib.util.find_spec("mujoco") is not None
                       else ["ballbot_analysis/validation/*.py"])
