"""The GPU back-to-front sort (app/particles/sort.py): strictly ordered by its key, ties by
particle index, keys as numpy float64 computes them, deterministic, for any count."""
import numpy as np
import pytest

from app.errors import GpuError
from app.particles.bounds import ParticleBounds
from app.particles.sort import GpuSort, reference_keys, reference_order
from particle_records import record_buffer, records

VIEW = np.eye(4, dtype=np.float32)
VIEW[:3, 2] = np.float32([0.3, -0.5, 0.81]) / np.linalg.norm([0.3, -0.5, 0.81])
VIEW_AXIS = VIEW[:3, 2].copy()


@pytest.fixture
def gpu_sort(ctx):
    from app.gpu.programs import ShaderLibrary

    shaders = ShaderLibrary(ctx)
    bounds, sorter = ParticleBounds(ctx, shaders), GpuSort(ctx, shaders)
    made = []

    def run(position, view_axis=VIEW_AXIS):
        data = records(position, 0.1)
        buf = record_buffer(ctx, data)
        made.append(buf)
        n = len(data)
        axes = {"u_right": np.float32([1, 0, 0]), "u_up": np.float32([0, 1, 0]), "u_forward": np.float32([0, 0, 1]),
                "u_view_axis": np.asarray(view_axis, np.float32)}
        bounds.reduce(buf, n, axes)
        sorter.sort(buf, n, bounds, view_axis)
        run.last = buf, n, bounds, view_axis
        assert ctx.error == "GL_NO_ERROR"
        order = np.frombuffer(sorter.index.read(), np.uint32)[:n].copy()
        keys = np.frombuffer(sorter.sorted_keys.read(), np.uint32)[:n].copy()
        return order, keys

    run.sorter = sorter
    yield run
    for obj in (*made, bounds, sorter, shaders):
        obj.release()


def _keys64(pos, view_axis=VIEW_AXIS):
    """16-bit keys of view depth computed in float64 from the same records."""
    depth = np.asarray(pos, np.float32).astype(np.float64) @ np.asarray(view_axis, np.float64)
    lo, hi = (depth.min(), depth.max()) if len(depth) else (0.0, 0.0)
    scale = 65535.0 / (hi - lo) if hi > lo else 0.0
    return np.floor((depth - lo) * scale), depth


def _check(order, sorted_keys, pos):
    n = len(pos)
    assert np.array_equal(np.sort(order), np.arange(n))  # a permutation
    keys = np.empty(n, np.uint32)
    keys[order] = sorted_keys  # each particle's GPU key
    # Strictly by key, ties by index: exactly numpy's lexsort of the same keys.
    assert np.array_equal(order, np.lexsort((np.arange(n), keys)))
    key64, depth = _keys64(pos)
    assert np.abs(keys - key64).max(initial=0) <= 1  # float32 rounding at a quantum's edge
    # Back to front: farther (smaller view z) first, wherever the depths differ by two quanta.
    d = depth[order]
    step = (depth.max() - depth.min()) / 65535 if n else 0
    assert (np.diff(d) > -2 * step - 1e-12).all()


@pytest.mark.parametrize("n", [0, 1, 2, 1000, (1 << 16) + 3, 100_000])
def test_sort_is_back_to_front_by_its_key_with_ties_by_index(gpu_sort, n):
    rng = np.random.default_rng(n)
    pos = (rng.normal(size=(n, 3)) * [3, 1, 2]).astype(np.float32)
    order, keys = gpu_sort(pos)
    assert len(order) == n
    _check(order, keys, pos)


def test_many_equal_keys_keep_index_order_and_match_the_numpy_reference(gpu_sort):
    rng = np.random.default_rng(5)
    n = 70_001
    # Three depths exactly representable along z: keys 0, 32767, 65535 in float32 and float64.
    pos = np.zeros((n, 3), np.float32)
    pos[:, 2] = rng.integers(0, 3, n)
    pos[:, :2] = rng.normal(size=(n, 2))  # off the view axis: no effect on the key
    view = np.eye(4, dtype=np.float32)
    order, keys = gpu_sort(pos, view_axis=view[:3, 2])
    assert np.array_equal(order, reference_order(np.ascontiguousarray(pos.T), view))
    assert np.array_equal(np.unique(keys), [0, 32767, 65535])


def _integer_depths(z: np.ndarray, rng) -> np.ndarray:
    """Positions whose view depth along z is ``z`` (integers in [0, 65535], both ends present):
    the depth range is 65535 wide, so each key is its depth exactly, on the GPU and in numpy."""
    z = np.asarray(z, np.float32).copy()
    z[:2] = [0, 65535]
    pos = np.zeros((len(z), 3), np.float32)
    pos[:, 2] = z
    pos[:, :2] = rng.normal(size=(len(z), 2))  # off the view axis: no effect on the key
    return pos


