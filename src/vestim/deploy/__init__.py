"""The estimators where they run: C99 generated from the kernels (``vestim export c``) and FMI co-simulation FMUs (``vestim export fmu``)."""


def exportable() -> tuple:
    """The names of the registered estimators that export (an ``export`` hook: :mod:`vestim.estimators.export_plan`)."""
    from vestim.estimators import estimators

    return tuple(estimator.name for estimator in estimators() if estimator.export is not None)
