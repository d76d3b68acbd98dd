"""``SimulationResult``: every time series of one run, with save/load.

A result is plain data: numpy arrays sampled at the control ticks plus a JSON
``meta`` dictionary (the settings used, the robot, the controller). It saves
to one ``.npz`` file (written atomically: temporary file, then rename) and
exports CSV.
"""

from __future__ import annotations

import csv
import io
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, import_pandas
from ..fileio import atomic_path, atomic_write_text
from ..names import shown

__all__ = ["SimulationResult", "FORMAT_VERSION"]

#: Version of the saved-run file layout.
FORMAT_VERSION = 1
#: Prefix of a signal's array name in a saved run (``signal:NAME``).
SIGNAL_PREFIX = "signal:"

#: Largest share of the machine's RAM a loaded run's arrays may take (our
#: choice, as a run's own budget: ``config.budget.MEMORY_FRACTION``).
LOAD_MEMORY_FRACTION = 0.25


def _machine_memory() -> int:
    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def _inflated_bytes(path: Path) -> tuple[int, str]:
    """Bytes the arrays of an ``.npz`` take once loaded, from each member's
    ``.npy`` header (shape and dtype; nothing is inflated but the headers),
    and the largest member's description."""
    total, largest, what = 0, -1, ""
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            with zf.open(info) as fh:
                version = np.lib.format.read_magic(fh)
                if version == (1, 0):
                    shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
                else:
                    shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
            size = int(np.prod(shape, dtype=object)) * dtype.itemsize
            total += size
            if size > largest:
                largest, what = size, f"{info.filename.removesuffix('.npy')} {tuple(shape)} {dtype}"
    return total, what


_ARRAYS = (
    "t",
    "q",
    "v",
    "q_ref",
    "v_ref",
    "a_ref",
    "tau",
    "disturbance",
    "tip_positions",
    "tip_references",
    "load_position",
    "load_reference",
    "contact_forces",
    "friction_use",
    "grasp_active",
    "lyapunov",
)