# Around the histogram and scatter passes' tile of 2048 keys (8 rounds of 256 threads).
@pytest.mark.parametrize("n", [2047, 2048, 2049, 256 * 8 * 3 + 5])
def test_counts_around_the_tile_size_match_numpys_stable_argsort(gpu_sort, n):
    rng = np.random.default_rng(n)
    pos = _integer_depths(rng.integers(0, 65536, n), rng)
    view = np.eye(4, dtype=np.float32)
    order, keys = gpu_sort(pos, view_axis=view[:3, 2])
    expected_keys = pos[:, 2].astype(np.uint16)
    assert np.array_equal(reference_keys(np.ascontiguousarray(pos.T), view), expected_keys)
    expected = np.argsort(expected_keys, kind="stable").astype(np.uint32)
    assert order.tobytes() == expected.tobytes()
    assert np.array_equal(keys, expected_keys[expected])


@pytest.mark.parametrize("n", [2048 * 5 + 77, 5000])
def test_keys_equal_in_one_digit_or_both_keep_index_order(gpu_sort, n):
    """Few distinct keys, sharing their low byte or their high byte, so every round of every tile
    holds long runs of equal digits; n=5000: all particles at one depth (a zero depth range)."""
    rng = np.random.default_rng(n)
    view = np.eye(4, dtype=np.float32)
    if n == 5000:
        pos = np.zeros((n, 3), np.float32)
        pos[:, :2] = rng.normal(size=(n, 2))
        expected_keys = np.zeros(n, np.uint16)
    else:
        pos = _integer_depths(rng.choice([0, 1, 255, 256, 257, 511, 65280, 65281, 65535], n), rng)
        expected_keys = pos[:, 2].astype(np.uint16)
    order, keys = gpu_sort(pos, view_axis=view[:3, 2])
    assert np.array_equal(reference_keys(np.ascontiguousarray(pos.T), view), expected_keys)
    expected = np.argsort(expected_keys, kind="stable").astype(np.uint32)
    assert order.tobytes() == expected.tobytes()
    assert np.array_equal(keys, expected_keys[expected])


def test_two_sorts_of_the_same_particles_are_byte_identical(gpu_sort):
    pos = (np.random.default_rng(1).normal(size=(30_000, 3))).astype(np.float32)
    pos[::3] = pos[0]  # ties
    first, _ = gpu_sort(pos)
    second, _ = gpu_sort(pos)
    assert first.tobytes() == second.tobytes()


@pytest.mark.parametrize("n, dispatches", [(3000, 7), (16384, 7), (16385, 11), (100_000, 11)])
def test_a_steady_sort_is_its_dispatches_and_barriers_and_writes_no_uniform(gpu_sort, ctx, n, dispatches):
    """The keys, then 2 radix passes of 8-bit digits, each a histogram, a scan and a scatter. The
    scan of 256 digits x ceil(n / 2048) tiles is one work group's up to 2048 entries (16384
    particles): 1 + 2 * 3 = 7 dispatches; past it three levels, 1 + 2 * 5 = 11. Each is followed
    by a barrier."""
    from app.bench.cpu_profile import gl_calls, profile_stats

    gpu_sort(np.random.default_rng(n).normal(size=(n, 3)).astype(np.float32))  # compiles, allocates
    sorter, (buf, count, bounds, view_axis) = gpu_sort.sorter, gpu_sort.last

    class _Frame:
        def render(self):
            sorter.sort(buf, count, bounds, view_axis)

    calls = gl_calls(profile_stats(_Frame(), ctx, 1)[0], 1)
    assert ctx.error == "GL_NO_ERROR"
    assert calls["ComputeShader.run"] == dispatches and calls["Context.memory_barrier"] == dispatches
    assert "Uniform.write" not in calls


def test_the_reported_memory_is_what_the_sort_holds(gpu_sort):
    gpu_sort(np.zeros((100_000, 3), np.float32))
    sorter = gpu_sort.sorter
    held = sum(b.size for b in (*sorter.keys, *sorter.indices, sorter.histogram, sorter.tile_sums))
    assert sorter.memory_bytes() == held and held >= 16 * 100_000


def test_two_frames_draw_from_byte_identical_index_buffers(make_renderer, default_scene):
    from conftest import small_settings

    r = make_renderer(default_scene, small_settings(default_scene, **{"particles.count": 5000}))
    sorter = r.pass_named("particles").sorter
    frames = []
    for _ in range(2):
        f = r.render(0.75)
        frames.append(sorter.index.read()[:4 * f.particles.count])
    assert frames[0] == frames[1]
    # And the order is the numpy reference's up to float32 rounding at a quantum's edge.
    order = np.frombuffer(frames[0], np.uint32)
    ref = reference_order(f.particles.position_axes(), f.camera.view)
    assert (order == ref).mean() > 0.99


class _Ctx:
    """Enough of a moderngl context for the sort's size check, with a small storage limit."""

    info = {"GL_MAX_SHADER_STORAGE_BLOCK_SIZE": 1 << 20}


def test_counts_over_the_gpus_storage_limit_are_refused_by_name():
    sorter = GpuSort(_Ctx(), None)
    with pytest.raises(GpuError, match=r"particles.count=300000: .* over this GPU's largest storage block \(1 MiB\)"):
        sorter.sort(None, 300_000, None, VIEW_AXIS)
