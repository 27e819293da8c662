import numpy as np
import pytest

from arlight.core import backend, libllvm


def test_variant_is_a_jit_variant_not_scalar():
    assert backend.variant() in ("llvm_ad_rgb", "cuda_ad_rgb")
    mi = backend.mitsuba()
    import drjit as dr

    values = np.linspace(0, 1, 1001, dtype=np.float32)
    np.testing.assert_allclose(dr.sum(dr.sqrt(mi.Float(values)))[0], np.sqrt(values).sum(), rtol=1e-5)


def test_info_names_the_backend():
    details = backend.info()
    assert details.variant == backend.variant() and details.threads >= 1
    if details.variant.startswith("llvm"):
        assert details.libllvm_version is None or details.libllvm_version >= libllvm.MIN_VERSION


def test_bad_backend_request_is_an_error(monkeypatch):
    monkeypatch.setenv("ARLIGHT_BACKEND", "metal")
    with pytest.raises(backend.BackendError, match="metal"):
        backend.requested()


def test_libllvm_versions_are_read_from_paths():
    assert libllvm.version_of("/usr/lib/x86_64-linux-gnu/libLLVM-19.so") == 19
    assert libllvm.version_of("/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1") == 19
    assert libllvm.version_of("/usr/lib/llvm-17/lib/libLLVM.so") == 17
    assert libllvm.version_of("/opt/homebrew/opt/llvm/lib/libLLVM.dylib") is None


def test_old_libllvm_is_never_chosen(monkeypatch, tmp_path):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    old = [tmp_path / "libLLVM-15.so", tmp_path / "libLLVM-14.so"]
    monkeypatch.setattr(libllvm, "candidates", lambda: old)
    assert libllvm.find_libllvm() is None
    monkeypatch.setattr(libllvm, "candidates", lambda: [tmp_path / "libLLVM-19.so", *old])
    assert libllvm.find_libllvm() == tmp_path / "libLLVM-19.so"


@pytest.mark.parametrize("count", [0, 1, 37])
def test_device_arrays_round_trip_any_length(count):
    """Host arrays reach the device and come back unchanged, the empty ones included (a grid
    with nothing stored compacts to no slots)."""
    from arlight.core import device_arrays

    rng = np.random.default_rng(count)
    values, slots = rng.random((count, 3)).astype(np.float32), rng.integers(0, 1 << 20, count)
    np.testing.assert_array_equal(device_arrays.host(device_arrays.vectors(values), np.float32).reshape(count, 3),
                                  values)
    np.testing.assert_array_equal(np.asarray(device_arrays.uints(slots)), slots)
    np.testing.assert_array_equal(np.asarray(device_arrays.floats(values[:, 0])), values[:, 0])


def test_frozen_functions_replay_and_leave_the_collector_as_it_was():
    """core.frozen.freeze records on the first call, replays on the next with other inputs, and
    restores the cyclic collector's state (disabled inside the call only)."""
    import gc

    from arlight.core.backend import dr, mi
    from arlight.core.frozen import freeze

    inside = []

    def double_plus(x):
        inside.append(gc.isenabled())
        return x * 2.0 + 1.0

    frozen = freeze(double_plus)
    assert list(np.asarray(frozen(mi.Float([1.0, 2.0])))) == [3.0, 5.0]
    assert list(np.asarray(frozen(mi.Float([4.0, 5.0, 6.0])))) == [9.0, 11.0, 13.0]
    assert gc.isenabled() and inside and not any(inside)
    gc.disable()
    try:
        frozen(mi.Float([1.0]))
        assert not gc.isenabled()
    finally:
        gc.enable()
    assert dr.width(frozen(mi.Float([0.0, 0.0]))) == 2
