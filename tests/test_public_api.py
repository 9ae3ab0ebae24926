"""The public API resolves: ``from vestim import *`` works, every ``__all__`` names what its module defines, and holds public names only."""

import importlib
import pkgutil
import types

import vestim


def _modules():
    for info in pkgutil.walk_packages(vestim.__path__, "vestim."):
        if info.name.endswith("__main__"):
            continue
        yield importlib.import_module(info.name)


def test_star_import_of_the_package():
    namespace: dict = {}
    exec("from vestim import *", namespace)
    assert {"Vehicle", "load_vehicle", "run_scenario", "SlidingModeObserver", "StateEstimate", "UncertaintyModel"} <= set(namespace)


def test_every_all_resolves_to_public_names():
    problems = []
    for module in [vestim, *_modules()]:
        for name in getattr(module, "__all__", ()):
            if name.startswith("_"):
                problems.append(f"{module.__name__}.{name}: private")
            elif not hasattr(module, name):
                problems.append(f"{module.__name__}.{name}: not defined")
            elif isinstance(getattr(module, name), types.ModuleType):
                problems.append(f"{module.__name__}.{name}: a module")
    assert problems == []
