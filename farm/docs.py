"""Write the job spec reference with the farm's renderers: ``python -m farm.docs docs/spec.md``."""
from __future__ import annotations

import sys

from jobs.docs import spec_reference

from .renderers import RENDERERS


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    text = spec_reference(RENDERERS)
    if argv:
        with open(argv[0], "w", encoding="utf-8") as fh:
            fh.write(text)
    else:
        sys.stdout.write(text)


if __name__ == "__main__":
    main()
