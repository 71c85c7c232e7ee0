"""The ``reproduce`` command: the paper's Section V, every published number next to ours."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aerocomm_cli.cli import console
from aerocomm_cli.cli.app import app, reports_errors
from aerocomm_cli.errors import ReproductionError


@app.command()
@reports_errors
def reproduce(
    scenarios: Annotated[Path | None, typer.Option(
        "--scenarios", help="Folder with the paper's scenarios (default: the examples shipped with aerocomm).",
        show_default=False)] = None,
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for reproduction.md and figures/.")] = Path(
        "results"),
) -> None:
    """Solve the paper's Section V and write reproduction.md: every published number next to ours."""
    from aerocomm_cli import api
    from aerocomm_cli.cli.tables import Table, escape

    with console.live_status("solving the paper's Section V"):
        rows = api.reproduce(scenarios, output)
    table = Table(title="Faqir, Kerrigan, Gündüz (CDC 2017), Section V: paper vs aerocomm")
    for header in ("case: quantity", "paper", "aerocomm", "diff.", ""):
        table.add_column(header)
    for row in rows:
        difference = f"{row.relative_difference:+.2%}" if row.relative_difference is not None else ""
        table.add_row(escape(f"{row.case}: {row.quantity}"), escape(row.paper), escape(row.ours), difference,
                      "ok" if row.ok else "[bold red]off[/]")
    console.stdout.print(table)
    console.stdout.print(f"wrote {output / 'reproduction.md'} and {output / 'figures'}", markup=False, highlight=False)
    off = [f"{row.case}: {row.quantity}" for row in rows if not row.ok]
    if off:
        raise ReproductionError(f"outside tolerance: {'; '.join(off)}")
