"""aostudio bench: time each pass of each algorithm on one frame.

    aostudio bench [SCENE] [camera options] [--size WxH] [--algo alchemy,vo,hbao]
                   [--preset FILE] [--set ...] [--repeat N] [--json]

``--json`` prints one object (a contract other tools script against)::

    {"renderer": ..., "size": [W, H], "passes": {"<algo>.<pass>": {"median_ms": ...,
     "min_ms": ..., "max_ms": ...}}}
"""

from __future__ import annotations

import json
import sys


def parse_algos(text: str) -> tuple[str, ...]:
    from app.commands.options import UsageError
    from app.pipeline import ALGOS

    algos = tuple(a.strip() for a in text.split(",") if a.strip())
    bad = [a for a in algos if a not in ALGOS]
    if bad or not algos:
        raise UsageError(f"--algo {text!r}: choose from {', '.join(ALGOS)} (comma-separated)")
    return tuple(dict.fromkeys(algos))


def register(sub) -> None:
    from app.commands.options import add_scene_options

    p = sub.add_parser("bench", help="time G-buffer, AO and filter per algorithm on one frame")
    add_scene_options(p)
    p.add_argument(
        "--algo",
        default="alchemy,vo,hbao",
        metavar="A,B",
        help="algorithms to time, comma-separated (default alchemy,vo,hbao)",
    )
    p.add_argument(
        "--repeat",
        type=int,
        default=7,
        metavar="N",
        help="timed runs after 2 warm-up frames (default 7)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from app.analysis.bench import time_passes
    from app.commands.options import UsageError, scene_setup
    from app.gl.context import create_context
    from app.pipeline import Pipeline

    algos = parse_algos(args.algo)
    if args.repeat < 1:
        raise UsageError(f"--repeat {args.repeat}: must be >= 1")
    say = (lambda *a, **k: print(*a, file=sys.stderr, **k)) if args.json else print
    scene, camera, params = scene_setup(args, say=say)
    ctx = create_context()
    try:
        pipe = Pipeline(ctx, scene, args.size, params)
        timing = time_passes(pipe, camera, algos, repeat=args.repeat)
        pipe.release()
    finally:
        ctx.release()
    if args.json:
        doc = timing.as_json()
        doc["scene"] = scene.name
        doc["repeat"] = args.repeat
        print(json.dumps(doc))
        return 0
    print(f"{scene.name} at {args.size[0]}x{args.size[1]} on {timing.renderer}")
    print(f"timing: {timing.method}, median and min-max of {args.repeat} runs after 2 warm-ups")
    print(f"{'pass':16s} {'median ms':>10s} {'min ms':>8s} {'max ms':>8s}")
    for name, t in timing.passes.items():
        print(f"{name:16s} {t.median_ms:10.2f} {t.min_ms:8.2f} {t.max_ms:8.2f}")
    ao = {a: timing.passes[f"{a}.ao"].median_ms for a in algos}
    if "alchemy" in ao and len(ao) > 1:
        ratios = ", ".join(f"{a} {ao[a] / ao['alchemy']:.2f}x" for a in algos if a != "alchemy")
        print(f"AO pass time relative to Alchemy (same frame, same run): {ratios}")
    return 0
