"""The LOD legend (app/views.py, and the GUI's key, which uses the same swatches) shows the
colours the LOD view shows: composite.frag sRGB-encodes the linear palette."""

from __future__ import annotations

import numpy as np

from app import views
from app.params import Params, scene_defaults
from app.passes import composite
from app.synthetic import wall_on_floor


def test_the_legend_swatches_are_the_palette_as_the_lod_view_encodes_it():
    assert views.LOD_PALETTE[0] == (89, 149, 243)  # linear (0.10, 0.30, 0.90), sRGB-encoded
    assert views.srgb_bytes((0.0, 0.5, 1.0)) == (0, 188, 255)
    assert len(views.LOD_PALETTE) == len(composite.LOD_PALETTE)


def test_every_colour_of_the_lod_view_is_a_legend_swatch(make_pipeline):
    scene, cam = wall_on_floor()
    params = Params(scene_defaults(scene.diagonal))
    pipe = make_pipeline(scene, (160, 90), params)
    pipe.render(cam)
    img = pipe.image("lod")
    colours = {tuple(int(v) for v in c) for c in np.unique(img.reshape(-1, 3), axis=0)}
    bands = set(views.LOD_PALETTE[: params.max_bands])
    assert colours - {(0, 0, 0)}, "the LOD view shows no band at all"
    assert colours <= bands | {(0, 0, 0)}, colours - bands
    # and the sheet's key draws those swatches
    keyed = views.lod_legend(img, params.samples_per_band, params.max_bands, params.lod)
    key = {tuple(int(v) for v in c) for c in keyed[img.shape[0] :].reshape(-1, 3)}
    assert bands <= key
