"""Scene files and particles as a deterministic function of (seed, time)."""
import numpy as np
import pytest

from app import DEFAULT_SCENE
from app.errors import SceneError
from app.scene import effective_emitters, load_scene, particles_at, scene_from_dict
from app.settings import Settings, apply_assignments


def test_default_scene_has_what_shadows_need():
    scene = load_scene(DEFAULT_SCENE)
    assert scene.boxes and scene.emitters and scene.ground_size > 0
    assert sum(e.count for e in scene.emitters) > 0


def test_particles_reproducible_bit_for_bit_and_move_with_time(default_scene):
    s = Settings()
    a = particles_at(default_scene, s, 1.25)
    b = particles_at(default_scene, s, 1.25)
    c = particles_at(default_scene, s, 2.0)
    assert a.position.tobytes() == b.position.tobytes()
    assert not np.array_equal(a.position, c.position)
    assert a.position.dtype == np.float32 and np.isfinite(a.position).all()


def test_particle_overrides(default_scene):
    s = apply_assignments(Settings(), ["particles.count=1001", "particles.alpha=0.5", "particles.radius=0.2"])
    em = effective_emitters(default_scene, s)
    assert sum(e.count for e in em) == 1001
    p = particles_at(default_scene, s, 0.0)
    assert p.count == 1001 and np.all(p.alpha == 0.5) and np.all(p.radius == np.float32(0.2))


@pytest.mark.parametrize("data, words", [
    ({"camera": {"fov": 200}}, ["[camera]", "fov", "200"]),
    ({"cammera": {}}, ["unknown key", "cammera"]),
    ({"emitters": [{"count": 10**12}]}, ["count", "1000000000000"]),
    ({"emitters": [{"count": -5}]}, ["count", "-5"]),
    ({"emitters": [{"alpha": float("nan")}]}, ["alpha", "nan"]),
    ({"emitters": [{"radius": float("inf")}]}, ["radius", "inf"]),
    ({"light": {"direction": [0, 0, 0]}}, ["direction", "not all zero"]),
    ({"boxes": [{"center": [0, 0, 0], "size": "big"}]}, ["[[boxes]] #1", "size"]),
    ({"settings": {"psm": {"resolution": 3}}}, ["[settings]", "psm.resolution"]),
    ({"emitters": {"count": 1}}, ["array of tables"]),
])
def test_scene_refusals(data, words):
    with pytest.raises(SceneError) as e:
        scene_from_dict(data, "s.toml")
    for w in words:
        assert w in str(e.value)


def test_scene_file_errors(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[camera\n")
    with pytest.raises(SceneError, match=r"s\.toml.*line 1"):
        load_scene(p)
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene(tmp_path / "nope.toml")
    with pytest.raises(SceneError, match="is a directory"):
        load_scene(tmp_path)
