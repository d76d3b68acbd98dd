r"""The compiled plant step: one control period of the simulation in C++.

The Python loop (:func:`dsc_framework.simulation.simulate`) spends most of its time
outside Pinocchio: numpy calls on 3- and 6-vectors, the grasp solve in Python
arithmetic, and the call overhead of four plant evaluations per tick. This
module compiles the same plant on Pinocchio's C++ API — ``plant.cpp``: eq. 8 by
ABA, the grasp of eq. 3-7 and its "actual" load relation in closed form, RK4
with the torque held; ``contact_plant.cpp``: the contact plant's twin
(``contact.hpp``: :class:`~dsc_framework.physics.contact.ContactPlant`'s formulas
on Pinocchio's C++ constraint models and solvers, stepped by
:class:`~dsc_framework.simulation.contact_stepper.ContactStepper`) — and the loop
calls it once per tick through :class:`NativeStepper`, the same
:class:`~dsc_framework.simulation.stepper.PlantStepper` interface as the Python
engine's. The built-in controllers' laws have compiled twins
(``controllers.hpp``), and for them the whole loop runs in C++ (``loop.hpp``,
bound in ``loop.cpp``; many ticks per call: ``simulate(loop=...)``); other
controllers stay in Python. (Our design; ``tests/simulation/test_native.py``
checks the two engines agree run by run, ``tests/simulation/test_native_twins.py``
and ``test_native_laws.py`` law by law, ``test_compiled_loop.py`` the two loops.)

The build
---------
It is built on first use with the machine's C++ compiler (``$CXX``, default
``g++``) against the headers and libraries of the installed ``pin`` wheel
(Eigen's headers come from the ``cmeel-eigen`` package); ``dsc-sim
build-native`` builds it ahead of time and says what the build took. The
sources are several translation units (:data:`UNITS`, the ``.cpp`` files beside
this file), compiled as parallel compiler processes (as many at once as there
are cores, or ``$DSC_FRAMEWORK_BUILD_JOBS``) and linked into one module. Each
unit includes only the Pinocchio headers it uses and calls the algorithms the
pin wheel ships compiled (on ``Eigen::Ref`` arguments) instead of instantiating
them again; the joint torque regressor, which Pinocchio's header defines
inline (a unit including it instantiates it whatever the library exports), is
declared without its definition (``torque_regressor.hpp``), so the library's
compiled one is called; the constraint solvers are instantiated once, in a
unit of their own (``solvers.hpp``), and the contact plant's step
(``contact_step.cpp``) is compiled apart from its Python bindings
(``contact_plant.cpp``, which sees it through ``contact_step.hpp`` and takes
its model through ``model_arg.hpp``, without Pinocchio's model header). GCC
collects its garbage sooner in the two units that would otherwise peak above
1.5 GB (``_MEMORY_BOUND_UNITS``). A new unit is one line in :data:`UNITS` and its
``DSC_NATIVE_EXPORTS`` block (``registry.hpp``). On a terminal one line,
rewritten in place, says what is being compiled and for how long; otherwise a
line per step. The build's figures (wall time, each compiler process's time
and peak memory) are kept in :data:`last_build` and in ``build.json`` beside
the module. The figures this project measured are in ``docs/records/compile.json``
(``python docs/measure.py --part compile``).

The cache, a trust boundary
---------------------------
A compiled module runs as the user who imports it, so the cache is treated
as a trust boundary (our design choice, after the ssh convention for its keys):

* The cache folder is ``$DSC_FRAMEWORK_CACHE`` or ``~/.cache/dsc_framework``
  (``$XDG_CACHE_HOME``). It, its ``native/`` folder and the entry's folder
  must belong to the user and must not be writable by other users (by the
  group only when it is the user's own private group). A
  ``$DSC_FRAMEWORK_CACHE`` that is not is refused with one
  :class:`NativeCacheWarning`, and the per-user cache is used instead; a
  per-user cache that is not makes the native engine unavailable (engine
  "auto": the Python loop with one :class:`NativeUnavailableWarning` saying
  why). The folders this module creates are private (mode 0o700).
* A module is imported only if its SHA-256 is one this installation recorded
  when it compiled a module for the same sources, compiler settings and
  Pinocchio build: the record is kept outside the cache, in
  ``$XDG_STATE_HOME/dsc_framework/native-builds/`` (``~/.local/state``),
  checked the same way. A module that is not recorded — placed in the cache,
  copied from another machine or a shared CI cache, truncated or overwritten —
  is removed and rebuilt, and is never imported, not even in a child process.
  (To reuse a module across machines, carry its record too: that is trusting
  whoever built it.)
* The import check in a child process (a damaged library may crash the
  importer instead of raising ImportError) runs only on the module this
  process has just compiled, before it is recorded and moved into the cache.
* A cache that cannot be written makes the native engine unavailable.

Engines (``engine=`` of :func:`dsc_framework.simulation.simulate`, ``--engine`` of the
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
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import sysconfig
import tempfile
import threading
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import ModuleType
from typing import IO, Any

from ...errors import InputError, NativeUnavailable
from ...fileio import atomic_write_text
from .stepper import NativeInverseDynamics, NativeStepper

__all__ = [
    "ENGINES",
    "UNITS",
    "BuildReport",
    "NativeCacheWarning",
    "NativeUnavailable",
    "NativeUnavailableWarning",
    "UnitReport",
    "build",
    "build_jobs",
    "cache_dir",
    "default_engine",
    "last_build",
    "load",
    "module_path",
    "records_dir",
    "resolve_engine",
    "NativeStepper",
    "NativeInverseDynamics",
]

#: The simulation engines.
ENGINES = ("auto", "native", "python")

#: The folder of the C++ sources.
SOURCE_DIR = Path(__file__).parent
#: The module's translation units (``<name>.cpp`` in :data:`SOURCE_DIR`), compiled in
#: parallel and linked into one module; listed about longest first (contact_step, plant
#: and loop take 20-35 s each on 2 cores, the others less), so that the long ones start
#: first (our choice: the build's wall time is then about half the units' total).
UNITS: tuple[str, ...] = (
    "contact_step",  # contact.hpp's ContactStep, behind ContactStepHandle (contact_step.hpp)
    "plant",  # NativePlant (RK4, eq. 8), NativeInverseDynamics, the twin_* hooks, model_arg.hpp
    "loop",  # the compiled loop (loop.hpp) and the built-in controllers' laws (controllers.hpp)
    "solvers",  # the constraint solvers on point contacts: ADMM through the library's, PGS (solvers.hpp)
    "contact_plant",  # NativeContactPlant: the handle bound to Python
    "module",  # the module's init: runs every unit's DSC_NATIVE_EXPORTS (registry.hpp)
)
_MODULE = "_dsc_native"
# Pinocchio's interface definitions (its CMake target's INTERFACE_COMPILE_DEFINITIONS).
_DEFINES = [
    "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12",
    # Ours: the most arguments a bound function or constructor takes (Boost.Python's default
    # is 15); with the MPL limits above, each binding unit then parses 200 MB less.
    "BOOST_PYTHON_MAX_ARITY=10",
]
# No -march=native: Eigen's alignment must match the one the pin wheel was built with.
_FLAGS = ["-O2", "-DNDEBUG", "-std=c++17", "-fPIC", "-w"]
# GCC only: collect the compiler's garbage when its heap has grown by 20 % instead
# of 100 %, in the units that would otherwise peak above 1.5 GB (our choice, measured
# with GCC 12: loop and plant 1.57 and 1.58 GB without it, 1.38 and 1.40 GB with it;
# it costs a unit about a fifth more time, so the others, at most 1.43 GB, go without).
_GCC_MEMORY_FLAGS = ["--param=ggc-min-expand=20"]
_MEMORY_BOUND_UNITS = ("loop", "plant")
# -z now: every symbol is bound when the module is loaded, also in a process that asks for
# lazy binding (sys.setdlopenflags): a symbol the installed library does not export
# (torque_regressor.hpp declares one) is then an ImportError, never an abort at the first
# call (our choice; Python's default, RTLD_NOW, already fails the build's import check).
_LINK_FLAGS = ["-Wl,-z,now"]
# At most this many digests are kept per key in the record of compiled modules.
_RECORDS_KEPT = 16

_lock = threading.Lock()
_loaded: ModuleType | None = None
_failure: str | None = None
_warned = False
_cache_warned = False

#: The figures of the last build this process ran (None before one).
last_build: BuildReport | None = None


class NativeUnavailableWarning(UserWarning):
    """Engine "auto" fell back to the Python loop (the message says why)."""


class NativeCacheWarning(UserWarning):
    """``$DSC_FRAMEWORK_CACHE`` was refused (another user could place a module
    there); the per-user cache is used instead."""


def default_engine() -> str:
    """The engine used when none is given: ``$DSC_FRAMEWORK_ENGINE`` or "auto"."""
    engine = os.environ.get("DSC_FRAMEWORK_ENGINE", "auto").strip().lower() or "auto"
    if engine not in ENGINES:
        raise InputError(f"DSC_FRAMEWORK_ENGINE={engine!r} is not an engine; valid engines: {list(ENGINES)}")
    return engine


def _uid() -> int:
    return os.getuid() if hasattr(os, "getuid") else 0


def _user_base(env: str, home_part: str) -> Path:
    """``$env``, else ``~/home_part``, else (no home directory) a per-user temporary folder."""
    base = os.environ.get(env)
    if base:
        return Path(base)
    try:
        return Path.home() / home_part
    except RuntimeError:  # no home directory (e.g. a bare environment): the temporary folder
        return Path(tempfile.gettempdir()) / f"dsc_framework-{_uid()}" / Path(home_part).name


def _default_cache_dir() -> Path:
    return _user_base("XDG_CACHE_HOME", ".cache") / "dsc_framework"


def cache_dir() -> Path:
    """Where built modules are kept: ``$DSC_FRAMEWORK_CACHE`` or ``~/.cache/dsc_framework``
    (as configured; :func:`build` refuses it if another user could write there)."""
    env = os.environ.get("DSC_FRAMEWORK_CACHE")
    if env:
        return Path(env).expanduser()
    return _default_cache_dir()


def records_dir() -> Path:
    """Where this installation records the SHA-256 of each module it compiled:
    ``$XDG_STATE_HOME/dsc_framework/native-builds`` (default ``~/.local/state``), outside the cache."""
    return _user_base("XDG_STATE_HOME", ".local/state") / "dsc_framework" / "native-builds"


def build_jobs() -> int:
    """How many compiler processes run at once: ``$DSC_FRAMEWORK_BUILD_JOBS``, or the cores
    this process may use (at most one per unit)."""
    env = os.environ.get("DSC_FRAMEWORK_BUILD_JOBS", "").strip()
    if env:
        try:
            jobs = int(env)
        except ValueError:
            jobs = 0
        if jobs < 1:
            raise InputError(f"DSC_FRAMEWORK_BUILD_JOBS={env!r} is not a number of processes; valid: an integer >= 1")
    else:
        try:
            jobs = len(os.sched_getaffinity(0))
        except (AttributeError, OSError):  # not Linux
            jobs = os.cpu_count() or 1
    return max(1, min(jobs, len(UNITS)))


# ---------------------------------------------------------------- owners and modes
def _name_of_user(uid: int) -> str:
    try:
        import pwd

        return pwd.getpwuid(uid).pw_name
    except (ImportError, KeyError):
        return f"uid {uid}"


def _own_private_group(gid: int) -> bool:
    """Whether gid is this user's own group (the user-private-group convention:
    the user's primary group, named after the user, with nobody else in it)."""
    try:
        import grp

        group = grp.getgrgid(gid)
    except (ImportError, KeyError):
        return False
    me = _name_of_user(_uid())
    return gid == os.getgid() and group.gr_name == me and set(group.gr_mem) <= {me}


