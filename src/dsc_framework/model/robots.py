"""Robot specifications: which URDF a scenario names, and where its meshes are.

A *robot spec* is one string:

* a shipped name (``"paper_dual_arm"``, ``"planar_dual_arm_3link"``: every
  ``*.urdf`` of the package's ``urdf/`` folder, :func:`~.description.shipped_urdfs`);
* ``"example-robot-data:NAME"``: a robot of the optional ``example-robot-data``
  package (``pip install 'dsc_framework[robots]'``), by a short name of
  :data:`EXAMPLE_ROBOT_DATA` (``panda``, ``ur5`` ...) or by its path inside the
  package's ``robots/`` folder (``example-robot-data:ur_description/urdf/ur5_gripper.urdf``);
* a path to a URDF file (relative paths against ``base_dir``).

:func:`resolve_robot` turns a spec into a :class:`RobotSource` (the file and
the folders where ``package://`` mesh URIs resolve); :meth:`RobotSource.text`
is the URDF with every mesh filename made absolute, so the text alone (stored
in a run) draws the robot. Nothing is downloaded: example-robot-data is found
where pip installed it (or in the folder named by the environment variable
``DSC_EXAMPLE_ROBOT_DATA``, which holds its ``robots/`` folder).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from ..errors import ExampleRobotDataMissing, ModelError, NameNotFound, URDFNotFound
from .description import shipped_urdfs

__all__ = [
    "EXAMPLE_ROBOT_DATA",
    "ERD_PREFIX",
    "ExampleRobotDataMissing",
    "RobotSource",
    "example_robot_data_dir",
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

#: Short names of example-robot-data robots: path inside its ``robots/`` folder.
EXAMPLE_ROBOT_DATA: dict[str, str] = {
    "panda": "panda_description/urdf/panda.urdf",
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur5_gripper": "ur_description/urdf/ur5_gripper.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "z1": "z1_description/urdf/z1.urdf",
    "so100": "so_arm_description/urdf/so100.urdf",
    "so101": "so_arm_description/urdf/so101.urdf",
    "baxter": "baxter_description/urdf/baxter.urdf",
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum.urdf",
    "double_pendulum_continuous": "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
    "talos_left_arm": "talos_data/robots/talos_left_arm.urdf",
}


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
    example-robot-data short names (whether installed or not)."""
    return [*shipped_urdfs(), *(ERD_PREFIX + n for n in EXAMPLE_ROBOT_DATA)]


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
        NameNotFound: an unknown example-robot-data name (lists the valid ones).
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
        rel = EXAMPLE_ROBOT_DATA.get(name, name)
        path = root / "robots" / rel
        if name not in EXAMPLE_ROBOT_DATA and not (rel.endswith(".urdf") and path.is_file()):
            raise NameNotFound(name, EXAMPLE_ROBOT_DATA, kind="example-robot-data robot")
        if not path.is_file():  # pragma: no cover - a broken installation
            raise URDFNotFound(str(path))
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
