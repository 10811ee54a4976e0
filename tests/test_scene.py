"""Scene files and particles as a deterministic function of (seed, time)."""
import numpy as np
import pytest

from app import DEFAULT_SCENE
from app.errors import SceneError
from app.scene import effective_emitters, load_scene, particles_at, scene_from_dict
from app.settings import Settings, apply_assignments


def test_the_plume_scene_is_a_million_particles_of_one_plume():
    from app import ROOT

    scene = load_scene(ROOT / "assets" / "scenes" / "plume.toml")
    (e,) = scene.emitters
    assert e.kind == "plume" and e.count == 1_000_000 and e.path_speed != 0 and e.lifetime > 0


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
    ({"emitters": [{"kind": "fountain"}]}, ["[[emitters]] #1", "kind", "'plume'"]),
    ({"emitters": [{"rise_speed": 2.0}]}, ["[[emitters]] #1", "'rise_speed' applies to kind = \"plume\" only"]),
    ({"emitters": [{"kind": "plume", "lifetime": 0}]}, ["lifetime", "[0.01, 10000]"]),
    ({"emitters": [{"kind": "plume", "spread": -1}]}, ["spread"]),
    ({"emitters": [{"kind": "plume", "path_speed": float("nan")}]}, ["path_speed", "nan"]),
    ({"emitters": [{"count": 16_000_001}]}, ["count", "16000001"]),
    ({"emitters": [{"count": 9_000_000}, {"count": 7_000_001}]}, ["16000001 particles in all", "at most 16000000"]),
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


# --- the per-frame update: the closed form, reused buffers -------------------------------------

@pytest.mark.parametrize("count", [0, 1, 10_240, 70_001])  # 70_001: blocks of UPDATE_BLOCK, a partial last one
def test_update_is_the_closed_form(default_scene, count):
    from app.scene import ParticleSystem
    from particle_oracle import particles as oracle_particles

    emitters = effective_emitters(default_scene, apply_assignments(Settings(), [f"particles.count={count}"]))
    system = ParticleSystem(emitters)
    assert system.count == count
    for t in (0.0, 1.25, 1234.5):
        fresh = system.at(t).gpu_records().copy()
        p = system.at(t, reuse=True)
        assert p.gpu_records().tobytes() == fresh.tobytes()  # reused buffers: the same bits
        assert p.position_axes().tobytes() == np.ascontiguousarray(p.position.T).tobytes()
        idx, pos, alpha = oracle_particles(emitters, t, limit=200)
        np.testing.assert_allclose(p.position[idx], pos, rtol=0, atol=2e-4 if t > 100 else 2e-5)
        records = p.gpu_records()
        assert records.shape == (count, 8) and records.dtype == np.float32
        radius = np.concatenate([np.full(e.count, e.radius, np.float32) for e in emitters])
        assert np.array_equal(records[:, 3], radius) and np.array_equal(records[:, 7], p.alpha)
        assert np.allclose(records[idx, 7], alpha)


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
    p = system.at(0.7)
    assert len(p.radius_runs()) == len(default_scene.emitters) == 2  # one radius per emitter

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
