"""The base of the project's estimators, in the scikit-learn mould.

Configuration goes to ``__init__`` only and is stored unchanged, so ``get_params``,
``set_params`` and :func:`sklearn.base.clone` work; ``fit(data)`` learns and returns
the estimator; learned attributes end with ``_`` and are declared with
:func:`learned`, so reading one before ``fit`` raises
:class:`~ballbot_analysis.errors.NotFittedError` saying so.

>>> from sklearn.base import clone
>>> from ballbot_analysis.calibration import CpiCalibrator
>>> cal = CpiCalibrator(ref_distance_m=0.3)
>>> clone(cal).set_params(method="l1").get_params()["method"]
'l1'
>>> from ballbot_analysis.errors import NotFittedError
>>> try:
...     cal.result_
... except NotFittedError as err:
...     print(err)
CpiCalibrator is not fitted: call fit(...) before reading result_
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from typing import Any

from sklearn.base import BaseEstimator

from .errors import BallbotWarning, NotFittedError

__all__ = ["Estimator", "learned"]


class learned:
    """A learned attribute: set by ``fit``; before that, reading it is a
    :class:`NotFittedError` (a non-data descriptor: once ``fit`` has set the value on the
    instance, the instance's value is read directly)."""

    def __init__(self, doc: str = "") -> None:
        self.__doc__ = doc

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        if obj is None:
            return self
        raise NotFittedError(f"{type(obj).__name__} is not fitted: call fit(...) before "
                             f"reading {self.name}")


class Estimator(BaseEstimator):
    """Shared behaviour: the fitted check and the warnings of a fit."""

    def __sklearn_is_fitted__(self) -> bool:
        return "result_" in vars(self)

    def check_fitted(self) -> None:
        """A :class:`NotFittedError` unless ``fit`` has run."""
        if not self.__sklearn_is_fitted__():
            raise NotFittedError(f"{type(self).__name__} is not fitted: call fit(...) first")

    @staticmethod
    def _warn(messages: Iterable[str], category: type[BallbotWarning]) -> None:
        """Each of a result's recorded warnings, also raised through :mod:`warnings` (a
        notebook shows them; the CLI prints each once)."""
        for m in messages:
            warnings.warn(m, category, stacklevel=3)
