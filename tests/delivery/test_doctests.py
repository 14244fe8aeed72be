"""The examples in delivery's docstrings run and give what they say."""
from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["delivery", "delivery.codecs", "delivery.spec", "delivery.colour", "delivery.movie", "delivery.sequence",
           "delivery.verify"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0
