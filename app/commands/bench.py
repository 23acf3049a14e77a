"""aostudio bench: time each pass of each algorithm on one frame, count its IO, and rerun the
talk's performance table.

    aostudio bench [SCENE] [camera options] [--size WxH] [--algo alchemy,vo,hbao]
                   [--preset FILE] [--set ...] [--repeat N] [--json]
                   [--floor] [--talk-table]

``--json`` prints one object (a contract other tools script against)::

    {"renderer": ..., "size": [W, H], "passes": {"<algo>.<pass>": {"median_ms": ...,
     "min_ms": ..., "max_ms": ..., "io_words_per_pixel": ...}}}

``io_words_per_pixel``: the mean number of 32-bit words the pass read plus wrote per output
pixel, counted from its formats and the fetches its shader does (``Pipeline.
io_words_per_pixel``; the AO passes from the samples per pixel they took). With ``--floor``
the object also has ``"floor": {"<algo>.ao" | "<algo>.filter": {"median_ms", "min_ms",
"max_ms", "floor_median_ms", "floor_min_ms", "floor_max_ms", "ratio"}}``, and with
``--talk-table`` a ``"talk_table"`` list, one row per shipped platform preset.

``--floor`` times each AO and filter pass against its IO floor, in the same run and
interleaved: the pass's FETCH_ONLY shader, which fetches the same texels in the same formats
at the same taps and writes the same targets, without the estimator's arithmetic.

``--talk-table`` renders the frame with each shipped platform preset (presets/, the talk's
1280×720 table, docs/algorithms.md §1), interleaved, and prints samples per band, bands, words
per pixel, AO time, filter width and filter time beside the talk's own figures (Crytek Sponza
on an Xbox 360, a GeForce 460 SE and a GTX 580; ours: this scene on this renderer).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

# The talk's "Performance at 1280x720" table (Crytek Sponza), by shipped preset file:
# (samples/band, bands, 32-bit words of IO per pixel, AO ms, filter width px, filter ms).
TALK_TABLE = {
    "xbox360": ("Xbox 360 (~D3D9)", 3, 1, 28, 2.3, 11, 2.0),
    "geforce460se-d3d9": ("GeForce 460 SE (D3D9)", 4, 1, 28, 0.6, 11, 1.6),
    "geforce580-high": ("GTX 580 (D3D11/GL4)", 4, 3, 40, 2.0, 13, 1.0),
    "geforce580-medium": ("GTX 580", 3, 3, 31, 1.5, 13, 1.0),
    "geforce580-low": ("GTX 580", 2, 3, 22, 1.0, 9, 0.7),
}


def parse_algos(text: str) -> tuple[str, ...]:
    from app.commands.options import UsageError
    from app.pipeline import ALGOS

    algos = tuple(a.strip() for a in text.split(",") if a.strip())
    bad = [a for a in algos if a not in ALGOS]
    if not algos:  # every command alike: leaving --algo out means every method, '' is a slip
        raise UsageError(
            f"--algo {text!r} names no method: choose from {', '.join(ALGOS)} (comma-separated), "
            "or leave --algo out for every method"
        )
    if bad:
        raise UsageError(f"--algo {text!r}: choose from {', '.join(ALGOS)} (comma-separated)")
    return tuple(dict.fromkeys(algos))


def register(sub) -> None:
    from app.algorithms import ALGOS
    from app.commands.options import add_scene_options

    every = ",".join(ALGOS)  # the registry's methods
    p = sub.add_parser("bench", help="time G-buffer, AO and filter per algorithm on one frame")
    add_scene_options(p)
    p.add_argument(
        "--algo",
        default=every,
        metavar="A,B",
        help="algorithms to time, comma-separated (default: every method, " + every + ")",
    )
    p.add_argument(
        "--repeat",
        type=int,
        default=7,
        metavar="N",
        help="timed runs after 2 warm-up frames (default 7)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--floor",
        action="store_true",
        help="also time each AO and filter pass against its fetch-only IO floor (interleaved)",
    )
    p.add_argument(
        "--talk-table",
        action="store_true",
        help="also rerun the talk's 1280x720 table with the shipped platform presets",
    )
    p.set_defaults(func=run)


def talk_presets() -> list[Path]:
    """The shipped presets that are columns of the talk's table, in the talk's order."""
    from app.presets import shipped_presets

    by_stem = {p.stem: p for p in shipped_presets()}
    return [by_stem[k] for k in TALK_TABLE if k in by_stem]


def full_lod_words(s: int) -> int:
    """alchemy.frag's words per pixel where every pixel takes all s samples: z_C, n̂, one z
    per tap, and (A, z) and spp written (app/passes/alchemy.py io_words)."""
    return 1 + 1 + s + 3


def run(args) -> int:
    from app.algorithms import PRIMARY
    from app.analysis.bench import time_floors, time_passes
    from app.commands.options import UsageError, scene_setup
    from app.gl.context import create_context
    from app.pipeline import Pipeline

    algos = parse_algos(args.algo)
    if args.repeat < 1:
        raise UsageError(f"--repeat {args.repeat}: must be >= 1")
    say = (lambda *a, **k: print(*a, file=sys.stderr, **k)) if args.json else print
    scene, camera, params = scene_setup(args, say=say)
    ctx = create_context()
    floors = table = None
    try:
        pipe = Pipeline(ctx, scene, args.size, params)
        timing = time_passes(pipe, camera, algos, repeat=args.repeat)
        io = pipe.io_words_per_pixel()
        if args.floor:
            floors = time_floors(pipe, camera, algos, repeat=args.repeat)
        if args.talk_table:
            table = talk_table(pipe, scene, camera, args, say)
        pipe.release()
    finally:
        ctx.release()
    if args.json:
        doc = timing.as_json()
        for name, entry in doc["passes"].items():
            entry["io_words_per_pixel"] = io[name]
        doc["scene"] = scene.name
        doc["repeat"] = args.repeat
        if floors is not None:
            doc["floor"] = {name: f.as_dict() for name, f in floors.items()}
        if table is not None:
            doc["talk_table"] = table
        print(json.dumps(doc))
        return 0
    print(f"{scene.name} at {args.size[0]}x{args.size[1]} on {timing.renderer}")
    print(f"timing: {timing.method}, median and min-max of {args.repeat} runs after 2 warm-ups")
    print(f"{'pass':16s} {'median ms':>10s} {'min ms':>8s} {'max ms':>8s} {'words/px':>9s}")
    for name, t in timing.passes.items():
        print(f"{name:16s} {t.median_ms:10.2f} {t.min_ms:8.2f} {t.max_ms:8.2f} {io[name]:9.2f}")
    ao = {a: timing.passes[f"{a}.ao"].median_ms for a in algos}
    first = PRIMARY.name
    if first in ao and len(ao) > 1:
        ratios = ", ".join(f"{a} {ao[a] / ao[first]:.2f}x" for a in algos if a != first)
        print(f"AO pass time relative to {PRIMARY.short} (same frame, same run): {ratios}")
    if floors is not None:
        print_floors(floors, args.repeat)
    if table is not None:
        print_talk_table(table, scene.name, args.size, timing.renderer, args.repeat)
    return 0


def print_floors(floors, repeat: int) -> None:
    print()
    print(
        "IO floor: each pass against its fetch-only shader (same texels, formats, taps and "
        f"writes; no arithmetic), interleaved, median and min-max of {repeat} runs each"
    )
    print(f"{'pass':16s} {'pass ms':>19s} {'floor ms':>19s} {'ratio':>6s}")
    for name, f in floors.items():
        r, fl = f.real, f.floor
        print(
            f"{name:16s} {r.median_ms:7.1f} ({r.min_ms:5.1f}-{r.max_ms:5.1f}) "
            f"{fl.median_ms:7.1f} ({fl.min_ms:5.1f}-{fl.max_ms:5.1f}) {f.ratio:5.2f}x"
        )


def talk_table(pipe, scene, camera, args, say) -> list[dict]:
    """One row per talk preset: its parameters (the preset over the scene and ``--set``),
    timed interleaved with the others on ``pipe``'s frame."""
    from app.algorithms import PRIMARY
    from app.analysis.bench import time_profiles
    from app.derived import samples_per_band
    from app.frontend import resolve_params

    paths = talk_presets()
    quiet = lambda *a, **k: None  # noqa: E731 - the notices were said for the main frame
    profiles = [resolve_params(scene, p, args.set, say=quiet, camera=camera) for p in paths]
    results = time_profiles(pipe, camera, profiles, repeat=args.repeat)
    me = PRIMARY.name  # the talk's presets are the primary method's (Alchemy's)
    rows = []
    for path, params, (timing, io) in zip(paths, profiles, results, strict=True):
        talk = TALK_TABLE[path.stem]
        ao, flt = timing.passes[f"{me}.ao"], timing.passes[f"{me}.filter"]
        rows.append(
            {
                "preset": path.stem,
                "platform": talk[0],
                "samples_per_band": samples_per_band(params["s"], params["max_bands"]),
                "bands": params["max_bands"],
                "io_words_per_pixel": io[f"{me}.ao"],
                "io_words_full_lod": full_lod_words(params["s"]),
                "ao_ms": ao.as_dict(),
                "filter_width": 2 * params["filter_radius"] + 1,
                "filter_ms": flt.as_dict(),
                "filter_io_words_per_pixel": io[f"{me}.filter"],
                "talk": {
                    "samples_per_band": talk[1],
                    "bands": talk[2],
                    "io_words_per_pixel": talk[3],
                    "ao_ms": talk[4],
                    "filter_width": talk[5],
                    "filter_ms": talk[6],
                },
            }
        )
    return rows


