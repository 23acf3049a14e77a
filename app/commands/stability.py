"""aostudio stability: run the stability matrix on a scene and write a report.

aostudio stability [SCENE] [camera options] [--size WxH] [--large WxH|none] [--algo A,B]
                   [--only TEXT ...] [--preset FILE] [--set NAME=VALUE ...] --out DIR

Writes DIR/report.md and DIR/report.html (the same table, with thumbnails from DIR/thumbs/),
DIR/overview.png (every thumbnail on one sheet, failures framed in red) and DIR/results.json.
A case whose expectation cannot apply to the scene (no geometry at the frame edge, none left
between the clip planes) is ``n/a``, with the reason, and is no failure. Exit status 0 when no
case fails, 1 when any fails or errors. A folder holding an earlier report is refused before
any work unless ``--force``, which removes the earlier run's files this run does not write
again (old thumbnails included; app/fileio.py ResultsFolder).
"""

from __future__ import annotations

import html
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from app.algorithms import ALGOS, PRIMARY, REGISTRY
from app.analysis import stability as S

DEFAULT_SIZE = (320, 180)
DEFAULT_LARGE = (4096, 4096)
VERDICT_MARK = {"pass": "pass", "n/a": "n/a", "FAIL": "**FAIL**", "error": "**error**"}
PROBLEMS = ("FAIL", "error")  # the verdicts that make the exit status 1
# What the report writes into its folder (how an earlier report is recognised).
OUTPUTS = ("report.md", "report.html", "results.json", "overview.png", "thumbs/*.png")


def register(subparsers) -> None:
    from app.commands.library import add_library_options
    from app.commands.options import (
        add_results_options,
        add_scene_options,
        parse_size,
    )

    p = subparsers.add_parser(
        "stability",
        help="run the numerical-stability matrix on a scene; write a Markdown/HTML report",
        description="Renders every case of the stability matrix (app/analysis/stability.py) "
        "for every AO algorithm: depth precision, clip planes, parameter extremes, grazing "
        "views, bad geometry, 1×1 and large targets. Checks every pixel is finite and in "
        "[0, 1] and each case's stated expectation. Exit status 1 if any case fails.",
    )
    add_scene_options(p, default_size=DEFAULT_SIZE)  # the matrix is many frames: keep it small
    p.add_argument(
        "--large",
        type=lambda t: None if t.lower() == "none" else parse_size(t),
        default=DEFAULT_LARGE,
        metavar="WxH|none",
        help="the large-target case's size (default 4096x4096; 8192x8192 takes about "
        "100 s and 6 GB per algorithm on llvmpipe; 'none' skips it)",
    )
    p.add_argument(
        "--algo",
        "--algos",  # the older spelling, kept: scripts call it so
        dest="algo",
        default=None,
        metavar="A,B",
        help="algorithms to run, comma-separated (default: every one the pipeline has); "
        "--algos is the same option",
    )
    p.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="TEXT",
        help="run only the cases whose name contains TEXT (repeatable)",
    )
    add_results_options(
        p,
        "report folder",
        "the earlier report in --out (its thumbnails and files that this run does not write "
        "again are removed)",
    )
    add_library_options(
        p,
        "the matrix",
        "DIR/<scene>/ gets each report and DIR/index.md, DIR/index.html the summary",
    )
    p.set_defaults(func=cmd_stability)


def cmd_stability(args) -> int:
    from app.commands.bench import parse_algos
    from app.commands.library import refuse_executor_without_library
    from app.commands.options import UsageError, scene_setup
    from app.fileio import ResultsFolder
    from app.gl.context import create_context, renderer_name

    algos = ALGOS if args.algo is None else parse_algos(args.algo)
    cases = [c for c in S.CASES if not args.only or any(t in c.name for t in args.only)]
    if not cases:
        raise UsageError(f"--only {args.only}: no case matches; names: {', '.join(S.BY_NAME)}")
    if args.scenes is not None:
        return cmd_stability_library(args, cases, algos)
    refuse_executor_without_library(args)
    folder = ResultsFolder(args.out, "stability", OUTPUTS, force=args.force)
    folder.check()
    scene, camera, params = scene_setup(args)
    inputs = S.Inputs(scene, camera, params, tuple(args.size), args.large or DEFAULT_LARGE)
    ctx = create_context()
    t0 = time.perf_counter()
    try:
        device = renderer_name(ctx)
        results = S.run_matrix(
            ctx, inputs, cases, algos, large=args.large is not None, progress=_progress()
        )
    finally:
        ctx.release()
    elapsed = time.perf_counter() - t0
    meta = report_meta(scene, camera, params, args, algos, device, elapsed)
    with folder.writing() as written:
        path = folder.final(write_report(folder.path, results, meta))
    folder.finish(written)
    print(f"{summary_line(results)} ({elapsed:.0f} s)")
    print(path)
    return 1 if any(r.verdict in PROBLEMS for r in results) else 0


