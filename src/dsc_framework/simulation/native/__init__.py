r"""The compiled plant step: one control period of the simulation in C++.

The Python loop (:func:`dsc_framework.simulate`) spends most of its time
outside Pinocchio: numpy calls on 3- and 6-vectors, the grasp solve in Python
arithmetic, and the call overhead of four plant evaluations per tick. This
module compiles ``plant_step.cpp`` — the same plant (eq. 8 by ABA, the grasp
of eq. 3-7 and its "actual" load relation in closed form, RK4 with the torque
held) on Pinocchio's C++ API — and the loop calls it once per tick. The
controllers stay in Python. (Our design; ``tests/test_native.py`` checks the
two engines agree.)

It is built on first use with the machine's C++ compiler against the headers
and libraries of the installed ``pin`` wheel (Eigen's headers come from the
``cmeel-eigen`` package), and cached in ``$DSC_FRAMEWORK_CACHE`` or
``~/.cache/dsc_framework`` under a key of the source, the Pinocchio build and
the Python version. ``dsc-sim build-native`` builds it ahead of time.

Engines (``engine=`` of :func:`dsc_framework.simulate`, ``--engine`` of the
CLI; the default is ``$DSC_FRAMEWORK_ENGINE`` or "auto"):

* ``"native"`` — the compiled step; :class:`NativeUnavailable` if it cannot be built;
* ``"python"`` — the pure-Python loop (the reference implementation);
* ``"auto"`` — native when it can be built, otherwise Python with one
  :class:`NativeUnavailableWarning` saying why.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import threading
import time
import warnings
from pathlib import Path
from types import ModuleType
from typing import Any

from ...errors import InputError, NativeUnavailable

__all__ = [
    "ENGINES",
    "NativeUnavailable",
    "NativeUnavailableWarning",
    "build",
    "load",
    "resolve_engine",
    "default_engine",
    "cache_dir",
    "plant_step",
]

#: The simulation engines.
ENGINES = ("auto", "native", "python")

SOURCE = Path(__file__).with_name("plant_step.cpp")
_MODULE = "_dsc_native"
# Pinocchio's interface definitions (its CMake target's INTERFACE_COMPILE_DEFINITIONS).
_DEFINES = [
    "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12",
]
# No -march=native: Eigen's alignment must match the one the pin wheel was built with.
_FLAGS = ["-O2", "-std=c++17", "-shared", "-fPIC", "-w"]

_lock = threading.Lock()
_loaded: ModuleType | None = None
_failure: str | None = None
_warned = False


class NativeUnavailableWarning(UserWarning):
    """Engine "auto" fell back to the Python loop (the message says why)."""


def default_engine() -> str:
    """The engine used when none is given: ``$DSC_FRAMEWORK_ENGINE`` or "auto"."""
    engine = os.environ.get("DSC_FRAMEWORK_ENGINE", "auto").strip().lower() or "auto"
    if engine not in ENGINES:
        raise InputError(f"DSC_FRAMEWORK_ENGINE={engine!r} is not an engine; valid engines: {list(ENGINES)}")
    return engine


def cache_dir() -> Path:
    """Where built modules are kept: ``$DSC_FRAMEWORK_CACHE`` or ``~/.cache/dsc_framework``."""
    env = os.environ.get("DSC_FRAMEWORK_CACHE")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME")
    if not base:
        try:
            base = str(Path.home() / ".cache")
        except RuntimeError:  # no home directory (e.g. a bare environment): the temporary folder
            base = str(Path(tempfile.gettempdir()) / f"dsc_framework-{os.getuid() if hasattr(os, 'getuid') else 0}")
    return Path(base) / "dsc_framework"


def _prefix() -> Path:
    """The cmeel prefix of the installed pin wheel (its include/ and lib/)."""
    import pinocchio as pin

    here = Path(pin.__file__).resolve()
    for parent in here.parents:
        if (parent / "include" / "pinocchio").is_dir() and (parent / "lib").is_dir():
            return parent
    raise NativeUnavailable(
        f"Pinocchio's C++ headers were not found above {here} (the pin wheel from PyPI ships them in "
        "cmeel.prefix/include); install pin from PyPI or use engine 'python'"
    )


def _eigen_include(prefix: Path) -> Path:
    for cand in (prefix / "include" / "eigen3", Path("/usr/include/eigen3"), Path("/usr/local/include/eigen3")):
        if (cand / "Eigen" / "Core").is_file():
            return cand
    raise NativeUnavailable(
        "Eigen's headers were not found (looked in the pin wheel's prefix and /usr/include/eigen3); "
        "`pip install cmeel-eigen` provides them, or use engine 'python'"
    )


def _library(prefix: Path, stem: str) -> None:
    if not any((prefix / "lib").glob(f"lib{stem}.so*")):
        raise NativeUnavailable(f"lib{stem}.so is not in {prefix / 'lib'}; use engine 'python'")


def _command(out: Path) -> list[str]:
    prefix = _prefix()
    eigen = _eigen_include(prefix)
    py_include = Path(sysconfig.get_paths()["include"])
    if not (py_include / "Python.h").is_file():
        raise NativeUnavailable(f"Python's headers (Python.h) are not in {py_include}; use engine 'python'")
    boost_python = f"boost_python{sys.version_info.major}{sys.version_info.minor}"
    for stem in ("pinocchio_default", boost_python):
        _library(prefix, stem)
    cxx = os.environ.get("CXX", "g++")
    if shutil.which(cxx) is None:
        raise NativeUnavailable(f"no C++ compiler: {cxx!r} is not on PATH (set CXX, or use engine 'python')")
    lib = prefix / "lib"
    return [
        cxx,
        *_FLAGS,
        *(f"-D{d}" for d in _DEFINES),
        f"-I{prefix / 'include'}",
        f"-I{eigen}",
        f"-I{py_include}",
        str(SOURCE),
        "-o",
        str(out),
        f"-L{lib}",
        "-lpinocchio_default",
        f"-l{boost_python}",
        f"-Wl,-rpath,{lib}",
    ]


def _key() -> str:
    import pinocchio as pin

    h = hashlib.sha256()
    h.update(SOURCE.read_bytes())
    h.update(repr((pin.__version__, str(_prefix()), sys.version, sysconfig.get_config_var("EXT_SUFFIX"))).encode())
    h.update(repr((_FLAGS, _DEFINES, os.environ.get("CXX", "g++"))).encode())
    return h.hexdigest()[:16]


def module_path() -> Path:
    """Where the built module for this installation lives (it may not exist yet)."""
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    return cache_dir() / "native" / _key() / f"{_MODULE}{suffix}"


@contextlib.contextmanager
def _file_lock(path: Path):  # type: ignore[no-untyped-def]
    """An exclusive lock between processes (sweep workers building at once)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as fh:
        try:
            import fcntl

            fcntl.flock(fh, fcntl.LOCK_EX)
        except ImportError:  # pragma: no cover - not POSIX: no lock
            pass
        yield