def print_talk_table(rows, scene_name, size, renderer, repeat: int) -> None:
    print()
    print(
        f"The talk's table (1280x720, Crytek Sponza) rerun: {scene_name} at "
        f"{size[0]}x{size[1]} on {renderer}, the shipped presets interleaved, median of "
        f"{repeat} frames; the talk's figure in brackets"
    )
    print(
        f"{'preset':18s} {'samples/band':>12s} {'bands':>6s} {'words/px':>12s} "
        f"{'full LOD':>8s} {'AO ms':>14s} {'filter px':>9s} {'filter ms':>14s}"
    )
    for r in rows:
        t = r["talk"]
        print(
            f"{r['preset']:18s} {r['samples_per_band']:>6d} [{t['samples_per_band']}] "
            f"{r['bands']:>3d} [{t['bands']}] "
            f"{r['io_words_per_pixel']:6.1f} [{t['io_words_per_pixel']:>2d}] "
            f"{r['io_words_full_lod']:>8d} "
            f"{r['ao_ms']['median_ms']:7.1f} [{t['ao_ms']:.1f}] "
            f"{r['filter_width']:>5d} [{t['filter_width']}] "
            f"{r['filter_ms']['median_ms']:7.1f} [{t['filter_ms']:.1f}]"
        )
    print(
        "words/px: 32-bit words read + written per pixel by the AO pass, mean over the frame "
        "(the LOD takes fewer samples far away); full LOD: every pixel at all s samples"
    )
