"""One error contract: the libraries' errors come from their errors.py, carry their field first, pickle,
are never retried, and the CLI's handler turns them into one line and exit 2."""
import pickle
import re
from pathlib import Path

import click
import numpy as np
import pytest
from click.testing import CliRunner

from farm.cli.errors import EXIT_INPUT, handle_errors
from jobs.errors import FrameCountError, FrameRangeError, SpecError
from jobs.frames import chunk_frames
from projections.camera import Camera
from projections.errors import ProjectionError, ProjectionParameterError
from projections.registry import UnknownName
from projections.rigs import Assembly, face_basis, fisheye_faces
from terrain.errors import TerrainError, TerrainParameterError
from terrain.heightfield import Heightfield

ROOT = Path(__file__).resolve().parents[2]

CASES = [
    (lambda: Camera(fov=200.0), ProjectionParameterError, "fov"),
    (lambda: Camera(width=0), ProjectionParameterError, "width"),
    (lambda: fisheye_faces(270.0, 0.0, 5), ProjectionParameterError, "faces"),
    (lambda: face_basis("q", (1, 0, 0), (0, 0, 1), (0, 1, 0)), ProjectionParameterError, "face"),
    (lambda: Assembly("mosaic"), ProjectionParameterError, "kind"),
    (lambda: Heightfield(np.zeros(3)), TerrainParameterError, "heights"),
    (lambda: Heightfield(np.zeros((3, 3)), spacing=0.0), TerrainParameterError, "spacing"),
    (lambda: Heightfield(np.zeros((3, 3)), nodata=np.zeros((2, 2))), TerrainParameterError, "nodata"),
    (lambda: chunk_frames((1, 2), 0), FrameRangeError, None),
]


@pytest.mark.parametrize("make,cls,name", CASES)
def test_library_errors_are_typed_fielded_and_not_retried(make, cls, name):
    with pytest.raises(cls) as info:
        make()
    exc = info.value
    assert isinstance(exc, ValueError)  # callers that caught the bare ValueError still do
    assert exc.retryable is False
    if name is not None:
        assert exc.name == name and str(exc).startswith(f"{name}: ")
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is cls and str(back) == str(exc)


def test_frame_count_error_pickles_with_its_fields():
    exc = FrameCountError("0-9", 10, 5)
    back = pickle.loads(pickle.dumps(exc))
    assert (back.text, back.count, back.limit, str(back)) == ("0-9", 10, 5, str(exc))


@pytest.mark.parametrize("exc", [ProjectionParameterError("fov", "too wide"), TerrainParameterError("spacing", "zero"),
                                 FrameRangeError("x", "cannot read 'x'"), ProjectionError("a projection problem"),
                                 TerrainError("a terrain problem"), SpecError("a spec problem"),
                                 UnknownName("renderer", "bultin", ("builtin", "terragen"))])
def test_the_cli_handler_catches_every_package_error(exc):
    @click.command()
    @handle_errors
    def cmd():
        raise exc

    result = CliRunner().invoke(cmd, [])
    assert result.exit_code == EXIT_INPUT
    assert result.output == f"error: {exc}\n"


MINE = ["projections/camera.py", "projections/rigs.py", "terrain/heightfield.py", "jobs/frames.py", "jobs/spec.py",
        "jobs/yamlsource.py", "jobs/errors.py"]


@pytest.mark.parametrize("path", MINE)
def test_no_bare_builtin_errors_raised(path):
    # Assembly.__getitem__ is a mapping lookup: KeyError is its contract.
    allowed = {"projections/rigs.py": ["raise KeyError(key)"]}
    text = (ROOT / path).read_text()
    found = re.findall(r"raise (?:ValueError|KeyError|TypeError)\(.*", text)
    assert [f for f in found if not any(f.startswith(a) for a in allowed.get(path, []))] == []


def test_a_closed_pipe_is_not_reported_as_an_error(tmp_path):
    # ``farm plan --json spec | head`` : the reader leaves early; no "error: Broken pipe".
    import subprocess
    import sys

    from .test_spec import GOOD

    spec = tmp_path / "long.yaml"  # megabytes of JSON: far more than a pipe holds
    spec.write_text(GOOD.replace("frames: 0-3", "frames: 0-1999").replace("frame: 3,", "frame: 1999,"))
    proc = subprocess.Popen([sys.executable, "-c", "from farm.cli import main; main()", "plan", "--json", str(spec)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout.read(10) == b'{"type": "'
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 1 and "error" not in err and "Traceback" not in err
