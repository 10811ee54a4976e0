"""psmlab: Particle Shadow Mapping and interleaved SSAO (Bavoil & Jansen, GDC 2013), seen, tuned, measured."""
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHADER_DIR = ROOT / "shaders"
ASSET_DIR = ROOT / "assets"
SCENE_DIR = ASSET_DIR / "scenes"
PRESET_DIR = ASSET_DIR / "presets"
SCREENSHOT_DIR = ROOT / "screenshots"
DEFAULT_SCENE = SCENE_DIR / "default.toml"

__version__ = "0.1.0"
