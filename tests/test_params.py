"""The parameter table: validation, aliases, scene-scaled defaults."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.params import (
    BY_NAME,
    SIGMA_PER_R,
    TABLE,
    ParamError,
    Params,
    guard_band_px,
    parse_assignments,
    scene_defaults,
)


def test_every_entry_is_complete_and_its_default_valid():
    for p in TABLE:
        assert p.name and p.label and p.doc, p.name
        assert p.kind in ("uniform", "define")
        assert p.coerce(p.default) == p.default
    Params()  # the defaults form a valid set


@pytest.mark.parametrize(
    "name,value,message",
    [
        ("r", -1, r"r = -1: must be a number in \(0, 1e\+09\] \(m\)"),
        ("r", 0, r"r = 0: must be"),
        ("sigma", 3e8, r"sigma = 3e\+08: must be a number in \[0, 2.5e\+08\] \(m\)"),
        ("sigma", -0.5, r"sigma = -0.5"),
        ("k", 0.0, r"k = 0"),
        ("s", 2.5, r"must be an integer"),
        ("s", 97, r"s = 97"),
        ("beta", float("nan"), r"beta = nan"),
        ("epsilon", float("inf"), r"epsilon = inf"),
        ("lod", "maybe", r"true or false"),
        ("normals", "smooth", r"one of face, interpolated"),
        ("guard_band", True, r"guard_band = True"),
    ],
)
def test_bad_values_are_refused_with_the_range(name, value, message):
    with pytest.raises(ParamError, match=message):
        Params({name: value})


def test_unknown_name_lists_the_valid_ones():
    with pytest.raises(ParamError, match="unknown parameter 'rho'.*sigma.*epsilon"):
        Params({"rho": 1})


def test_set_parsing_and_samples_per_band_alias():
    got = parse_assignments(["sigma=2", "lod=false", "normals=interpolated", "s=9"])
    assert got == {"sigma": 2.0, "lod": False, "normals": "interpolated", "s": 9}
    p = Params({"samples_per_band": 4, "max_bands": 3})
    assert (p.s, p.max_bands, p.samples_per_band) == (12, 3, 4)
    assert Params().replace(samples_per_band=3).s == 9  # default max_bands = 3
    with pytest.raises(ParamError, match="NAME=VALUE"):
        parse_assignments(["sigma"])
    with pytest.raises(ParamError, match="max_bands = 4 > s = 3"):
        Params({"s": 3, "max_bands": 4})


def test_params_are_immutable_and_compare_by_value():
    p = Params({"sigma": 2})
    with pytest.raises(AttributeError):
        p.sigma = 3
    assert p == Params({"sigma": 2.0}) and p != Params()
    assert p.diff(Params()) == {"sigma": (2.0, SIGMA_PER_R)}


def test_scene_defaults_scale_with_the_scene():
    small, big = scene_defaults(0.1), scene_defaults(100.0)
    assert math.isclose(small["r"], 0.003) and math.isclose(big["r"], 3.0)
    # σ ∝ L and ε ∝ L²: the estimator is then invariant under scaling the scene.
    assert math.isclose(big["sigma"] / small["sigma"], 1000.0)
    assert math.isclose(big["epsilon"] / small["epsilon"], 1e6)
    Params(small), Params(big)


def test_guard_band_scales_with_height():
    p = Params()
    assert guard_band_px(p, 720) == 20
    assert guard_band_px(p, 360) == 10
    assert guard_band_px(p, 2160) == 60


finite = st.floats(allow_nan=True, allow_infinity=True)


@given(name=st.sampled_from([p.name for p in TABLE if p.type is float]), value=finite)
def test_any_float_is_accepted_exactly_when_in_range(name, value):
    p = BY_NAME[name]
    in_range = (
        math.isfinite(value)
        and (p.lo is None or (value > p.lo if p.lo_open else value >= p.lo))
        and (p.hi is None or value <= p.hi)
        and (not p.choices or value in p.choices)
    )
    if in_range:
        assert Params({name: value})[name] == value
    else:
        with pytest.raises(ParamError, match=name):
            Params({name: value})


def test_choices_and_steps_come_from_the_table():
    assert BY_NAME["ao_scale"].choices == (1.0, 0.5)
    assert BY_NAME["ao_scale"].range_text() == "one of 1, 0.5 (× resolution)"
    with pytest.raises(ParamError, match=r"ao_scale = 0.75: must be one of 1, 0.5"):
        Params({"ao_scale": 0.75})
    assert Params({"vo_samples": 4}).vo_samples == 4
    with pytest.raises(ParamError, match=r"vo_samples = 5: must be an even integer in \[2, 64\]"):
        Params({"vo_samples": 5})
