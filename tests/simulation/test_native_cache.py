"""Building and caching the compiled plant step (dsc_framework.simulation.native).

Without a compiler, with a broken source or an unwritable cache the native
engine is unavailable with a message saying why, and engine "auto" falls back
to the Python loop with one warning; nothing half-written is left.

The cache is a trust boundary: a module is imported only if its SHA-256 is one
this installation recorded (outside the cache) when it compiled it. A corrupt
entry, or a module planted in the cache with a checksum of its own beside it,
is removed and rebuilt, and never runs, not even in a child process; a cache
folder another user could write is refused. The rebuilds here use a stand-in
compiler that copies the module built once for the test run, so no test
compiles the module more than once.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import warnings
from pathlib import Path

import numpy as np
import pytest

from dsc_framework.config import Scenario, prepare, run
from dsc_framework.errors import InputError
from dsc_framework.simulation import native

needs_compiler = pytest.mark.skipif(
    shutil.which(os.environ.get("CXX", "g++")) is None, reason="no C++ compiler (g++ or $CXX) on PATH"
)
posix_owners = pytest.mark.skipif(not hasattr(os, "getuid"), reason="no file owners and modes to check")


@pytest.fixture
def fresh_native(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    """The native module's state as on a machine where nothing was built yet
    (its cache, the per-user cache and the record of compiled modules in tmp_path)."""
    monkeypatch.setenv("DSC_FRAMEWORK_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "user-cache"))
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    monkeypatch.delenv("DSC_FRAMEWORK_BUILD_JOBS", raising=False)
    monkeypatch.setattr(native, "_loaded", None)
    monkeypatch.setattr(native, "_failure", None)
    monkeypatch.setattr(native, "_warned", False)
    monkeypatch.setattr(native, "_cache_warned", False)
    monkeypatch.setattr(native, "last_build", None)
    return tmp_path


def _record_of(path: Path) -> Path:
    """The record of compiled modules for the cache entry ``path``."""
    return native.records_dir() / path.parent.name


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


def _copy_sources(fresh_native: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    copy = fresh_native / "src"
    copy.mkdir()
    for path in native.SOURCE_DIR.glob("*.[ch]pp"):
        shutil.copy(path, copy / path.name)
    monkeypatch.setattr(native, "SOURCE_DIR", copy)
    return copy


@needs_compiler
def test_compile_error_is_reported_with_its_log(fresh_native, monkeypatch: pytest.MonkeyPatch) -> None:
    copy = _copy_sources(fresh_native, monkeypatch)
    (copy / "plant.cpp").write_text("#error this source is broken on purpose\n")
    with pytest.raises(native.NativeUnavailable, match=r"(?s)compiling plant.cpp failed .*broken on purpose") as err:
        native.build(verbose=False)
    log = Path(str(err.value).split("full log: ")[1].split(")")[0])
    assert log.is_file() and "broken on purpose" in log.read_text()
    assert not native.module_path().exists()  # nothing half-written is left as the module
    entry = native.module_path().parent
    assert [p.name for p in entry.iterdir() if p.suffix in (".so", ".o")] == []
    assert not [p for p in entry.iterdir() if p.name.startswith(".build-")]  # the objects' folder is gone
    assert not _record_of(native.module_path()).exists()  # nothing was recorded


def test_cache_key_follows_the_sources(fresh_native, monkeypatch: pytest.MonkeyPatch) -> None:
    first = native.module_path()
    assert first.parent.parent == fresh_native / "cache" / "native"
    copy = _copy_sources(fresh_native, monkeypatch)
    assert native.module_path() == first  # the same files: the same entry
    header = copy / "laws.hpp"
    header.write_text(header.read_text() + "\n// changed\n")
    second = native.module_path()
    assert second != first  # a header is part of the key
    unit = copy / "contact_plant.cpp"
    unit.write_text(unit.read_text() + "\n// changed\n")
    assert native.module_path() not in (first, second)  # so is every unit


def test_every_unit_is_a_source_and_every_source_is_used() -> None:
    cpp = {p.stem for p in native.SOURCE_DIR.glob("*.cpp")}
    assert set(native.UNITS) == cpp
    assert len(set(native.UNITS)) == len(native.UNITS)
    assert set(native._MEMORY_BOUND_UNITS) <= set(native.UNITS)


def test_no_unit_includes_the_inline_regressor() -> None:
    # Pinocchio's regressor.hpp defines the regressor inline: a unit including it would
    # re-instantiate it (50 s of the loop unit's compile); torque_regressor.hpp declares it.
    for path in native.SOURCE_DIR.iterdir():
        if path.suffix in (".cpp", ".hpp"):
            includes = [line for line in path.read_text().splitlines() if line.lstrip().startswith("#include")]
            assert not [line for line in includes if re.search(r"algorithm/regressor\.h", line)], path.name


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
    """$CXX = a script that "compiles" (each unit, and the link) by copying the module built
    for the test run; returns its bytes."""
    good = Path(native_module.__file__)
    script = fresh_native / "fake-cxx"
    copy = f'while [ $# -gt 0 ]; do if [ "$1" = "-o" ]; then cp "{good}" "$2"; exit 0; fi; shift; done; exit 1\n'
    script.write_text("#!/bin/sh\n" + copy)
    script.chmod(0o755)
    monkeypatch.setenv("CXX", str(script))
    return good.read_bytes()


def _put(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    path.write_bytes(data)


@pytest.mark.parametrize(
    "how, recorded",
    [("truncated", True), ("scrambled", True), ("scrambled", False), ("empty", False), ("foreign", False)],
)
def test_corrupt_cache_entry_is_removed_and_rebuilt(
    stand_in_compiler: bytes, how: str, recorded: bool, capsys: pytest.CaptureFixture[str]
) -> None:
    good = stand_in_compiler
    path = native.module_path()
    _put(path, _corrupt(good, how))
    if recorded:  # the entry was good when built here, then damaged
        _put(_record_of(path), (hashlib.sha256(good).hexdigest() + "\n").encode())
    assert native.build(verbose=False) == path
    assert path.read_bytes() == good
    assert hashlib.sha256(good).hexdigest() in _record_of(path).read_text().split()
    err = capsys.readouterr().err
    assert f"removed the cached module {path}" in err
    assert ("SHA-256 is not one this installation recorded" if recorded else "no record of compiling it") in err


def test_a_build_records_the_modules_digest_outside_the_cache(stand_in_compiler: bytes) -> None:
    path = native.build(verbose=False)
    record = _record_of(path)
    assert record.read_text().split() == [hashlib.sha256(stand_in_compiler).hexdigest()]
    assert native.cache_dir() not in record.parents
    for folder in (native.records_dir(), native.records_dir().parent, path.parent, path.parent.parent):
        assert oct(folder.stat().st_mode & 0o777) == oct(0o700)  # created private
    report = native.last_build
    assert report is not None and report.module == str(path)
    assert sorted(u.name for u in report.units) == sorted([*native.UNITS, "link"])
    assert json.loads((path.parent / "build.json").read_text())["module"] == str(path)
    assert native.build(verbose=False) == path and native.last_build is report  # recorded: not rebuilt


# ---------------------------------------------------------------- a module planted in the cache
_PLANTED = r"""
#include <Python.h>
#include <stdio.h>
#include <stdlib.h>

