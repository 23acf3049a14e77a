"""Alchemy AO Studio: tune Alchemy screen-space ambient obscurance on real glTF scenes.

Layout (imports point one way, top to bottom): params → scene/camera → gl → passes →
pipeline → views → cli. See README.md.
"""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHADER_DIR = ROOT / "shaders"
ASSET_DIR = ROOT / "assets"
PRESET_DIR = ROOT / "presets"
DEFAULT_SCENE = ASSET_DIR / "gear_stage.glb"
# The ten licensed sample scenes the tests cover (assets/scenes/README.md says whose they are).
SAMPLE_SCENE_DIR = ASSET_DIR / "scenes"
