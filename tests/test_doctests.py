"""The examples in gearsim's docstrings run and give what they show (``testpaths`` is
``tests``, so ``--doctest-modules`` alone would never collect them)."""

import doctest
import importlib
import importlib.util
import pkgutil

import matplotlib
import pytest

import gearsim

matplotlib.use("Agg")


def _modules():
    names = ["gearsim"]
    for info in pkgutil.walk_packages(gearsim.__path__, "gearsim."):
        if info.name.startswith("gearsim.fem") and importlib.util.find_spec("skfem") is None:
            continue  # the optional [fem] extra
        names.append(info.name)
    return names


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                             report=True, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {name} fail"


def test_examples_are_found():
    finder = doctest.DocTestFinder()
    found = {name: sum(len(t.examples) for t in finder.find(importlib.import_module(name)))
             for name in ("gearsim.mesh", "gearsim.signals", "gearsim.presets",
                          "gearsim.plotting")}
    assert all(n > 0 for n in found.values()), found
