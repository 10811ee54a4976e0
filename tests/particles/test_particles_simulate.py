"""The GPU simulation (app/particles/simulate.py, shaders/particles/simulate.comp) against the
numpy closed form it mirrors (app.scene.ParticleSystem), read back from particles.buffer."""
from __future__ import annotations

import numpy as np
import pytest

from app.errors import SettingsError
from app.particles import closed_form
from app.particles.simulate import SIM_GROUP, read_records
from app.passes.geometry import GeometryPass
from app.scene import Emitter, ParticleSystem, scene_from_dict, scene_settings
from app.settings import MAX_PARTICLES, Settings, apply_assignments
from test_particles_closed_form import DRIFT_BOX, DRIFT_SPHERE, PLUME


def _scene(*emitters):
    return scene_from_dict({"emitters": [_table(e) for e in emitters]}, "test.toml")


def _table(e: Emitter) -> dict:
    keys = ("count", "center", "extent", "shape", "radius", "alpha", "color", "seed", "motion", "kind")
    plume = ("rise_speed", "lifetime", "spread", "path_radius", "path_speed") if e.kind == "plume" else ()
    return {k: (list(v) if isinstance(v, tuple) else v) for k in keys + plume for v in [getattr(e, k)]}


def _gpu_records(make_renderer, scene, t):
    r = make_renderer(scene, scene_settings(scene), pipeline=[GeometryPass])
    frame = r.render(t)
    assert not frame.stats["particles.cpu_evaluated"]  # nothing asked for numpy particles
    return read_records(frame["particles.buffer"], frame.particles.count), r


def _assert_matches(gpu, system, t):
    ref = system.at(t).gpu_records()
    assert gpu.shape == ref.shape
    atol = 2e-4 if t > 100 else 3e-5  # sin/cos/pow of the GPU against numpy's; float32 arguments
    np.testing.assert_allclose(gpu[:, 0:3], ref[:, 0:3], rtol=0, atol=atol)
    assert np.array_equal(gpu[:, 3:7], ref[:, 3:7])  # radius and color: copied, exact
    np.testing.assert_allclose(gpu[:, 7], ref[:, 7], rtol=0, atol=1e-6)  # alpha (the plume's fades)


@pytest.mark.parametrize("emitters", [
    (DRIFT_SPHERE,), (DRIFT_BOX,), (PLUME,), (DRIFT_SPHERE, DRIFT_BOX, PLUME),
], ids=["sphere", "box", "plume", "three"])
@pytest.mark.parametrize("t", [0.0, 3.7, 250.25])
def test_gpu_particles_are_the_numpy_closed_form(make_renderer, emitters, t):
    assert sum(e.count for e in emitters) % SIM_GROUP != 0  # a partial last work group
    scene = _scene(*emitters)
    gpu, r = _gpu_records(make_renderer, scene, t)
    _assert_matches(gpu, ParticleSystem(list(scene.emitters)), t)


@pytest.mark.parametrize("count", [0, 1, SIM_GROUP, SIM_GROUP + 1])
def test_edge_counts(make_renderer, count):
    scene = _scene(Emitter(count=count, seed=4), Emitter(count=0, seed=5), PLUME)
    gpu, r = _gpu_records(make_renderer, scene, 1.5)
    _assert_matches(gpu, ParticleSystem(list(scene.emitters)), 1.5)
    empty = _scene(Emitter(count=0))
    gpu, r = _gpu_records(make_renderer, empty, 1.5)
    assert gpu.shape == (0, 8)


def test_the_emitter_table_is_uploaded_only_when_the_emitters_change(make_renderer, default_scene, monkeypatch):
    from app.particles import simulate

    packed = []
    monkeypatch.setattr(simulate, "emitter_table", lambda em, _f=simulate.emitter_table: packed.append(1) or _f(em))
    s = scene_settings(default_scene)
    s.update({"particles.count": 3000})
    r = make_renderer(default_scene, s, pipeline=[GeometryPass])
    for t in (0.0, 0.5, 1.0):
        frame = r.render(t)
    _assert_matches(read_records(frame["particles.buffer"], 3000), r.particle_system(), 1.0)
    assert len(packed) == 1
    r.settings["particles.count"] = 3001
    frame = r.render(1.0)
    assert len(packed) == 2
    _assert_matches(read_records(frame["particles.buffer"], 3001), r.particle_system(), 1.0)