/* Runs when the library is loaded (before any init function): leaves a file. */
__attribute__((constructor)) static void dsc_planted_ran(void) {
  const char *where = getenv("DSC_PLANTED_MARKER");
  FILE *f = where ? fopen(where, "a") : NULL;
  if (f) {
    fputs("ran\n", f);
    fclose(f);
  }
}

static struct PyModuleDef planted = {PyModuleDef_HEAD_INIT, "_dsc_native", NULL, -1, NULL};
extern "C" PyObject *PyInit__dsc_native(void) { return PyModule_Create(&planted); }
"""


@pytest.fixture(scope="session")
def planted_library(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """An extension module named like ours that leaves a file ($DSC_PLANTED_MARKER) when it is loaded."""
    cxx = shutil.which("g++")
    if cxx is None:
        pytest.skip("no g++ to build the planted module with")
    folder = tmp_path_factory.mktemp("planted")
    (folder / "planted.cpp").write_text(_PLANTED)
    out = folder / f"_dsc_native{sysconfig.get_config_var('EXT_SUFFIX') or '.so'}"
    include = sysconfig.get_paths()["include"]
    subprocess.run(
        [cxx, "-shared", "-fPIC", f"-I{include}", str(folder / "planted.cpp"), "-o", str(out)],
        check=True,
        capture_output=True,
    )
    # It does run when imported (so that its file's absence below means it was never loaded).
    marker = folder / "imported"
    code = (
        "import importlib.util as u, sys\nu.module_from_spec(u.spec_from_file_location('_dsc_native', sys.argv[1]))\n"
    )
    env = {**os.environ, "DSC_PLANTED_MARKER": str(marker)}
    subprocess.run([sys.executable, "-c", code, str(out)], check=True, env=env, timeout=120)
    assert marker.read_text() == "ran\n"
    return out.read_bytes()


def _plant(path: Path, library: bytes) -> None:
    """The planted module in the cache entry, with the checksums a cache-side check could trust beside it."""
    _put(path, library)
    digest = hashlib.sha256(library).hexdigest()
    (path.parent / (path.name + ".sha256")).write_text(digest + "\n")
    (path.parent / "build.json").write_text(json.dumps({"module": str(path), "sha256": digest}))
    forged = native.cache_dir() / "native-builds"  # a record of its own, inside the cache
    forged.mkdir(mode=0o700)
    (forged / path.parent.name).write_text(digest + "\n")


@posix_owners
def test_a_planted_module_with_a_forged_checksum_never_runs(
    stand_in_compiler: bytes, planted_library: bytes, fresh_native: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    marker = fresh_native / "planted-ran"
    monkeypatch.setenv("DSC_PLANTED_MARKER", str(marker))  # inherited by every child process
    path = native.module_path()
    _plant(path, planted_library)
    module = native.load(verbose=False)
    assert not marker.exists()  # never loaded: not here, not in the import check's child
    assert path.read_bytes() == stand_in_compiler  # replaced by a module this installation compiled
    assert Path(module.__file__) == path and hasattr(module, "NativeContactPlant")
    assert "no record of compiling it" in capsys.readouterr().err


@posix_owners
def test_a_planted_module_without_a_compiler_falls_back_unloaded(
    stand_in_compiler: bytes, planted_library: bytes, fresh_native: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    marker = fresh_native / "planted-ran"
    monkeypatch.setenv("DSC_PLANTED_MARKER", str(marker))
    monkeypatch.setenv("CXX", "no-such-compiler-xyz")  # nothing to rebuild it with
    path = native.module_path()
    _plant(path, planted_library)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert native.resolve_engine("auto") == ("python", None)
    assert [type(w.message) for w in caught] == [native.NativeUnavailableWarning]
    assert not marker.exists()
    assert not path.exists()  # removed, not kept for a later import


@posix_owners
def test_a_record_others_can_write_is_refused(
    stand_in_compiler: bytes, planted_library: bytes, fresh_native: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    marker = fresh_native / "planted-ran"
    monkeypatch.setenv("DSC_PLANTED_MARKER", str(marker))
    path = native.module_path()
    _put(path, planted_library)
    record = _record_of(path)
    _put(record, (hashlib.sha256(planted_library).hexdigest() + "\n").encode())
    record.parent.chmod(0o777)  # anyone could have added the planted module's digest
    with pytest.raises(
        native.NativeUnavailable, match=r"refusing the record of compiled native modules: .* every user"
    ):
        native.load(verbose=False)
    assert not marker.exists()


# ---------------------------------------------------------------- caches other users can write
@posix_owners
def test_a_world_writable_cache_is_refused_for_the_per_user_one(
    stand_in_compiler: bytes, planted_library: bytes, fresh_native: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    marker = fresh_native / "planted-ran"
    monkeypatch.setenv("DSC_PLANTED_MARKER", str(marker))
    shared = fresh_native / "cache"
    planted = native.module_path()
    _plant(planted, planted_library)
    shared.chmod(0o777)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        first = native.build(verbose=False)
        assert native.build(verbose=False) == first
    assert [type(w.message) for w in caught] == [native.NativeCacheWarning]  # one warning
    assert f"refusing the native module cache {shared}" in str(caught[0].message)
    assert "writable by every user" in str(caught[0].message)
    private = fresh_native / "user-cache" / "dsc_framework"
    assert private in first.parents and first.read_bytes() == stand_in_compiler
    assert not marker.exists() and planted.read_bytes() == planted_library  # the refused cache is left alone


@posix_owners
def test_a_group_writable_cache_is_refused(stand_in_compiler: bytes, fresh_native: Path, monkeypatch) -> None:
    monkeypatch.setattr(native, "_own_private_group", lambda gid: False)  # a group shared with others
    (fresh_native / "cache").mkdir(mode=0o700)
    (fresh_native / "cache").chmod(0o770)
    with pytest.warns(native.NativeCacheWarning, match="writable by its group"):
        path = native.build(verbose=False)
    assert fresh_native / "user-cache" in path.parents


@posix_owners
def test_a_cache_owned_by_another_user_falls_back_to_python(
    stand_in_compiler: bytes, fresh_native: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (fresh_native / "cache").mkdir(mode=0o700)
    (fresh_native / "user-cache" / "dsc_framework").mkdir(parents=True, mode=0o700)
    monkeypatch.setattr(native, "_uid", lambda: os.getuid() + 1)  # every folder here is another user's
    with pytest.raises(native.NativeUnavailable, match=r"refusing the native module cache .* belongs to"):
        native.build(verbose=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert native.resolve_engine("auto") == ("python", None)
        assert native.resolve_engine("auto") == ("python", None)
    assert [type(w.message) for w in caught] == [native.NativeUnavailableWarning]
    assert "belongs to" in str(caught[0].message)
    assert not list((fresh_native / "cache").rglob("*.so"))  # nothing was built there


@posix_owners
def test_an_unsafe_per_user_cache_makes_the_engine_unavailable(
    stand_in_compiler: bytes, fresh_native: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("DSC_FRAMEWORK_CACHE")
    private = fresh_native / "user-cache" / "dsc_framework"
    private.mkdir(parents=True, mode=0o700)
    private.chmod(0o757)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(native.NativeUnavailable, match=r"refusing the native module cache .* every user"):
            native.build(verbose=False)
    assert caught == []  # no other cache to fall back to: no NativeCacheWarning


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


# ---------------------------------------------------------------- the build's progress and figures
class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_is_one_live_line_on_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    stream = _Terminal()
    progress = native._Progress(True, stream)
    progress.status("compiling plant, contact_plant (0/4 done)", force=True)
    shown = stream.getvalue()
    assert shown.startswith("\r\x1b[Kdsc_framework: compiling plant, contact_plant (0/4 done), ")
    assert shown.endswith(" s") and "\n" not in shown  # the elapsed time, no new line
    progress.step("compiled plant (1/4)")  # said by the live line on a terminal
    assert stream.getvalue() == shown
    progress.line("done")
    assert stream.getvalue().endswith("\r\x1b[Kdsc_framework: done\n")  # the live line cleared first
    plain = io.StringIO()
    off = native._Progress(True, plain)
    off.status("compiling plant", force=True)
    off.step("compiled plant (1/4) in 3 s, 0.50 GB")
    assert plain.getvalue() == "dsc_framework: compiled plant (1/4) in 3 s, 0.50 GB\n"


def test_build_jobs(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DSC_FRAMEWORK_BUILD_JOBS", "1")
    assert native.build_jobs() == 1
    monkeypatch.setenv("DSC_FRAMEWORK_BUILD_JOBS", "99")
    assert native.build_jobs() == len(native.UNITS)
    monkeypatch.setenv("DSC_FRAMEWORK_BUILD_JOBS", "zero")
    with pytest.raises(InputError, match="DSC_FRAMEWORK_BUILD_JOBS"):
        native.build_jobs()


def test_build_native_prints_what_the_build_took(stand_in_compiler: bytes, capsys) -> None:
    from dsc_framework.cli import main

    assert main(["build-native"]) == 0
    out = capsys.readouterr()
    path = native.module_path()
    assert f"native plant step: {path}" in out.out
    assert "compiled in " in out.out and "the largest compiler process peaked at" in out.out
    for unit in (*native.UNITS, "link"):
        assert f"  {unit} " in out.out
    assert "compiling the native module" in out.err
    assert main(["build-native"]) == 0  # cached: nothing compiled
    again = capsys.readouterr().out
    assert "already built" in again and "compiled in " not in again
