"""The examples in the renderers' docstrings run and give what they show."""
from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "farm.renderers", "farm.renderers.errors", "farm.renderers.request", "farm.renderers.terragen",
    "farm.renderers.builtin.accel", "farm.renderers.builtin.sunmap", "farm.renderers.builtin.sky", "farm.renderers.builtin.renderer",
    "farm.renderers.builtin.reference",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name))
    assert result.attempted > 0 and result.failed == 0
