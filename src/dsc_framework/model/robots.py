"""Robot specifications: which URDF a scenario names, and where its meshes are.

A *robot spec* is one string:

* a shipped name (``"paper_dual_arm"``, ``"planar_dual_arm_3link"``: every
  ``*.urdf`` of the package's ``urdf/`` folder, :func:`~.description.shipped_urdfs`);
* ``"example-robot-data:NAME"``: a robot of the optional ``example-robot-data``
  package (``pip install 'dsc_framework[robots]'``), by a short name
  (:func:`example_robot_data_robots`: ``panda``, ``ur5``, ``tiago_no_hand`` ...,
  one for every robot URDF the installed package ships) or by its path inside
  the package's ``robots/`` folder (``example-robot-data:ur_description/urdf/ur5_gripper.urdf``);
* a path to a URDF file (relative paths against ``base_dir``).

:func:`resolve_robot` turns a spec into a :class:`RobotSource` (the file and
the folders where ``package://`` mesh URIs resolve); :meth:`RobotSource.text`
is the URDF with every mesh filename made absolute, so the text alone (stored
in a run) draws the robot. Nothing is downloaded: example-robot-data is found
where pip installed it (or in the folder named by the environment variable
``DSC_EXAMPLE_ROBOT_DATA``, which holds its ``robots/`` folder).
"""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from ..errors import ExampleRobotDataMissing, ModelError, NameNotFound, URDFNotFound
from .description import shipped_urdfs

__all__ = [
    "ERD_PREFIX",
    "ExampleRobotDataMissing",
    "RobotSource",
    "example_robot_data_dir",
    "example_robot_data_robots",
    "has_example_robot_data",
    "absolute_mesh_paths",
    "resolve_mesh",
    "resolve_robot",
    "robot_specs",
]

#: Prefix of a spec naming an example-robot-data robot.
ERD_PREFIX = "example-robot-data:"
#: The pip requirement that provides example-robot-data (the package's ``robots`` extra).
ERD_REQUIREMENT = "example-robot-data"
#: Environment variable naming an example-robot-data folder (the one holding ``robots/``).
ERD_ENV = "DSC_EXAMPLE_ROBOT_DATA"


def example_robot_data_dir() -> Path | None:
    """The installed example-robot-data folder (the one holding ``robots/``), or None."""
    env = os.environ.get(ERD_ENV)
    if env:
        p = Path(env)
        return p if (p / "robots").is_dir() else None
    try:
        dist = metadata.distribution(ERD_REQUIREMENT)
    except metadata.PackageNotFoundError:
        return None
    root = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data")))
    return root if (root / "robots").is_dir() else None


def has_example_robot_data() -> bool:
    """Whether example-robot-data is installed (its robots can be resolved)."""
    return example_robot_data_dir() is not None


#: Folder-name endings dropped when a package's folder names a robot (``anymal_c_simple_description``).
_PACKAGE_SUFFIXES = ("_description", "_data")


def example_robot_data_robots(root: str | os.PathLike[str] | None = None) -> dict[str, str]:
    """Every robot of the installed example-robot-data by its short name: name
    -> the URDF's path inside the ``robots/`` folder (sorted by name; empty
    without the package).

    Derived from the package's files, so a new version's robots are there
    without a change here. The rules (our choice):

    * a robot is a ``*.urdf`` file under ``robots/`` with at least one
      ``<link``; its short name is the file's name without ``.urdf``
      (``tiago_no_hand``, ``panda``, ``so100``);
    * a name ending in ``_robot`` also answers without it, as the UR
      arms are called (``ur5`` = ``ur5_robot.urdf``), unless another file
      holds that name;
    * a file name that two packages ship (``anymal.urdf`` of
      ``anymal_b_simple_description`` and of ``anymal_c_simple_description``)
      names neither; each is named after its package without
      ``_description`` (``anymal_b_simple``), or as ``PACKAGE_FILE`` when
      the package's name does not start with the file's.

    Args:
        root: the folder holding ``robots/`` (default: :func:`example_robot_data_dir`).
    """
    base = Path(root) if root is not None else example_robot_data_dir()
    if base is None:
        return {}
    return dict(_erd_robots(str(Path(base).resolve())))


@functools.lru_cache(maxsize=4)
def _erd_robots(base: str) -> tuple[tuple[str, str], ...]:
    robots = Path(base) / "robots"
    by_stem: dict[str, list[str]] = {}
    for path in sorted(robots.rglob("*.urdf")):
        try:
            text = path.read_text(encoding="utf-8", errors="replace")
        except OSError:  # pragma: no cover - an unreadable file of a broken installation
            continue
        if "<link" not in text:  # an empty shell (ur3.urdf holds no robot)
            continue
        rel = path.relative_to(robots).as_posix()
        by_stem.setdefault(path.name[: -len(".urdf")], []).append(rel)
    names: dict[str, str] = {}
    for stem, rels in by_stem.items():
        if len(rels) == 1:
            names[stem] = rels[0]
            continue
        for rel in rels:
            package = rel.split("/", 1)[0]
            for suffix in _PACKAGE_SUFFIXES:
                package = package.removesuffix(suffix)
            names[package if package.startswith(stem) else f"{package}_{stem}"] = rel
    for stem, rel in list(names.items()):
        short = stem.removesuffix("_robot")
        if short != stem and short not in names and short not in by_stem:
            names[short] = rel
    return tuple(sorted(names.items()))


