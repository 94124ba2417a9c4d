"""The public API's docstring examples run (numpydoc ``Examples``, checked by doctest)."""

from __future__ import annotations

import doctest

import pytest

import controller.base
import radar.base

MODULES = [radar.base, controller.base]


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_docstring_examples_run(module):
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{module.__name__} has no examples"
    assert result.failed == 0
