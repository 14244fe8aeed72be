"""The examples in projections' docstrings run and give what they say."""
from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["projections.camera", "projections.imageio", "projections.rigs", "projections.stereo", "projections.proj",
           "projections.remap", "projections.sample", "projections.stitch"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0