def _unsafe(path: Path) -> str | None:
    """None if ``path`` (which exists) belongs to this user and no other user can
    write it, else what is wrong; a symbolic link counts as its target."""
    if not hasattr(os, "getuid"):  # pragma: no cover - not POSIX: no owners to check
        return None
    st = os.stat(path)
    if st.st_uid != _uid():
        return f"{path} belongs to {_name_of_user(st.st_uid)}, not to {_name_of_user(_uid())}"
    mode = stat.S_IMODE(st.st_mode)
    if mode & stat.S_IWOTH:
        return f"{path} is writable by every user (mode {mode:04o})"
    if mode & stat.S_IWGRP and not _own_private_group(st.st_gid):
        return f"{path} is writable by its group (mode {mode:04o})"
    return None


def _folders_problem(*folders: Path) -> str | None:
    """The first problem of the folders that exist (:func:`_unsafe`), or None."""
    for folder in folders:
        if folder.exists():
            problem = _unsafe(folder)
            if problem is not None:
                return problem
    return None


def _cache_chain(root: Path, key: str) -> tuple[Path, Path, Path]:
    return root, root / "native", root / "native" / key


def _make_private(*folders: Path) -> None:
    """Create the folders (each inside the one before) that are missing, mode 0o700."""
    for folder in folders:
        if not folder.is_dir():
            folder.parent.mkdir(parents=True, exist_ok=True)
            with contextlib.suppress(FileExistsError):
                folder.mkdir(mode=0o700)


