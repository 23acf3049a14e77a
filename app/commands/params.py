"""aostudio params: every parameter of the table with its symbol, unit, range and default."""

from __future__ import annotations


def register(sub) -> None:
    sub.add_parser("params", help="list every parameter with unit, range and default").set_defaults(
        func=cmd_params
    )


def cmd_params(_args) -> int:
    from app.params import TABLE

    # Columns as wide as their widest entry: a long name (gtao_max_radius_px) or default
    # (noise_step's 137.50776405003785) shifted the rest of its row out of line.
    wn = max(len(p.name) for p in TABLE)
    ws = max(len(p.symbol) for p in TABLE)
    wl = max(len(p.label) for p in TABLE)
    wd = max(len(str(p.default)) for p in TABLE)
    for p in TABLE:
        print(
            f"{p.name:{wn}s} {p.symbol:{ws}s} {p.label:{wl}s} default {p.default!s:{wd}s} "
            f"{p.range_text()}  [{p.group}, {p.kind}]"
        )
    return 0