@pytest.mark.parametrize("seed", [0, 123_457, 2**31 - 1])
@pytest.mark.parametrize("stream", [0, 9])
def test_the_hash_is_bit_identical_on_the_gpu(ctx, seed, stream):
    from app.gpu.programs import ShaderLibrary
    from app.gpu.uniforms import write_uniform

    n = 5000
    lib = ShaderLibrary(ctx)
    out = ctx.buffer(reserve=n * 8)
    try:
        program = lib.compute("particles/hash_probe.comp").program
        for name, value in (("u_seed", seed), ("u_stream", stream), ("u_count", n)):
            write_uniform(program, name, value)
        out.bind_to_storage_buffer(0)
        program.run(-(-n // 64))
        ctx.memory_barrier(ctx.BUFFER_UPDATE_BARRIER_BIT)
        got = np.frombuffer(out.read(), np.uint32).reshape(n, 2)
    finally:
        out.release()
        lib.release()
    want = closed_form.particle_hash(seed, np.arange(n, dtype=np.uint32), stream)
    assert np.array_equal(got[:, 0], want)
    assert np.array_equal(got[:, 1], closed_form.unit_float(want).view(np.uint32))  # the float's bits


def test_frame_particles_are_lazy_and_count_is_free(make_renderer, default_scene):
    s = scene_settings(default_scene)
    s.update({"particles.count": 5000})
    r = make_renderer(default_scene, s, pipeline=[GeometryPass])
    frame = r.render(2.0)
    p = frame.particles
    assert p.count == 5000 and not p.evaluated
    assert p.bounds() is not None and p.evaluated  # a consumer asked
    ref = r.particle_system().at(2.0)
    assert p.position.tobytes() == ref.position.tobytes() and p.radius_runs() == ref.radius_runs()
    assert p.bounds()[0].tobytes() == ref.bounds()[0].tobytes()


def test_bad_counts_are_refused_as_the_schema_says():
    with pytest.raises(SettingsError, match=r"particles\.count.*16000001"):
        apply_assignments(Settings(), [f"particles.count={MAX_PARTICLES + 1}"])
    for ok in (0, 1, MAX_PARTICLES):
        assert apply_assignments(Settings(), [f"particles.count={ok}"])["particles.count"] == ok


def test_captures_at_100k_particles_are_byte_identical(make_renderer, default_scene):
    from conftest import small_settings

    images = []
    for _ in range(2):
        r = make_renderer(default_scene, small_settings(default_scene, **{"particles.count": 100_000, "render.size": (160, 90)}))
        r.render(4.0)
        images.append(r.read_color().tobytes())
        r.release()
    assert images[0] == images[1]


def test_the_simulate_step_is_timed_like_the_passes(make_renderer, default_scene):
    from conftest import small_settings

    r = make_renderer(default_scene, small_settings(default_scene))
    for _ in range(12):  # the timer ring is read a few frames later
        frame = r.render(0.5)
    assert "simulate" in {row["pass"] for row in r.timings()}
    assert "simulate" not in frame.stats["passes_run"]  # a renderer step, not a pass


def test_a_buffer_larger_than_one_storage_binding_is_simulated_in_chunks(ctx):
    from app.gpu.programs import ShaderLibrary
    from app.particles.simulate import RECORD_BYTES, ParticleSimulation, chunks

    assert chunks(1000, 300 * RECORD_BYTES) == [(0, 256), (256, 256), (512, 256), (768, 232)]
    assert chunks(10, 1) == [(0, 10)]  # never less than a work group
    system = ParticleSystem([DRIFT_SPHERE, PLUME])  # 1600 particles
    lib = ShaderLibrary(ctx)
    sim = ParticleSimulation(ctx, lib)
    try:
        sim.max_block_bytes = 2 * SIM_GROUP * RECORD_BYTES  # chunks of 512: the last one partial
        gpu = read_records(sim.run(system, 2.25), system.count)
    finally:
        sim.release()
        lib.release()
    _assert_matches(gpu, system, 2.25)