def report_meta(scene, camera, params, args, algos, device: str, seconds: float) -> dict:
    return {
        "scene": str(scene.path or scene.name),
        "scene_name": scene.name,
        "triangles": scene.triangle_count,
        "diagonal": scene.diagonal,
        "camera": camera,
        "size": tuple(args.size),
        "large": args.large,
        "algos": algos,
        "device": device,
        "seconds": seconds,
        "params": params,
    }


# --- a scene library: one scene per task on the executor (app/batch/executor.py) -------------
LIBRARY_OUTPUTS = ("index.md", "index.html", *(f"*/{o}" for o in OUTPUTS))
SCENE_ARGS = ("camera", "look_from", "look_at", "fov", "size", "large", "preset", "set")


def matrix_task(job: tuple) -> tuple[str, tuple | None, dict]:
    """On a worker: (label, (results, meta), info) of the matrix on one scene
    (app/commands/library.py scene_task)."""
    from app.commands.library import scene_task

    label, path, fields, names, algos = job

    def work(ctx, scene, camera, params, args, _say):
        from app.gl.context import renderer_name

        cases = [S.BY_NAME[n] for n in names]
        inputs = S.Inputs(scene, camera, params, tuple(args.size), args.large or DEFAULT_LARGE)
        t0 = time.perf_counter()
        results = S.run_matrix(ctx, inputs, cases, algos, large=args.large is not None)
        seconds = time.perf_counter() - t0
        return results, report_meta(scene, camera, params, args, algos, renderer_name(ctx), seconds)

    return scene_task(label, path, fields, work)


def cmd_stability_library(args, cases, algos) -> int:
    from app.commands.library import library_scenes, run_scenes
    from app.fileio import ResultsFolder, atomic_write_text

    paths, labels = library_scenes(args)
    folder = ResultsFolder(args.out, "stability", LIBRARY_OUTPUTS, force=args.force)
    folder.check()
    fields = {k: getattr(args, k) for k in SCENE_ARGS}
    names = [c.name for c in cases]
    jobs = [(labels[p], str(p), fields, names, algos) for p in paths]
    done, where, _, _ = run_scenes(
        args, matrix_task, jobs, "stability", lambda done, _info: summary_line(done[0])
    )
    rows, bad = [], 0
    with folder.writing() as written:
        for label in (labels[p] for p in paths):
            done_here, info = done[label]
            if done_here is None:
                bad += 1
                rows.append((label, None, info["error"]))
                continue
            results, meta = done_here
            write_report(folder.path / label, results, meta)
            bad += any(r.verdict in PROBLEMS for r in results)
            rows.append((label, results, meta["seconds"]))
        md, page = _library_index(rows, args, where)
        atomic_write_text(folder.path / "index.md", md)
        atomic_write_text(folder.path / "index.html", page)
    folder.finish(written)
    print(f"{len(jobs) - bad} of {len(jobs)} scenes without a failure")
    print(args.out / "index.md")
    return 1 if bad else 0


def _library_index(rows, args, where: str) -> tuple[str, str]:
    """index.md and index.html: one line per scene, linking to its report."""
    md = [
        "# Stability matrix over a scene library",
        "",
        f"`--scenes {args.scenes}` · {args.size[0]}x{args.size[1]} · {where}",
        "",
        "| scene | checks | pass | n/a | FAIL | error | seconds |",
        "|---|---|---|---|---|---|---|",
    ]
    trs = []
    for label, results, extra in rows:
        if results is None:
            md.append(f"| {label} | — | — | — | — | setup: {extra} | — |")
            trs.append(f"<tr><td>{html.escape(label)}</td><td colspan=6>{html.escape(extra)}</td>")
            continue
        c = S.summary(results)
        cells = [len(results), c["pass"], c["n/a"], c["FAIL"], c["error"], f"{extra:.0f}"]
        md.append(f"| [{label}]({label}/report.md) | " + " | ".join(map(str, cells)) + " |")
        link = f'<a href="{html.escape(label)}/report.html">{html.escape(label)}</a>'
        trs.append(f"<tr><td>{link}</td>" + "".join(f"<td>{x}</td>" for x in cells) + "</tr>")
    page = (
        "<!doctype html><meta charset=utf-8><title>stability: library</title>"
        "<h1>Stability matrix over a scene library</h1>"
        f"<p><code>--scenes {html.escape(args.scenes)}</code> · {html.escape(where)}</p>"
        "<table border=1 cellpadding=4><tr><th>scene<th>checks<th>pass<th>n/a<th>FAIL<th>error"
        "<th>seconds</tr>" + "".join(trs) + "</table>"
    )
    return "\n".join(md) + "\n", page


