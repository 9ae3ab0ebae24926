"""The estimators vestim knows, by name: each estimator module registers itself here.

Every consumer (``vestim estimate``, ``run``, ``compare``, ``sweep``, ``reliability``,
``validate``, ``bench`` and the CLI's choices) iterates this registry; none of them names an
estimator.  To add an estimator, write one module in :mod:`vestim.estimators` that builds an
:class:`Estimator` and calls :func:`register`, and import it in
``vestim/estimators/__init__.py``.

Roles:

``estimator``
    A model-based estimator of vx, vy and the yaw rate: a choice of ``--observer``; run by
    every study.
``reference``
    A trivial reference every comparison shows (vx from the wheel speeds, vy = 0, open-loop
    integration): what an estimator must beat.
``baseline``
    A peer method whose settings are chosen on the fit part of a drive
    (:attr:`Estimator.tune`): scored by ``vestim validate`` only.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from typing import Callable

from vestim.checks import first_unknown
from vestim.errors import InputError
from vestim.layout import ESTIMATE_FIELDS

#: The roles an estimator may have (see the module docstring), in the order tables show them.
ROLES = ("estimator", "baseline", "reference")


@dataclass(frozen=True)
class NoOptions:
    """The options of an estimator that has none."""


@dataclass(frozen=True)
class Estimator:
    """One registered estimator: what it is called, what it takes and what it gives.

    ``batch(vehicle, times, measurements, options, initial)`` runs a whole log
    (measurement rows in the layout of :mod:`vestim.layout`) and returns an
    :class:`~vestim.estimators.base.EstimateResult`; ``options`` is of the type of
    ``defaults`` (a frozen dataclass validated on construction), ``initial`` the initial
    estimate or None (from the first sample).  ``streaming(vehicle, options, initial)`` builds the streaming form
    (``.step(sample)``), where there is one.
    """

    name: str  # what --observer takes and what tables and figures call it
    summary: str  # one line for --help and the docs
    role: str  # one of ROLES
    batch: Callable  # (vehicle, times, measurements, options, initial) -> EstimateResult
    defaults: object = NoOptions()  # its default settings (gains, noise): a frozen dataclass
    streaming: type | None = None  # (vehicle, options, initial) -> object with .step(sample)
    estimates: tuple[str, ...] = ESTIMATE_FIELDS  # the states it estimates (a reference may give only vx or vy)
    uses_friction: bool = True  # reads the friction entries of the measurement rows
    adapts_friction: bool = False  # takes friction= (a FrictionAdaptation): estimates the friction online (--friction estimate)
    tune: Callable | None = None  # baselines: (vehicle, times, measurements, score, hints) -> options chosen on a fit part
    runner: Callable | None = None  # (vehicle, options, initial[, friction]) -> .run(times, rows, arrays, next_time): a log in parts
    export: Callable | None = None  # (vehicle, options) -> ExportPlan (vestim.estimators.export_plan): for `vestim export`
    search: object = None  # a SearchSpace (vestim.estimators.search): what `vestim tune` may choose of its options (None: not tuned)
    has_uncertainty: bool = False  # its batch takes uncertainty= (an UncertaintyModel) and its result has std (vestim.estimators.uncertainty)

    def __post_init__(self):
        if self.role not in ROLES:
            raise ValueError(f"estimator role must be one of {ROLES}, got {self.role!r}")
        unknown = first_unknown(self.estimates, ESTIMATE_FIELDS)
        if unknown is not None:
            raise ValueError(f"estimator {self.name!r} estimates an unknown state {unknown!r}")

    @property
    def options_type(self) -> type:
        """The type of its options (that of :attr:`defaults`)."""
        return type(self.defaults)

    def run(self, vehicle, times, measurements, options=None, initial=None, friction=None, uncertainty=None):
        """:attr:`batch` with :attr:`defaults` where ``options`` is None; ``friction`` (a FrictionAdaptation) adapts the friction.

        ``uncertainty`` (an UncertaintyModel) is the error model of the result's ``std``, for the estimators that give one (:attr:`has_uncertainty`).
        """
        if options is not None and not isinstance(options, self.options_type):
            raise TypeError(f"{self.name} takes options of type {self.options_type.__name__}, got {type(options).__name__}")
        chosen = self.defaults if options is None else options
        extra = {"uncertainty": uncertainty} if uncertainty is not None and self.has_uncertainty else {}
        if friction is None:
            return self.batch(vehicle, times, measurements, chosen, initial, **extra)
        self.check_adapts()
        return self.batch(vehicle, times, measurements, chosen, initial, friction=friction, **extra)

    @property
    def tunable(self) -> bool:
        """`vestim tune` can tune it: it has a search space and a runner (the trials run in pieces, to be pruned)."""
        return self.search is not None and self.runner is not None

    def check_adapts(self) -> None:
        """An :class:`InputError` unless this estimator can estimate the friction (``--friction estimate``)."""
        if not self.adapts_friction:
            able = ", ".join(estimator.name for estimator in _REGISTRY.values() if estimator.adapts_friction)
            raise InputError(f"estimator '{self.name}' cannot estimate the friction (--friction estimate: {able}); use --friction known")

    def pick_options(self, *candidates):
        """The first of ``candidates`` that is this estimator's options type, else None (its defaults).

        Callers pass what their context holds (a vehicle file's tables, a scenario's gains)
        without knowing which estimator takes which.
        """
        for candidate in candidates:
            if isinstance(candidate, self.options_type) and not isinstance(candidate, NoOptions):
                return candidate
        return None


_REGISTRY: dict[str, Estimator] = {}


def register(estimator: Estimator) -> Estimator:
    """Add ``estimator`` (a name may be registered once); returns it."""
    if estimator.name in _REGISTRY:
        raise ValueError(f"an estimator named {estimator.name!r} is already registered")
    _REGISTRY[estimator.name] = estimator
    return estimator


def unregister(name: str) -> None:
    """Remove the estimator ``name`` (for tests that register their own)."""
    _REGISTRY.pop(name, None)


@contextmanager
def registered(estimator: Estimator):
    """``with registered(spec):`` the estimator is known inside the block only."""
    register(estimator)
    try:
        yield estimator
    finally:
        unregister(estimator.name)


def estimators(*roles: str) -> tuple[Estimator, ...]:
    """The registered estimators with one of ``roles`` (default: all): by role in the order given, then in registration order."""
    return tuple(estimator for role in roles or ROLES for estimator in _REGISTRY.values() if estimator.role == role)


def names(*roles: str) -> tuple[str, ...]:
    """The names of :func:`estimators` of ``roles``."""
    return tuple(estimator.name for estimator in estimators(*roles))


def get(name: str, *roles: str) -> Estimator:
    """The estimator ``name`` (of one of ``roles``, if given); an :class:`InputError` names the known ones."""
    found = _REGISTRY.get(name)
    if found is None or (roles and found.role not in roles):
        raise InputError(f"unknown estimator '{name}' (known: {', '.join(names(*roles))})")
    return found