def _erd_refusal(name: str, root: Path) -> NameNotFound:
    """The refusal of an unknown example-robot-data name: every short name and the path form."""
    robots = example_robot_data_robots(root)
    several = [n for n, rel in robots.items() if Path(rel).name == f"{name}.urdf"]
    hints = [f"{name}.urdf is the file of several robots: {', '.join(several)}"] if len(several) > 1 else []
    hints.append(
        f"or the path of a URDF inside {root / 'robots'}: {ERD_PREFIX}PACKAGE/.../FILE.urdf, "
        f"e.g. {ERD_PREFIX}ur_description/urdf/ur5_joint_limited_robot.urdf"
    )
    return NameNotFound(name, robots, kind="example-robot-data robot", limit=len(robots), hint="; ".join(hints))


@dataclass(frozen=True)
class RobotSource:
    """A resolved robot spec.

    Attributes:
        spec: the spec as given.
        path: the URDF file.
        package_dirs: folders where ``package://PKG/...`` URIs resolve (``PKG``
            is a sub-folder of one of them).
        kind: "shipped", "example-robot-data" or "file".
    """

    spec: str
    path: Path
    package_dirs: tuple[Path, ...] = ()
    kind: str = "file"

    def text(self) -> str:
        """The URDF text with every mesh filename absolute (see :func:`absolute_mesh_paths`)."""
        try:
            raw = self.path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise ModelError(f"cannot read URDF {str(self.path)!r}: {err}") from err
        return absolute_mesh_paths(raw, self.path.parent, self.package_dirs)


def robot_specs() -> list[str]:
    """Every spec that names a robot without a path: shipped names, then the
    example-robot-data short names (when the package is installed)."""
    return [*shipped_urdfs(), *(ERD_PREFIX + n for n in example_robot_data_robots())]


def resolve_robot(
    spec: str, base_dir: str | os.PathLike[str] | None = None, package_dirs: Sequence[str | os.PathLike[str]] = ()
) -> RobotSource:
    """Resolve a robot spec (see the module docstring).

    Args:
        spec: a shipped name, ``example-robot-data:NAME`` or a URDF path.
        base_dir: folder that relative paths are taken from (default: the
            current folder).
        package_dirs: extra folders for ``package://`` URIs.

    Raises:
        ExampleRobotDataMissing: an example-robot-data spec without the package.
        NameNotFound: an unknown example-robot-data name (lists the short names
            and the path form).
        URDFNotFound: neither a shipped name nor an existing file (the message
            lists the shipped names).
    """
    if not isinstance(spec, str) or not spec:
        raise ModelError(f"a robot spec must be a non-empty string, got {spec!r}")
    extra = tuple(Path(p) for p in package_dirs)
    shipped = shipped_urdfs()
    if spec in shipped:
        return RobotSource(spec, shipped[spec], extra, "shipped")
    if spec.startswith(ERD_PREFIX):
        name = spec[len(ERD_PREFIX) :]
        root = example_robot_data_dir()
        if root is None:
            raise ExampleRobotDataMissing(spec, ERD_REQUIREMENT, ERD_ENV)
        rel = example_robot_data_robots(root).get(name, name)
        path = root / "robots" / rel
        inside = (root / "robots").resolve()
        if not (rel.endswith(".urdf") and path.is_file() and path.resolve().is_relative_to(inside)):
            raise _erd_refusal(name, root)
        return RobotSource(spec, path, (root.parent, *extra), "example-robot-data")
    path = Path(spec)
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    if not path.is_file():
        raise URDFNotFound(
            spec,
            f"neither a shipped robot ({', '.join(shipped)}), nor {ERD_PREFIX}NAME, nor an existing file"
            + (f" relative to {str(base_dir)!r}" if base_dir is not None and not Path(spec).is_absolute() else ""),
        )
    return RobotSource(spec, path.resolve(), extra, "file")


def resolve_mesh(filename: str, base_dir: Path | None, package_dirs: Sequence[Path]) -> str:
    """An absolute path for a URDF mesh filename, or the filename unchanged if
    it cannot be found (drawing then reports it; the dynamics never need it)."""
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        pkg, _, sub = rest.partition("/")
        for d in package_dirs:
            for cand in (d / pkg / sub, d / sub if d.name == pkg else None):
                if cand is not None and cand.is_file():
                    return str(cand.resolve())
        return filename
    if filename.startswith("file://"):
        return filename[len("file://") :]
    p = Path(filename)
    if not p.is_absolute() and base_dir is not None:
        cand = base_dir / p
        if cand.is_file():
            return str(cand.resolve())
    return filename


def absolute_mesh_paths(
    text: str, base_dir: str | os.PathLike[str] | None, package_dirs: Sequence[str | os.PathLike[str]] = ()
) -> str:
    """URDF text with every ``<mesh filename>`` that can be found made an
    absolute path: ``package://PKG/sub`` looked up as ``DIR/PKG/sub`` in
    ``package_dirs``, relative paths against ``base_dir``, ``file://`` stripped.
    The rest of the text is unchanged (only the filename attributes are edited)."""
    import re

    base = Path(base_dir) if base_dir is not None else None
    dirs = [Path(d) for d in package_dirs]

    def fix(m: re.Match[str]) -> str:
        quote, name = m.group(2), m.group(3)
        new = resolve_mesh(name, base, dirs)
        return f"{m.group(1)}{quote}{new}{quote}"

    return re.sub(r"(<mesh\b[^>]*?\bfilename\s*=\s*)([\"'])(.*?)\2", fix, text, flags=re.S)