def summary_line(results) -> str:
    """ "130 checks: 120 pass, 10 n/a, 0 FAIL, 0 error": n/a counted apart, never as a failure."""
    c = S.summary(results)
    return (
        f"{len(results)} checks: {c['pass']} pass, {c['n/a']} n/a, {c['FAIL']} FAIL, "
        f"{c['error']} error"
    )


def _progress():
    tty = sys.stderr.isatty()

    def show(i, n, res):
        line = f"[{i:3d}/{n}] {res.verdict:5s} {res.algo:7s} {res.case} ({res.seconds:.2f} s)"
        if tty:
            keep = i == n or res.verdict in PROBLEMS
            sys.stderr.write("\r\033[K" + line + ("\n" if keep else ""))
        else:
            sys.stderr.write(line + "\n")
        sys.stderr.flush()

    return show


# --- the report ------------------------------------------------------------------------------


def _num(x, digits=3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return f"{x:.{digits}g}"


def _value(results, case, algo):
    for r in results:
        if r.case == case and r.algo == algo:
            return r
    return None


def highlights(results) -> list[str]:
    """The talk's claims, as measured by the matrix (one line each; missing cases skipped)."""
    out = []
    me = PRIMARY.name  # the talk's claims are about its method
    b0 = _value(results, "plane d16, β = 0", me)
    b1 = _value(results, "plane d16, β = 1e-4", me)
    if b0 and b1:
        out.append(
            f"Bias slide (16-bit depth, near 0.5 m, flat plane, {PRIMARY.short}): β = 0 → "
            f"{b0.measured}; β = 1e-4 → {b1.measured}."
        )
    c = _value(results, "touching the near plane", me)
    if c:
        out.append(f"Near-plane radius clamp ({PRIMARY.short}): {c.measured}.")
    tilt = {a: _value(results, "crease, camera tilting 10°..70°", a) for a in ALGOS}
    spreads = {a: r.value for a, r in tilt.items() if r is not None and r.value is not None}
    if spreads:
        text = ", ".join(f"{a} {v:.3f}" for a, v in spreads.items())
        line = f"Consistent intensity with angle (crease mean A spread over 10°–70°): {text}"
        for rival in (a for a in spreads if REGISTRY[a].talk_rival and me in spreads):
            verdict = "holds" if spreads[me] < spreads[rival] else "does NOT hold"
            line += (
                f"; the talk's claim that {PRIMARY.short} beats {REGISTRY[rival].short} here "
                f"{verdict}"
            )
        out.append(line + ".")
    edge = {a: _value(results, "screen edge, guard band", a) for a in ALGOS}
    edge = {a: r for a, r in edge.items() if r is not None}
    if edge:
        out.append("Screen edge: " + "; ".join(f"{a}: {r.measured}" for a, r in edge.items()) + ".")
    return out


def _notice_lines(results) -> list[tuple[str, str]]:
    seen, out = set(), []
    for r in results:
        for n in r.notices:
            if n not in seen:
                seen.add(n)
                out.append((r.case, n))
    return out


def write_report(out_dir: Path, results, meta) -> Path:
    """DIR/report.md, DIR/report.html, DIR/results.json and DIR/thumbs/*.png; returns the .md
    path."""
    from app.fileio import atomic_write
    from app.views import write_png

    out_dir = Path(out_dir)
    thumbs = out_dir / "thumbs"
    thumbs.mkdir(parents=True, exist_ok=True)
    names = []
    for i, r in enumerate(results):
        name = f"thumbs/{i:03d}_{r.algo}.png"
        if r.thumb is not None:
            write_png(r.thumb, out_dir / name)
            names.append(name)
        else:
            names.append(None)
    write_png(overview(results, meta["algos"]), out_dir / "overview.png")
    md = _markdown(results, meta, names)
    atomic_write(out_dir / "report.md", lambda tmp: Path(tmp).write_text(md, encoding="utf-8"))
    page = _html(results, meta, names)
    atomic_write(out_dir / "report.html", lambda tmp: Path(tmp).write_text(page, encoding="utf-8"))
    data = [
        {k: v for k, v in vars(r).items() if k != "thumb"} | {"thumb": names[i]}
        for i, r in enumerate(results)
    ]
    text = json.dumps(data, indent=1, default=str, allow_nan=True)
    atomic_write(out_dir / "results.json", lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    return out_dir / "report.md"


def overview(results, algos, tile_h: int = 72) -> np.ndarray:
    """One picture of the whole matrix: a row per case, a column per algorithm, each tile the
    case's thumbnail with its verdict (a red frame when it failed, a grey one when n/a; "—"
    where the case does not run for that algorithm)."""
    from PIL import Image, ImageDraw

    from app.views import _font

    label_w, tile_w, pad = 260, 4 * tile_h, 4
    cases = list(dict.fromkeys(r.case for r in results))
    by = {(r.case, r.algo): r for r in results}
    head = 22
    W = label_w + len(algos) * (tile_w + pad) + pad
    H = head + len(cases) * (tile_h + pad) + pad
    img = Image.new("RGB", (W, H), (24, 24, 28))
    d = ImageDraw.Draw(img)
    font, small = _font(14), _font(11)
    for j, a in enumerate(algos):
        d.text((label_w + j * (tile_w + pad) + pad, 3), a, fill=(240, 240, 240), font=font)
    for i, case in enumerate(cases):
        y = head + i * (tile_h + pad) + pad
        d.text((6, y + 2), case, fill=(230, 230, 230), font=font)
        for j, a in enumerate(algos):
            r = by.get((case, a))
            x = label_w + j * (tile_w + pad) + pad
            if r is None:
                d.text((x + 4, y + 2), "—", fill=(110, 110, 120), font=small)
                continue
            if r.thumb is not None:
                t = Image.fromarray(r.thumb)
                scale = min(tile_w / t.width, tile_h / t.height)
                t = t.resize((max(1, int(t.width * scale)), max(1, int(t.height * scale))))
                img.paste(t, (x, y))
            if r.verdict != "pass":
                bad = r.verdict in PROBLEMS
                frame, ink = ((230, 40, 40), (255, 80, 80)) if bad else ((120, 120, 130),) * 2
                d.rectangle([x, y, x + tile_w - 1, y + tile_h - 1], outline=frame, width=3)
                d.text((x + 4, y + tile_h - 16), r.verdict, fill=ink, font=small)
    return np.asarray(img)


def _header_lines(results, meta) -> list[str]:
    cam = meta["camera"]
    bad_px = sum(r.nonfinite for r in results)
    gbad = sum(r.gbuffer_nonfinite for r in results)
    out_px = sum(r.out_of_range for r in results)
    large = "skipped" if meta["large"] is None else "{}×{}".format(*meta["large"])
    return [
        f"Scene `{meta['scene']}` ({meta['triangles']:,} triangles, diagonal "
        f"{meta['diagonal']:.4g} m); camera {cam.name or 'fit'} (near {cam.near:g} m, far "
        f"{cam.far:g} m, fov {cam.fov_y:.3g}°); targets {meta['size'][0]}×{meta['size'][1]} "
        f"(synthetic cases and the scene's) and {large} (large); algorithms "
        f"{', '.join(meta['algos'])}; {meta['device']}; {meta['seconds']:.0f} s.",
        "",
        f"**{summary_line(results)}.** NaN/Inf AO pixels: {bad_px}; NaN/Inf G-buffer values: "
        f"{gbad}; AO pixels outside [0, 1]: {out_px}.",
    ]


def _markdown(results, meta, names) -> str:
    lines = [f"# Stability report: {meta['scene_name']}", ""]
    lines += _header_lines(results, meta)
    failed = [r for r in results if r.verdict in PROBLEMS]
    if failed:
        lines += ["", "## Failures", ""]
        lines += [f"- **{r.case}** ({r.algo}): {r.measured}" for r in failed]
    skipped = [r for r in results if r.verdict == "n/a"]
    if skipped:
        lines += ["", "## Not applicable to this scene", ""]
        lines += [f"- *{r.case}* ({r.algo}): {r.measured}" for r in skipped]
    lines += ["", "## The talk's claims, measured", ""]
    lines += [f"- {h}" for h in highlights(results)]
    notes = _notice_lines(results)
    if notes:
        lines += ["", "## Notices the parameter table gave", ""]
        lines += [f"- *{case}*: {n}" for case, n in notes]
    lines += [
        "",
        "## The matrix",
        "",
        "Thumbnails: filtered A in grey (white = 1), sky pale blue, NaN/Inf magenta, out of "
        "range red; the 16-bit plane cases show the raw A at 10× contrast, 1 − 10·(1 − A), "
        "as the talk's slides over-darken. A min/max: over every frame of the case, raw and "
        "filtered, guard band "
        "included; mean: the first frame's filtered A on geometry. Plane err: max |1 − A| on "
        "frames whose only geometry is a flat plane.",
    ]
    group = None
    for r, name in zip(results, names, strict=True):
        if r.group != group:
            group = r.group
            lines += [
                "",
                f"### {group}",
                "",
                "| | Case | Algo | Verdict | A min / max / mean | NaN | Plane err | Expectation "
                "→ measured | s |",
                "|---|---|---|---|---|---|---|---|---|",
            ]
        img = f"![]({name})" if name else ""
        nan = r.nonfinite + r.gbuffer_nonfinite
        cells = [
            img,
            r.case.replace("|", "\\|"),
            r.algo,
            VERDICT_MARK.get(r.verdict, r.verdict),
            f"{_num(r.a_min)} / {_num(r.a_max)} / {_num(r.a_mean, 4)}",
            str(nan),
            _num(r.plane_error),
            f"{r.expect} → {r.measured or 'finite, in [0, 1]'}".replace("|", "\\|"),
            f"{r.seconds:.2f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


_CSS = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; margin-bottom: 1.5em; }
td, th { border: 1px solid #ccc; padding: 3px 6px; vertical-align: middle; }
th { background: #f0f0f0; text-align: left; }
td.pass { color: #176b1a; } td.FAIL, td.error { color: #fff; background: #b3261e; }
td.na { color: #666; background: #eee; }
img { display: block; image-rendering: pixelated; }
.small { color: #666; font-size: 12px; }
"""


def _html(results, meta, names) -> str:
    esc = html.escape
    body = [f"<h1>Stability report: {esc(meta['scene_name'])}</h1>"]
    header = _header_lines(results, meta)
    body += [f"<p>{esc(header[0])}</p>", f"<p><b>{esc(header[2].replace('**', ''))}</b></p>"]
    failed = [r for r in results if r.verdict in PROBLEMS]
    if failed:
        body.append("<h2>Failures</h2><ul>")
        body += [f"<li><b>{esc(r.case)}</b> ({r.algo}): {esc(r.measured)}</li>" for r in failed]
        body.append("</ul>")
    skipped = [r for r in results if r.verdict == "n/a"]
    if skipped:
        body.append("<h2>Not applicable to this scene</h2><ul>")
        body += [f"<li><i>{esc(r.case)}</i> ({r.algo}): {esc(r.measured)}</li>" for r in skipped]
        body.append("</ul>")
    body.append("<h2>The talk's claims, measured</h2><ul>")
    body += [f"<li>{esc(h)}</li>" for h in highlights(results)]
    body.append("</ul>")
    notes = _notice_lines(results)
    if notes:
        body.append("<h2>Notices the parameter table gave</h2><ul>")
        body += [f"<li><i>{esc(c)}</i>: {esc(n)}</li>" for c, n in notes]
        body.append("</ul>")
    body.append("<h2>The matrix</h2>")
    group = None
    for r, name in zip(results, names, strict=True):
        if r.group != group:
            if group is not None:
                body.append("</table>")
            group = r.group
            body.append(
                f"<h3>{esc(group)}</h3><table><tr><th></th><th>Case</th><th>Algo</th>"
                "<th>Verdict</th><th>A min / max / mean</th><th>NaN</th><th>Plane err</th>"
                "<th>Expectation → measured</th><th>s</th></tr>"
            )
        img = f'<img src="{esc(name)}">' if name else ""
        body.append(
            f"<tr><td>{img}</td><td>{esc(r.case)}</td><td>{r.algo}</td>"
            f'<td class="{r.verdict.replace("/", "")}">{r.verdict}</td>'
            f"<td>{_num(r.a_min)} / {_num(r.a_max)} / {_num(r.a_mean, 4)}</td>"
            f"<td>{r.nonfinite + r.gbuffer_nonfinite}</td><td>{_num(r.plane_error)}</td>"
            f"<td>{esc(r.expect)}<br><span class=small>{esc(r.measured)}</span></td>"
            f"<td>{r.seconds:.2f}</td></tr>"
        )
    if group is not None:
        body.append("</table>")
    return (
        "<!doctype html><html><head><meta charset=utf-8><title>Stability report</title>"
        f"<style>{_CSS}</style></head><body>" + "\n".join(body) + "</body></html>\n"
    )