def build(*, force: bool = False, verbose: bool = True) -> Path:
    """Compile the plant step if it is not in the cache; return the module's path.

    Raises :class:`NativeUnavailable` with the reason (no compiler, headers
    missing, the compiler's last lines of output) if it cannot be built.
    """
    out = module_path()
    if out.is_file() and not force:
        return out
    with _file_lock(out.parent / ".lock"):
        if out.is_file() and not force:  # built by another process meanwhile
            return out
        fd, tmp_name = tempfile.mkstemp(prefix=f".{_MODULE}.", suffix=".so", dir=out.parent)
        os.close(fd)
        tmp = Path(tmp_name)
        cmd = _command(tmp)
        if verbose:
            print(
                f"dsc_framework: compiling the native plant step once (about 20-60 s) into {out.parent}",
                file=sys.stderr,
                flush=True,
            )
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                log = out.parent / "build.log"
                log.write_text(" ".join(cmd) + "\n\n" + proc.stdout + proc.stderr)
                tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-8:])
                raise NativeUnavailable(
                    f"compiling {SOURCE.name} failed (exit {proc.returncode}; full log: {log}):\n{tail}"
                )
            os.replace(tmp, out)
        finally:
            if tmp.exists():
                tmp.unlink()
        if verbose:
            print(f"dsc_framework: built {out.name} in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    return out


def _import(path: Path) -> ModuleType:
    import pinocchio  # noqa: F401 - registers the Model type the module's functions take

    loader = importlib.machinery.ExtensionFileLoader(_MODULE, str(path))
    spec = importlib.util.spec_from_file_location(_MODULE, str(path), loader=loader)
    if spec is None:  # pragma: no cover - a file path always gives a spec
        raise NativeUnavailable(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    try:
        loader.exec_module(module)
    except ImportError as exc:
        raise NativeUnavailable(f"the built module {path} does not load: {exc}") from exc
    return module


def load(*, build_if_missing: bool = True, verbose: bool = True) -> ModuleType:
    """The compiled module (built first if needed); :class:`NativeUnavailable` if it cannot be."""
    global _loaded, _failure
    with _lock:
        if _loaded is not None:
            return _loaded
        if _failure is not None:
            raise NativeUnavailable(_failure)
        try:
            path = module_path()
            if not path.is_file():
                if not build_if_missing:
                    raise NativeUnavailable(f"the native plant step is not built (run `dsc-sim build-native`): {path}")
                path = build(verbose=verbose)
            _loaded = _import(path)
        except NativeUnavailable as exc:
            if build_if_missing:
                _failure = str(exc)  # do not retry a failed build in every run
            raise
        return _loaded


def resolve_engine(engine: str | None, *, verbose: bool = True) -> tuple[str, Any]:
    """("native", module) or ("python", None) for an engine name (None: :func:`default_engine`);
    ``verbose``: say on stderr when the module is being compiled."""
    global _warned
    name = default_engine() if engine is None else str(engine).strip().lower()
    if name not in ENGINES:
        raise InputError(f"unknown engine {engine!r}; valid engines: {list(ENGINES)}")
    if name == "python":
        return "python", None
    try:
        return "native", load(verbose=verbose)
    except NativeUnavailable as exc:
        if name == "native":
            raise
        if not _warned:
            _warned = True
            warnings.warn(f"using the Python engine: {exc}", NativeUnavailableWarning, stacklevel=3)
        return "python", None


def plant_step(plant: Any, module: ModuleType | None = None) -> Any:
    """The compiled twin of a :class:`dsc_framework.Plant` (its model, damping,
    grasp and load mode; the disturbance and torque limit stay with the loop).

    Its ``bind(...)`` takes a run's tables and record arrays and ``tick(k, u)``
    steps one control period (see ``plant_step.cpp``); :func:`dsc_framework.simulate`
    is its user. ``module``: from :func:`load` (default: loaded here).
    """
    import numpy as np

    module = module or load()
    g = plant.grasp
    pm = plant.model.model
    damping = np.ascontiguousarray(plant.model.damping, dtype=float)
    if g is None:
        zero = np.zeros(3)
        return module.NativePlant(pm, damping, -1, -1, 1.0, 1.0, 0.0, zero, zero, True)
    f1, f2 = plant._fids
    c = float(g._c)  # the squeeze's constant s / (2 mu_squeeze) (FrictionGrasp, eq. 4-5)
    return module.NativePlant(pm, damping, f1, f2, g.mass, g.mu, c, g.normal, g.gravity, plant.load == "actual")
