"""Building and caching the compiled plant step (dsc_framework.simulation.native).

Without a compiler, with a broken source or an unwritable cache the native
engine is unavailable with a message saying why, and engine "auto" falls back
to the Python loop with one warning; nothing half-written is left. A corrupt
cache entry (truncated, scrambled, empty, another library) is detected before
it is imported in this process, removed and rebuilt. The rebuilds here use a
stand-in compiler that copies the module built once for the test run, so no test
compiles more than once.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from dsc_framework.config import Scenario, prepare, run
from dsc_framework.simulation import native

needs_compiler = pytest.mark.skipif(
    shutil.which(os.environ.get("CXX", "g++")) is None, reason="no C++ compiler (g++ or $CXX) on PATH"
)


@pytest.fixture
def fresh_native(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    """The native module's state as on a machine where nothing was built yet."""
    monkeypatch.setenv("DSC_FRAMEWORK_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(native, "_loaded", None)
    monkeypatch.setattr(native, "_failure", None)
    monkeypatch.setattr(native, "_warned", False)
    return tmp_path


def test_no_compiler_falls_back_with_one_warning(fresh_native, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CXX", "no-such-compiler-xyz")
    with pytest.raises(native.NativeUnavailable, match="no C\\+\\+ compiler: 'no-such-compiler-xyz' is not on PATH"):
        native.resolve_engine("native")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert native.resolve_engine("auto") == ("python", None)
        assert native.resolve_engine("auto") == ("python", None)
    assert [type(w.message) for w in caught] == [native.NativeUnavailableWarning]
    assert "no C++ compiler" in str(caught[0].message)
    assert not [p for p in native.module_path().parent.glob("*.so*")]  # no empty temporary module left
    p = prepare(Scenario().with_options(simulation={"duration": 0.05}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", native.NativeUnavailableWarning)
        assert run(p, "dsc").meta["engine"] == "python"


@needs_compiler
def test_compile_error_is_reported_with_its_log(fresh_native, monkeypatch: pytest.MonkeyPatch) -> None:
    broken = fresh_native / "plant_step.cpp"
    broken.write_text("#error this source is broken on purpose\n")
    monkeypatch.setattr(native, "SOURCE", broken)
    with pytest.raises(
        native.NativeUnavailable, match=r"(?s)compiling plant_step.cpp failed .*broken on purpose"
    ) as err:
        native.build(verbose=False)
    log = Path(str(err.value).split("full log: ")[1].split(")")[0])
    assert log.is_file() and "broken on purpose" in log.read_text()
    assert not native.module_path().exists()  # nothing half-written is left as the module
    assert [p.name for p in native.module_path().parent.iterdir() if p.suffix == ".so"] == []


def test_cache_key_follows_the_source(fresh_native, monkeypatch: pytest.MonkeyPatch) -> None:
    first = native.module_path()
    assert first.parent.parent == fresh_native / "cache" / "native"
    copy = fresh_native / "src"
    copy.mkdir()
    for path in native.SOURCE.parent.glob("*.[ch]pp"):
        shutil.copy(path, copy / path.name)
    monkeypatch.setattr(native, "SOURCE", copy / native.SOURCE.name)
    assert native.module_path() == first  # the same files: the same entry
    header = copy / "laws.hpp"
    header.write_text(header.read_text() + "\n// changed\n")
    second = native.module_path()
    assert second != first  # a header is part of the key
    native.SOURCE.write_text(native.SOURCE.read_text() + "\n// changed\n")
    assert native.module_path() not in (first, second)


def _foreign_library() -> bytes:
    """Another extension module's bytes (numpy's), a valid library but not ours."""
    try:
        import numpy._core._multiarray_umath as ext
    except ImportError:  # numpy < 2
        import numpy.core._multiarray_umath as ext  # type: ignore[no-redef]
    return Path(ext.__file__).read_bytes()


def _corrupt(good: bytes, how: str) -> bytes:
    if how == "truncated":
        return good[: len(good) // 2]
    if how == "scrambled":
        rng = np.random.default_rng(5)
        middle = slice(len(good) // 4, 3 * len(good) // 4)
        out = bytearray(good)
        out[middle] = rng.integers(0, 256, middle.stop - middle.start, dtype=np.uint8).tobytes()
        return bytes(out)
    if how == "empty":
        return b""
    return _foreign_library()


@pytest.fixture
def stand_in_compiler(native_module, fresh_native, monkeypatch: pytest.MonkeyPatch) -> bytes:
    """$CXX = a script that "compiles" by copying the module built for the test run; returns its bytes."""
    good = Path(native_module.__file__)
    script = fresh_native / "fake-cxx"
    copy = f'while [ $# -gt 0 ]; do if [ "$1" = "-o" ]; then cp "{good}" "$2"; exit 0; fi; shift; done; exit 1\n'
    script.write_text("#!/bin/sh\n" + copy)
    script.chmod(0o755)
    monkeypatch.setenv("CXX", str(script))
    return good.read_bytes()


@pytest.mark.parametrize(
    "how, with_checksum",
    [("truncated", True), ("scrambled", True), ("scrambled", False), ("empty", False), ("foreign", False)],
)
def test_corrupt_cache_entry_is_removed_and_rebuilt(
    stand_in_compiler: bytes, how: str, with_checksum: bool, capsys: pytest.CaptureFixture[str]
) -> None:
    good = stand_in_compiler
    path = native.module_path()
    path.parent.mkdir(parents=True)
    path.write_bytes(_corrupt(good, how))
    if with_checksum:  # the entry was good when built, then damaged
        native.checksum_path(path).write_text(hashlib.sha256(good).hexdigest() + "\n")
    assert native.build(verbose=False) == path
    assert path.read_bytes() == good
    assert native.checksum_path(path).read_text().strip() == hashlib.sha256(good).hexdigest()
    err = capsys.readouterr().err
    assert f"removed the cached module {path}" in err
    assert ("does not match its recorded SHA-256" if with_checksum else "does not import") in err


def test_corrupt_entry_without_compiler_falls_back(stand_in_compiler: bytes, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CXX", "no-such-compiler-xyz")
    path = native.module_path()
    path.parent.mkdir(parents=True)
    path.write_bytes(_corrupt(stand_in_compiler, "truncated"))
    native.checksum_path(path).write_text(hashlib.sha256(stand_in_compiler).hexdigest() + "\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert native.resolve_engine("auto") == ("python", None)
    assert [type(w.message) for w in caught] == [native.NativeUnavailableWarning]
    assert "no C++ compiler" in str(caught[0].message)
    assert not path.exists() and not native.checksum_path(path).exists()  # the bad entry is gone


def test_entry_without_checksum_is_checked_once(stand_in_compiler: bytes, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CXX", "no-such-compiler-xyz")  # a rebuild would fail: the entry itself must pass
    path = native.module_path()
    path.parent.mkdir(parents=True)
    path.write_bytes(stand_in_compiler)
    assert native.build(verbose=False) == path
    assert native.checksum_path(path).read_text().strip() == hashlib.sha256(stand_in_compiler).hexdigest()


def test_unwritable_cache_falls_back_with_one_warning(fresh_native, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = fresh_native / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("DSC_FRAMEWORK_CACHE", str(blocker / "cache"))
    with pytest.raises(native.NativeUnavailable, match=r"native module cache .* cannot be written") as err:
        native.build(verbose=False)
    assert "DSC_FRAMEWORK_CACHE" in str(err.value)
    monkeypatch.setattr(native, "_failure", None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert native.resolve_engine("auto") == ("python", None)
        assert native.resolve_engine("auto") == ("python", None)
    assert [type(w.message) for w in caught] == [native.NativeUnavailableWarning]
    assert "cannot be written" in str(caught[0].message)