@dataclass
class SimulationResult:
    """Time series of one run, sampled at the control ticks (N samples).

    Attributes:
        t: tick times [s], shape (N,).
        q, v: measured configuration [nq] and velocity [nv] at each tick.
        q_ref, v_ref, a_ref: joint references [rad, rad/s, rad/s^2].
        tau: torque [N m] the controller commanded at the tick (held until the next).
        disturbance: W(t) [N m] at the tick, shape (N, nv).
        tip_positions: world positions [m] of the tool frames, shape (N, F, 3),
            frames named by ``meta["tool_frames"]``.
        tip_references: reference positions of the tool frames, shape (N, F, 3)
            (NaN where the reference is joint-space only).
        load_position, load_reference: load centre [m], shape (N, 3) (NaN without a load).
        contact_forces: force [N] the load applies to each tool frame, world
            axes, shape (N, 2, 3) (zero while the load is not held).
        friction_use: |tangential| / (mu normal) per contact, shape (N, 2).
        grasp_active: whether the load was held, shape (N,).
        lyapunov: V of eq. 21 for the dynamic surface controller (NaN otherwise).
        meta: JSON-serialisable settings: controller, scenario, robot
            (name, joint names, URDF text), tool frames, load size ...
        success: whether the run reached its last tick (False: it diverged and
            was truncated); None on construction: ``meta["success"]`` (default True).
        message: why the run stopped early ("" on success); None on
            construction: ``meta["message"]`` (default "").
        signals: further per-tick series by name, each of shape (N, ...): a
            controller's own signals (``Controller.signals()``, e.g. the adaptive
            controllers' parameter estimates) and the contact plant's records
            (``load_quaternion``, ``contact_normal``, ``contact_state`` ...).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    tau: np.ndarray
    disturbance: np.ndarray
    tip_positions: np.ndarray
    tip_references: np.ndarray
    load_position: np.ndarray
    load_reference: np.ndarray
    contact_forces: np.ndarray
    friction_use: np.ndarray
    grasp_active: np.ndarray
    lyapunov: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)
    #: q - q_ref on the configuration manifold [rad], shape (N, nv) (``pin.difference``;
    #: None: the plain difference, right when nq == nv).
    q_error: np.ndarray | None = None
    success: bool | None = None
    message: str | None = None
    signals: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.success is None:
            self.success = bool(self.meta.get("success", True))
        if self.message is None:
            self.message = str(self.meta.get("message", ""))
        self.success = bool(self.success)

    # ------------------------------------------------------------ derived series
    @property
    def controller(self) -> str:
        """The controller's registry name (``meta["controller"]``: "dsc", "smc" ...)."""
        return str(self.meta.get("controller", "?"))

    @property
    def name(self) -> str:
        """The run's name: the scenario's ``[controllers] run`` entry that made
        it (``meta["run"]``, e.g. "smc_tuned"), else the controller's name."""
        run = self.meta.get("run")
        return str(run) if isinstance(run, str) and run else self.controller

    @property
    def tool_frames(self) -> list[str]:
        return list(self.meta.get("tool_frames", []))

    @property
    def joint_error(self) -> np.ndarray:
        """q - q_ref [rad], shape (N, nv): the manifold difference recorded by the
        simulation (continuous and free joints), else the plain difference."""
        return self.q_error if self.q_error is not None else self.q - self.q_ref

    @property
    def tip_error(self) -> np.ndarray:
        """Distance [m] of each tool frame from its reference, shape (N, F)."""
        return np.linalg.norm(self.tip_positions - self.tip_references, axis=-1)

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else float("nan")

    # ------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the run to ``path`` (``.npz``), atomically."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
        arrays = {name: np.asarray(getattr(self, name)) for name in _ARRAYS}
        if self.q_error is not None:
            arrays["q_error"] = np.asarray(self.q_error)
        arrays["success"], arrays["message"] = np.array(bool(self.success)), np.array(str(self.message))
        for name, series in self.signals.items():
            arrays[SIGNAL_PREFIX + name] = np.asarray(series)
        meta = json.dumps({"format_version": FORMAT_VERSION, **self.meta})
        with atomic_path(path, suffix=".npz") as tmp:
            np.savez_compressed(tmp, meta=np.array(meta), **arrays)  # type: ignore[arg-type]
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> SimulationResult:
        """Read a run written by :meth:`save`; :class:`InputError` if the file
        is missing, corrupt or not a saved run."""
        path = Path(path)
        if path.is_dir():
            raise InputError(
                f"{str(path)!r} is a folder, not a run file", key="run", value=str(path), valid="a saved run (.npz)"
            )
        if not path.is_file():
            raise InputError(
                f"run file not found: {str(path)!r}", key="run", value=str(path), valid="a saved run (.npz)"
            )

        def not_a_run(why: str) -> InputError:
            return InputError(
                f"{str(path)!r} is not a saved run: {why}", key="run", value=str(path), valid="a run file of dsc-sim"
            )

        try:
            if not zipfile.is_zipfile(path):
                raise InputError(
                    f"cannot read run file {str(path)!r}: not an .npz archive",
                    key="run",
                    value=str(path),
                    valid="a saved run (.npz)",
                )
            try:
                need, largest = _inflated_bytes(path)
            except (ValueError, KeyError, OSError, zipfile.BadZipFile, EOFError) as err:
                raise not_a_run(f"a member is not a numpy array ({shown(str(err))})") from None
            limit = LOAD_MEMORY_FRACTION * _machine_memory()
            if need > limit:
                raise InputError(
                    f"run file {str(path)!r} would take {need / 2**30:.3g} GiB once loaded (largest array: "
                    f"{largest}); the limit is {100 * LOAD_MEMORY_FRACTION:g} % of this machine's RAM "
                    f"({limit / 2**30:.3g} GiB): too large to load here",
                    key="run",
                    value=str(path),
                    valid=f"a saved run of at most {limit / 2**30:.3g} GiB",
                )
            with np.load(path, allow_pickle=False) as z:
                missing = [n for n in (*_ARRAYS, "meta") if n not in z.files]
                if missing:
                    raise not_a_run(f"missing {missing}")
                arrays: dict[str, Any] = {n: np.array(z[n]) for n in _ARRAYS}
                if "q_error" in z.files:
                    arrays["q_error"] = np.array(z["q_error"])
                signals = {n[len(SIGNAL_PREFIX) :]: np.array(z[n]) for n in z.files if n.startswith(SIGNAL_PREFIX)}
                outcome: dict[str, Any] = {}  # files written before these fields: derived from meta
                if "success" in z.files and "message" in z.files:
                    outcome = {"success": bool(z["success"]), "message": str(z["message"])}
                meta = json.loads(str(z["meta"]))
        except InputError:
            raise
        except ValueError as err:
            if "allow_pickle" in str(err):  # numpy's hint would invite loading untrusted pickles
                raise not_a_run("it holds Python objects, which a saved run never does") from None
            raise not_a_run(str(err)) from None
        except (OSError, zipfile.BadZipFile, EOFError, json.JSONDecodeError) as err:
            raise InputError(
                f"cannot read run file {str(path)!r}: {err}", key="run", value=str(path), valid="a saved run (.npz)"
            ) from None
        if not isinstance(meta, dict):
            raise not_a_run(f"its meta is a JSON {type(meta).__name__}, not an object")
        version = meta.pop("format_version", None)
        if version != FORMAT_VERSION:
            raise InputError(
                f"{str(path)!r} has run format {version!r}; this version reads {FORMAT_VERSION}",
                key="format_version",
                value=version,
                valid=FORMAT_VERSION,
            )
        return cls(**arrays, meta=meta, **outcome, signals=signals)

    def columns(self) -> list[tuple[str, np.ndarray]]:
        """The run as named columns, one value per tick: ``t``; ``q[<joint>]``,
        ``q_ref[<joint>]``, ``v[<joint>]``, ``v_ref[<joint>]``, ``tau[<joint>]``,
        ``disturbance[<joint>]`` (``q`` by index when nq != nv); each tool
        frame's ``<frame>.x`` ... and ``<frame>.ref_x`` ...; ``load.x`` ...;
        ``friction_use[<k>]``; ``grasp_active``; ``lyapunov``; then every
        numeric signal (``name`` or ``name[<i>]``). The columns of
        :meth:`to_csv` and :meth:`to_dataframe`."""
        cols: list[tuple[str, np.ndarray]] = [("t", self.t)]
        joint_names = self.meta.get("robot", {}).get("joint_names") or [str(i) for i in range(self.v.shape[1])]
        nq_names = joint_names if self.q.shape[1] == len(joint_names) else [str(i) for i in range(self.q.shape[1])]
        for name, arr, names in (
            ("q", self.q, nq_names),
            ("q_ref", self.q_ref, nq_names),
            ("v", self.v, joint_names),
            ("v_ref", self.v_ref, joint_names),
            ("tau", self.tau, joint_names),
            ("disturbance", self.disturbance, joint_names),
        ):
            cols += [(f"{name}[{n}]", arr[:, i]) for i, n in enumerate(names)]
        for k, frame in enumerate(self.tool_frames):
            for i, ax in enumerate("xyz"):
                cols.append((f"{frame}.{ax}", self.tip_positions[:, k, i]))
                cols.append((f"{frame}.ref_{ax}", self.tip_references[:, k, i]))
        for i, ax in enumerate("xyz"):
            cols.append((f"load.{ax}", self.load_position[:, i]))
        for k in range(self.friction_use.shape[1]):
            cols.append((f"friction_use[{k}]", self.friction_use[:, k]))
        cols.append(("grasp_active", self.grasp_active.astype(float)))
        cols.append(("lyapunov", self.lyapunov))
        for name, series in self.signals.items():
            flat = np.asarray(series).reshape(len(self.t), -1)
            if flat.dtype.kind in "biuf":
                cols += [(f"{name}[{i}]" if flat.shape[1] > 1 else name, flat[:, i]) for i in range(flat.shape[1])]
        return cols

    def to_dataframe(self) -> Any:
        """The run as a pandas ``DataFrame``: one row per tick, the named
        columns of :meth:`columns` (``t``, ``q[<joint>]``, ``tau[<joint>]`` ...),
        with :attr:`name` as its ``attrs["run"]``.

        Raises:
            MissingDependency: pandas is not installed (``pip install pandas``,
                or ``pip install 'dsc_framework[pandas]'``).
        """
        pd = import_pandas("SimulationResult.to_dataframe()")
        frame = pd.DataFrame({name: np.asarray(values) for name, values in self.columns()})
        frame.attrs["run"] = self.name
        return frame

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Export the time series as CSV (one row per tick, the columns of :meth:`columns`), atomically."""
        cols = self.columns()
        data = np.column_stack([c[1] for c in cols])
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")  # a name with a comma, quote or newline is quoted
        writer.writerow([c[0] for c in cols])
        buf.writelines(",".join(f"{x:.10g}" for x in row) + "\n" for row in data)  # numbers need no quoting
        return atomic_write_text(path, buf.getvalue())