def _cache_for_use(key: str) -> Path:
    """The cache folder to build in and load from: :func:`cache_dir` if only this
    user can write it; a ``$DSC_FRAMEWORK_CACHE`` that is not is refused with one
    :class:`NativeCacheWarning` for the per-user cache; NativeUnavailable if that is not either."""
    global _cache_warned
    configured = cache_dir()
    problem = _folders_problem(*_cache_chain(configured, key))
    if problem is None:
        return configured
    why = f"refusing the native module cache {configured}: {problem} (a module placed there would run as you)"
    private = _default_cache_dir()
    if os.environ.get("DSC_FRAMEWORK_CACHE") and private != configured:
        if _folders_problem(*_cache_chain(private, key)) is None:
            if not _cache_warned:
                _cache_warned = True
                warnings.warn(f"{why}; using the per-user cache {private}", NativeCacheWarning, stacklevel=4)
            return private
    raise NativeUnavailable(
        f"{why}; make it private (chmod go-w, or chown it) or set DSC_FRAMEWORK_CACHE to a folder of yours"
    )


# ---------------------------------------------------------------- the toolchain and the key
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


def _is_gcc(cxx: str) -> bool:
    try:
        proc = subprocess.run([cxx, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return False
    text = proc.stdout.lower()
    return proc.returncode == 0 and "clang" not in text and ("free software foundation" in text or "g++" in text)


@dataclass(frozen=True)
class _Toolchain:
    cxx: str
    compile: list[str]  # the flags of every unit's compile
    memory: list[str]  # and of the units in _MEMORY_BOUND_UNITS
    link: list[str]  # the libraries and paths of the link


def _toolchain() -> _Toolchain:
    """The compiler and its flags; NativeUnavailable (saying what is missing) if there is none."""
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
    flags = [
        *_FLAGS,
        *(f"-D{d}" for d in _DEFINES),
        f"-I{prefix / 'include'}",
        f"-I{eigen}",
        f"-I{py_include}",
    ]
    link = [f"-L{lib}", "-lpinocchio_default", f"-l{boost_python}", f"-Wl,-rpath,{lib}", *_LINK_FLAGS]
    return _Toolchain(cxx, flags, _GCC_MEMORY_FLAGS if _is_gcc(cxx) else [], link)


def _sources() -> list[Path]:
    """Every C++ source the module is built from (the units and the headers beside them)."""
    return sorted(p for p in SOURCE_DIR.iterdir() if p.suffix in (".cpp", ".hpp"))


def _key() -> str:
    import pinocchio as pin

    h = hashlib.sha256()
    for path in _sources():
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    h.update(repr((pin.__version__, str(_prefix()), sys.version, sysconfig.get_config_var("EXT_SUFFIX"))).encode())
    h.update(
        repr(
            (UNITS, _FLAGS, _GCC_MEMORY_FLAGS, _MEMORY_BOUND_UNITS, _DEFINES, _LINK_FLAGS, os.environ.get("CXX", "g++"))
        ).encode()
    )
    return h.hexdigest()[:16]


def _module_name() -> str:
    return f"{_MODULE}{sysconfig.get_config_var('EXT_SUFFIX') or '.so'}"


def module_path() -> Path:
    """Where the built module for this installation lives in :func:`cache_dir` (it may not exist yet)."""
    return cache_dir() / "native" / _key() / _module_name()


# ---------------------------------------------------------------- the record of compiled modules
def _record_file(key: str) -> Path:
    return records_dir() / key


def _recorded(key: str) -> set[str]:
    """The SHA-256 digests this installation recorded for modules it compiled under ``key``."""
    folder = records_dir()
    problem = _folders_problem(folder.parent, folder, _record_file(key))
    if problem is not None:
        raise NativeUnavailable(
            f"refusing the record of compiled native modules: {problem} (anyone who can write it could "
            "have a module of theirs imported); make it private (chmod go-w) or set XDG_STATE_HOME"
        )
    try:
        text = _record_file(key).read_text()
    except FileNotFoundError:
        return set()
    return {line.strip() for line in text.splitlines() if line.strip()}


def _record(key: str, digest: str) -> None:
    folder = records_dir()
    _make_private(folder.parent, folder)
    problem = _folders_problem(folder.parent, folder)
    if problem is not None:
        raise NativeUnavailable(f"refusing the record of compiled native modules: {problem}")
    path = _record_file(key)
    kept = path.read_text().split() if path.is_file() else []
    kept = [d for d in kept if d != digest][-(_RECORDS_KEPT - 1) :] + [digest]
    atomic_write_text(path, "\n".join(kept) + "\n")
    os.chmod(path, 0o600)


@contextlib.contextmanager
def _file_lock(path: Path):  # type: ignore[no-untyped-def]
    """An exclusive lock between processes (sweep workers building at once)."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
    with os.fdopen(fd, "a+") as fh:
        try:
            import fcntl

            fcntl.flock(fh, fcntl.LOCK_EX)
        except ImportError:  # pragma: no cover - not POSIX: no lock
            pass
        yield


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _entry_problem(path: Path, key: str) -> str | None:
    """None if the cached module at ``path`` is one this installation compiled, else why it is not
    (it is then never imported)."""
    problem = _unsafe(path)
    if problem is not None:
        return problem
    recorded = _recorded(key)
    if not recorded:
        return "this installation has no record of compiling it (a module it did not compile is never imported)"
    if _sha256(path) not in recorded:
        return (
            "its SHA-256 is not one this installation recorded when it compiled it (truncated, overwritten or replaced)"
        )
    return None


def _discard(path: Path, problem: str) -> None:
    """Remove a bad cache entry (NativeUnavailable if it cannot be removed)."""
    try:
        path.unlink(missing_ok=True)
    except OSError as exc:
        raise NativeUnavailable(
            f"the cached module {path} is unusable ({problem}) and cannot be removed: {exc}"
        ) from exc
    print(f"dsc_framework: removed the cached module {path}: {problem}", file=sys.stderr, flush=True)


# Imported in a child process first (only a module this process has just compiled):
# a damaged library may crash the importer (SIGBUS, SIGILL) instead of raising ImportError.
_CHECK = (
    "import sys, importlib.machinery as m, importlib.util as u, pinocchio\n"
    "loader = m.ExtensionFileLoader(sys.argv[1], sys.argv[2])\n"
    "mod = u.module_from_spec(u.spec_from_file_location(sys.argv[1], sys.argv[2], loader=loader))\n"
    "loader.exec_module(mod)\n"
    "mod.NativePlant, mod.NativeContactPlant, mod.twin_forces\n"
)


def _imports_in_child(path: Path) -> str | None:
    """None if ``path`` imports as the module in a fresh interpreter, else why not."""
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _CHECK, _MODULE, str(path)], capture_output=True, text=True, timeout=300
        )
    except (OSError, subprocess.SubprocessError) as exc:
        return f"the import check could not run: {exc}"
    if proc.returncode == 0:
        return None
    last = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
    return last if proc.returncode > 0 else f"the importing process died with signal {-proc.returncode}"


# ---------------------------------------------------------------- compiling
@dataclass(frozen=True)
class UnitReport:
    """One compiler process of a build: its wall time, CPU time (user + system)
    and peak resident memory (``ru_maxrss`` of the process and its children)."""

    name: str
    seconds: float
    cpu_seconds: float
    peak_bytes: int


@dataclass(frozen=True)
class BuildReport:
    """The figures of one build (:data:`last_build`, ``build.json`` beside the module)."""

    module: str
    seconds: float  # wall time, from the first compile to the module in the cache
    jobs: int  # compiler processes at once
    units: list[UnitReport] = field(default_factory=list)  # the compiles and the link, in the order they ended
    peak_bytes: int = 0  # the largest compiler process's peak memory

    def summary(self) -> str:
        """What the build took, in one line and a line per compiler process."""
        lines = [
            f"compiled in {self.seconds:.0f} s ({len(self.units) - 1} units, {self.jobs} at a time); "
            f"the largest compiler process peaked at {self.peak_bytes / 1e9:.2f} GB"
        ]
        for u in self.units:
            lines.append(
                f"  {u.name:<14} {u.seconds:5.0f} s wall {u.cpu_seconds:5.0f} s CPU {u.peak_bytes / 1e9:5.2f} GB"
            )
        return "\n".join(lines)


class _Progress:
    """The build's progress on stderr: on a terminal one line rewritten in place
    (what is being compiled, how many units are done, the elapsed time), otherwise
    a line per step."""

    def __init__(self, verbose: bool, stream: IO[str] | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.verbose = verbose
        self.tty = verbose and bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self._shown = ""
        self._last = 0.0

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def line(self, text: str) -> None:
        """A line that stays (both on and off a terminal)."""
        if not self.verbose:
            return
        if self._shown:
            self.stream.write("\r\x1b[K")
            self._shown = ""
        self.stream.write(f"dsc_framework: {text}\n")
        self.stream.flush()

    def step(self, text: str) -> None:
        """A finished step: its own line off a terminal (the live line says it on one)."""
        if not self.tty:
            self.line(text)

    def status(self, text: str, *, force: bool = False) -> None:
        """The live line on a terminal (at most four times a second)."""
        now = time.perf_counter()
        if not self.tty or (not force and now - self._last < 0.25):
            return
        self._last = now
        shown = f"dsc_framework: {text}, {self.elapsed():.0f} s"
        self.stream.write("\r\x1b[K" + shown)
        self.stream.flush()
        self._shown = shown

    def close(self) -> None:
        if self._shown:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self._shown = ""


class _CompileFailed(Exception):
    def __init__(self, name: str, returncode: int, cmd: list[str], log: str) -> None:
        super().__init__(name)
        self.name, self.returncode, self.cmd, self.log = name, returncode, cmd, log


def _reap(proc: subprocess.Popen[bytes], block: bool) -> tuple[int, float, int] | None:
    """(exit code, CPU seconds, peak bytes) of a finished process, or None while it runs."""
    if hasattr(os, "wait4"):
        pid, status, ru = os.wait4(proc.pid, 0 if block else os.WNOHANG)
        if pid == 0:
            return None
        proc.returncode = os.waitstatus_to_exitcode(status)
        return proc.returncode, ru.ru_utime + ru.ru_stime, ru.ru_maxrss * 1024  # ru_maxrss: KiB on Linux
    if proc.poll() is None and not block:  # pragma: no cover - not POSIX: no per-process usage
        return None
    return proc.wait(), 0.0, 0


def _kill(proc: subprocess.Popen[bytes]) -> None:
    """End a compiler process this build started (its own process group: the driver and cc1plus)."""
    with contextlib.suppress(OSError):
        if hasattr(os, "killpg"):
            os.killpg(proc.pid, signal.SIGKILL)
        else:  # pragma: no cover - not POSIX
            proc.kill()
    with contextlib.suppress(OSError, ChildProcessError):
        _reap(proc, block=True)


def _run(
    jobs: list[tuple[str, list[str]]], limit: int, logs: Path, progress: _Progress, verbs: tuple[str, str]
) -> list[UnitReport]:
    """Run the commands, at most ``limit`` at once, in order; their reports in the order they
    ended. _CompileFailed (the others ended) when one fails."""
    pending = list(jobs)
    running: dict[str, tuple[subprocess.Popen[bytes], float, list[str]]] = {}
    reports: list[UnitReport] = []
    total = len(jobs)
    try:
        while pending or running:
            while pending and len(running) < limit:
                name, cmd = pending.pop(0)
                with open(logs / f"{name}.log", "wb") as log:
                    proc = subprocess.Popen(
                        cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True
                    )
                running[name] = (proc, time.perf_counter(), cmd)
            for name in list(running):
                proc, t0, cmd = running[name]
                done = _reap(proc, block=False)
                if done is None:
                    continue
                del running[name]
                code, cpu, peak = done
                if code != 0:
                    raise _CompileFailed(name, code, cmd, (logs / f"{name}.log").read_text(errors="replace"))
                reports.append(UnitReport(name, time.perf_counter() - t0, cpu, peak))
                took = f"in {reports[-1].seconds:.0f} s, {peak / 1e9:.2f} GB"
                progress.step(f"{verbs[1]} {name} ({len(reports)}/{total}) {took}")
            if running:
                progress.status(f"{verbs[0]} {', '.join(running)} ({len(reports)}/{total} done)")
                time.sleep(0.1)
    finally:
        for proc, _, _ in running.values():
            _kill(proc)
    return reports


def _compile(tool: _Toolchain, entry: Path, out: Path, key: str, verbose: bool) -> BuildReport:
    """Compile the units in parallel, link them, check the module imports, record its digest
    and move it into the cache entry ``entry``."""
    jobs = build_jobs()
    progress = _Progress(verbose)
    progress.line(f"compiling the native module ({len(UNITS)} units, {jobs} at a time) into {entry}")
    build_dir = Path(tempfile.mkdtemp(prefix=".build-", dir=entry))
    try:
        objects = [build_dir / f"{u}.o" for u in UNITS]
        compiles = [
            (
                u,
                [
                    tool.cxx,
                    *tool.compile,
                    *(tool.memory if u in _MEMORY_BOUND_UNITS else []),
                    "-c",
                    str(SOURCE_DIR / f"{u}.cpp"),
                    "-o",
                    str(o),
                ],
            )
            for u, o in zip(UNITS, objects, strict=True)
        ]
        tmp = build_dir / out.name
        link = [tool.cxx, "-shared", "-fPIC", *map(str, objects), "-o", str(tmp), *tool.link]
        try:
            units = _run(compiles, jobs, build_dir, progress, ("compiling", "compiled"))
            units += _run([("link", link)], 1, build_dir, progress, ("linking", "linked"))
        except _CompileFailed as fail:
            progress.close()
            log = entry / "build.log"
            log.write_text(" ".join(fail.cmd) + "\n\n" + fail.log)
            tail = "\n".join(fail.log.strip().splitlines()[-8:])
            what = f"{fail.name}.cpp" if fail.name in UNITS else "the module"
            verb = "compiling" if fail.name in UNITS else "linking"
            raise NativeUnavailable(
                f"{verb} {what} failed (exit {fail.returncode}; full log: {log}):\n{tail}"
            ) from None
        progress.status("checking that the module imports", force=True)
        problem = _imports_in_child(tmp)
        progress.close()
        if problem is not None:
            raise NativeUnavailable(f"the module built from {SOURCE_DIR} does not import: {problem}")
        _record(key, _sha256(tmp))
        os.chmod(tmp, 0o755)
        os.replace(tmp, out)
    finally:
        progress.close()
        shutil.rmtree(build_dir, ignore_errors=True)
    report = BuildReport(
        module=str(out), seconds=progress.elapsed(), jobs=jobs, units=units, peak_bytes=max(u.peak_bytes for u in units)
    )
    with contextlib.suppress(OSError):
        atomic_write_text(entry / "build.json", json.dumps(asdict(report), indent=1) + "\n")
    return report


def build(*, force: bool = False, verbose: bool = True) -> Path:
    """Compile the module if the cache has no module this installation compiled; return its path.

    Raises :class:`NativeUnavailable` with the reason (no compiler, headers
    missing, the compiler's last lines of output, a cache that cannot be
    written or that another user could write) if it cannot be built.
    """
    key = _key()
    try:
        root = _cache_for_use(key)
        out = root / "native" / key / _module_name()
        return _build(root, out, key, force, verbose)
    except OSError as exc:
        where = cache_dir()
        raise NativeUnavailable(
            f"the native module cache {where} cannot be written ({exc}); set DSC_FRAMEWORK_CACHE "
            "to a writable folder, or use engine 'python'"
        ) from exc


def _build(root: Path, out: Path, key: str, force: bool, verbose: bool) -> Path:
    global last_build
    if out.is_file() and not force:
        problem = _entry_problem(out, key)
        if problem is None:
            return out
        _discard(out, problem)
    entry = out.parent
    _make_private(*_cache_chain(root, key))
    problem = _folders_problem(*_cache_chain(root, key))  # created by someone else meanwhile
    if problem is not None:
        raise NativeUnavailable(f"refusing the native module cache {root}: {problem}")
    with _file_lock(entry / ".lock"):
        if out.is_file() and not force and _entry_problem(out, key) is None:  # built by another process meanwhile
            return out
        tool = _toolchain()
        if out.is_file():
            out.unlink()
        last_build = _compile(tool, entry, out, key, verbose)
        if verbose:
            print(
                f"dsc_framework: built {out.name} in {last_build.seconds:.0f} s "
                f"(the largest compiler process peaked at {last_build.peak_bytes / 1e9:.2f} GB)",
                file=sys.stderr,
                flush=True,
            )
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
    """The compiled module (built first if needed, a module this installation did not
    compile replaced); :class:`NativeUnavailable` if it cannot be."""
    global _loaded, _failure
    with _lock:
        if _loaded is not None:
            return _loaded
        if _failure is not None:
            raise NativeUnavailable(_failure)
        try:
            key = _key()
            root = _cache_for_use(key)
            path = root / "native" / key / _module_name()
            if path.is_file():
                problem = _entry_problem(path, key)
                if problem is not None:
                    _discard(path, problem)
            if not path.is_file():
                if not build_if_missing:
                    raise NativeUnavailable(f"the native plant step is not built (run `dsc-sim build-native`): {path}")
                path = build(verbose=verbose)
            _loaded = _import(path)
        except NativeUnavailable as exc:
            if build_if_missing:
                _failure = str(exc)  # do not retry a failed build in every run
            raise
        except OSError as exc:
            _failure = f"the native module cache cannot be read ({exc}); use engine 'python'"
            raise NativeUnavailable(_failure) from exc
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
