"""Every shipped example validates and plans (the README's first command runs examples/flight.yaml)."""
from pathlib import Path

import pytest

from farm import plan_spec

EXAMPLES = sorted((Path(__file__).resolve().parent.parent / "examples").glob("*.yaml"))


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_plans(path):
    spec, graph = plan_spec(path)
    assert graph.name == spec.name == path.stem
    assert Path(spec.output).parts[-2:] == ("renders", spec.name)
    assert graph.counts()["render"] >= len(spec.frames)


def test_flight_is_the_readme_example():
    spec, graph = plan_spec(EXAMPLES[0].parent / "flight.yaml")
    assert len(spec.frames) == 48 and (spec.view.rig.width, spec.view.rig.height) == (480, 270)
