"""aostudio params: every parameter of the table with its symbol, unit, range and default."""

from __future__ import annotations


def register(sub) -> None:
    sub.add_parser("params", help="list every parameter with unit, range and default").set_defaults(
        func=cmd_params
    )


def cmd_params(_args) -> int:
    from app.params import TABLE

    for p in TABLE:
        print(
            f"{p.name:15s} {p.symbol:9s} {p.label:28s} default {p.default!s:8s} "
            f"{p.range_text()}  [{p.group}, {p.kind}]"
        )
    return 0
