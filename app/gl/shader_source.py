"""GLSL source assembly as pure text: #include, defines after #version, #line bookkeeping.

- ``#include "lib/x.glsl"`` resolves relative to ``shaders/``, once per program (include-once),
  with a depth cap so a circular include is an error, not a hang.
- Defines are injected right after ``#version``. Every define a shader uses has an in-file
  default (``#ifndef NAME / #define NAME … / #endif``); an override replaces it, 0 included,
  and overriding a name the sources never mention raises (a typo would otherwise be silent).
- ``#line`` directives keep compiler messages pointing at the right file and line: each file
  gets a number (listed in :attr:`Source.files`) used as the GLSL source-string number.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from app import SHADER_DIR

MAX_INCLUDE_DEPTH = 8
_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*$')
_VERSION = re.compile(r"^\s*#\s*version\b")
_DEFINE_DEFAULT = re.compile(r"^\s*#\s*ifndef\s+(\w+)")
_UNIFORM = re.compile(r"^\s*uniform\s+\w+\s+(\w+)")


class ShaderSourceError(RuntimeError):
    pass


@dataclass
class Source:
    text: str
    files: list[str] = field(default_factory=list)  # index = #line source-string number
    overridable: set[str] = field(default_factory=set)  # names with an in-file default
    uniforms: set[str] = field(default_factory=set)  # every uniform declared

    def describe_error(self, message: str) -> str:
        """Rewrite 'N:LINE' / 'N(LINE)' file numbers in a compiler log into file names."""

        def name(m: re.Match) -> str:
            idx = int(m.group(1))
            f = self.files[idx] if idx < len(self.files) else f"#{idx}"
            return f"{f}:{m.group(2)}"

        return re.sub(r"\b(\d+)[:(](\d+)\)?", name, message)


def _format_define(value) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(value) if "." in repr(value) or "e" in repr(value) else f"{value}.0"
    return str(value)


def array_literal(values) -> str:
    """GLSL text of an array constructor, for a define that carries a table the shader indexes
    in a loop (the Gaussian weights, the VO disk, the LOD palette): ``float[](…)`` from numbers,
    ``vecN[](…)`` from rows of N numbers. The size comes from the values. (Why not a uniform
    array: llvmpipe gathers one at a loop index on every iteration; see bilateral.frag.)"""
    rows = [list(r) if hasattr(r, "__len__") else r for r in values]
    if not rows:
        raise ValueError("an empty GLSL array has no type")
    if all(not isinstance(r, list) for r in rows):
        return "float[](" + ", ".join(_format_define(float(x)) for x in rows) + ")"
    n = len(rows[0])
    if not 2 <= n <= 4 or any(not isinstance(r, list) or len(r) != n for r in rows):
        raise ValueError(f"rows of 2, 3 or 4 numbers make a vecN array; got {values!r}")
    items = ", ".join(
        f"vec{n}(" + ", ".join(_format_define(float(x)) for x in row) + ")" for row in rows
    )
    return f"vec{n}[]({items})"


def vec3_array(rows) -> str:
    """GLSL text of a ``vec3[](…)`` constructor (see :func:`array_literal`)."""
    if any(len(r) != 3 for r in rows):
        raise ValueError(f"vec3 rows need three numbers each; got {rows!r}")
    return array_literal(rows)


def load(
    entry: str,
    defines: dict | None = None,
    root: Path = SHADER_DIR,
    reader=None,
    strict: bool = True,
) -> Source:
    """Assemble ``entry`` (a path relative to ``root``) with its includes and defines.

    ``reader(path) -> str`` can be swapped for tests of the text handling alone.
    ``strict=False`` leaves the unknown-define check to the caller (a program's defines are
    checked against its vertex and fragment sources together).
    """
    read = reader or (lambda p: (root / p).read_text(encoding="utf-8"))
    src = Source(text="")
    seen: set[str] = set()
    out: list[str] = []

    def emit(path: str, depth: int) -> None:
        if depth > MAX_INCLUDE_DEPTH:
            raise ShaderSourceError(
                f"{path}: includes nested deeper than {MAX_INCLUDE_DEPTH} (circular #include?)"
            )
        try:
            lines = read(path).splitlines()
        except FileNotFoundError:
            raise ShaderSourceError(f"shader file not found: {root / path}") from None
        file_no = len(src.files)
        src.files.append(path)
        if depth > 0:
            out.append(f"#line 1 {file_no}")
        for i, line in enumerate(lines, start=1):
            m = _INCLUDE.match(line)
            if m:
                inc = m.group(1)
                if inc not in seen:
                    seen.add(inc)
                    emit(inc, depth + 1)
                    out.append(f"#line {i + 1} {file_no}")
                else:
                    out.append("")
                continue
            if _VERSION.match(line):
                if depth != 0:
                    raise ShaderSourceError(f"{path}:{i}: #version only in entry files")
                out.append(line)
                for k, v in (defines or {}).items():
                    out.append(f"#define {k} {_format_define(v)}")
                out.append(f"#line {i + 1} {file_no}")
                continue
            d = _DEFINE_DEFAULT.match(line)
            if d:
                src.overridable.add(d.group(1))
            u = _UNIFORM.match(line)
            if u:
                src.uniforms.add(u.group(1))
            out.append(line)

    seen.add(entry)
    emit(entry, 0)
    if not out or not _VERSION.match(next((x for x in out if x.strip()), "")):
        raise ShaderSourceError(f"{entry}: the first line must be #version")
    unknown = set(defines or {}) - src.overridable
    if strict and unknown:
        raise ShaderSourceError(
            f"{entry}: unknown define(s) {sorted(unknown)}; this program accepts "
            f"{sorted(src.overridable)}"
        )
    src.text = "\n".join(out) + "\n"
    return src
