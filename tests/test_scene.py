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


# --- the per-frame update: bit-identical to the closed form, reused buffers ------------------

def _closed_form(system, t):
    """The module doc's formula in plain float32 numpy, particle-major (the form at() replaced)."""
    t = np.float32(t)
    arg = system.freq.T * t + system.phase.T
    offset = np.stack([np.sin(arg[:, 0]), np.sin(arg[:, 1]), np.cos(arg[:, 2])], axis=1)
    return system.base.T + system.amp[:, None] * (offset * np.array([1.0, 0.5, 1.0], np.float32))


@pytest.mark.parametrize("count", [0, 1, 10_240, 70_001])  # 70_001: blocks of UPDATE_BLOCK, a partial last one
def test_update_is_the_closed_form_bit_for_bit(default_scene, count):
    from app.scene import ParticleSystem

    system = ParticleSystem(effective_emitters(default_scene, apply_assignments(Settings(), [f"particles.count={count}"])))
    for t in (0.0, 1.25, 1234.5):
        for reuse in (False, True):
            p = system.at(t, reuse=reuse)
            expected = _closed_form(system, t)
            assert p.position.dtype == np.float32 and p.position.tobytes() == expected.astype(np.float32).tobytes()
            assert p.position_axes().tobytes() == np.ascontiguousarray(expected.T).tobytes()
            records = p.gpu_records()
            assert records.shape == (count, 8) and records.dtype == np.float32
            assert np.array_equal(records[:, 3], system.radius) and np.array_equal(records[:, 7], system.alpha)
            assert np.array_equal(records[:, 4:7], system.color)


def test_reuse_rewrites_the_systems_own_buffers_and_plain_calls_do_not(default_scene):
    from app.scene import ParticleSystem

    system = ParticleSystem(effective_emitters(default_scene, Settings()))
    kept = system.at(1.0)
    a = system.at(1.0, reuse=True)
    b = system.at(2.0, reuse=True)
    assert a.gpu_records() is b.gpu_records()  # no allocation per frame
    c = system.at(3.0)
    assert c.gpu_records() is not b.gpu_records()
    assert kept.position.tobytes() == system.at(1.0).position.tobytes()  # not touched by reuse


def test_bounds_by_radius_runs_equal_the_per_particle_form(default_scene):
    from app.scene import MAX_RADIUS_RUNS, Particles, ParticleSystem, radius_runs

    system = ParticleSystem(effective_emitters(default_scene, Settings()))
    assert len(system.runs) == len(default_scene.emitters) == 2  # one radius per emitter
    p = system.at(0.7)

    def per_particle(position, radius):
        r = radius[:, None].astype(np.float64)
        q = position.astype(np.float64)
        return (q - r).min(axis=0), (q + r).max(axis=0)

    for got, want in zip(p.bounds(), per_particle(p.position, p.radius)):
        assert got.dtype == np.float64 and got.tobytes() == want.tobytes()
    rng = np.random.default_rng(5)
    pos = rng.normal(size=(300, 3)).astype(np.float32)
    many = rng.uniform(0.1, 0.5, 300).astype(np.float32)  # a run per particle: the per-particle path
    assert radius_runs(many) == () and Particles(pos, many, many, pos).radius_runs() is None
    few = np.repeat(np.float32([0.2, 0.3, 0.2]), [100, 150, 50])
    assert [(a, b) for a, b, _ in radius_runs(few)] == [(0, 100), (100, 250), (250, 300)]
    assert len(radius_runs(np.repeat(np.arange(MAX_RADIUS_RUNS + 1, dtype=np.float32), 3))) == 0
    for radius in (many, few):
        for got, want in zip(Particles(pos, radius, radius, pos).bounds(), per_particle(pos, radius)):
            assert got.tobytes() == want.tobytes()


def test_effective_emitters_reads_only_the_emitter_settings(default_scene):
    """The renderer remakes its particles only when one of EMITTER_SETTINGS changes."""
    from app.scene import EMITTER_SETTINGS

    class Recording:
        def __init__(self, settings):
            self.settings, self.read = settings, set()

        def __getitem__(self, key):
            self.read.add(key)
            return self.settings[key]

    s = Recording(apply_assignments(Settings(), ["particles.count=100", "particles.radius=0.2", "particles.alpha=0.3",
                                                "particles.seed=4"]))
    effective_emitters(default_scene, s)
    assert s.read <= set(EMITTER_SETTINGS)
