"""``farm plan``: the task graph of a spec, as a table or JSON (nothing runs)."""
from __future__ import annotations

import sys

import click

from .errors import handle_errors


@click.command("plan")
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="the whole graph as JSON")
@handle_errors
def command(spec, as_json):
    """Show the tasks SPEC expands into: terrain, renders, assembly."""
    from .. import plan_spec

    job, graph = plan_spec(spec)
    if as_json:
        graph.write_json(sys.stdout)  # streamed: a 120,000-task graph in bounded memory (click's runner swaps sys.stdout)
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{graph.name}: {len(graph)} tasks ({', '.join(f'{n} {k}' for k, n in graph.counts().items())})")
    for col in ("id", "kind", "frame", "outputs", "depends on"):
        table.add_column(col)
    for t in graph:
        deps = ", ".join(t.deps) if len(t.deps) <= 3 else f"{', '.join(t.deps[:2])} … ({len(t.deps)})"
        table.add_row(t.id, t.kind, "" if t.frame is None else str(t.frame), "\n".join(t.outputs), deps)
    Console(width=160).print(table)
