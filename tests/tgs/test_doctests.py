"""The examples in tgs's docstrings run and give what they say."""
from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["tgs", "tgs.errors", "tgs.script", "tgs.state", "tgs.keyframes", "tgs.views", "tgs.interp", "tgs.limits",
           "tgs.options", "tgs.outputs"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0
