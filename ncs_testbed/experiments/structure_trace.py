"""A structure recording as arrays: storey states on their sample grid, forces, ground motion.

The plant publishes every storey's displacement and velocity on ``structure/state`` at each
sample instant (header stamp), the force it applied arrives on ``structure/command`` (logged at
its arrival, which in lockstep is exactly the instant the plant applies it), and the ground
acceleration it applied on ``structure/ground``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ncs_testbed.recording.arrays import load

__all__ = ["StructureTrace", "load_structure"]

STATE = "/structure/state"
COMMAND = "/structure/command"
GROUND = "/structure/ground"


@dataclass
class StructureTrace:
    """One structure run's signals (times in s from ``start_ns``).

    Attributes
    ----------
    t : numpy.ndarray
        Sample instants, s.
    x, v : numpy.ndarray
        Storey displacements (m) and velocities (m/s), shape (samples, storeys).
    force_t, force : numpy.ndarray
        Arrival instants (s) of the commands at the plant and their forces (N).
    ground_t, ground : numpy.ndarray
        Sample instants (s) and the ground acceleration applied from each (m/s²).
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    force_t: np.ndarray
    force: np.ndarray
    ground_t: np.ndarray
    ground: np.ndarray

    @property
    def n(self) -> int:
        """Number of storeys."""
        return int(self.x.shape[1])

    def force_at_samples(self) -> np.ndarray:
        """The force held over [t_i, t_{i+1}) as it stood at each sample instant t_i, N."""
        if not len(self.force_t):
            return np.zeros_like(self.t)
        # A command arriving at a sample instant acts after that sample (zero-order hold).
        i = np.searchsorted(self.force_t, self.t, side="left") - 1
        return np.where(i >= 0, self.force[np.maximum(i, 0)], 0.0)


def _columns(fields: dict[str, np.ndarray], name: str) -> np.ndarray:
    cols = sorted(
        (int(k[len(name) + 1 : -1]), v) for k, v in fields.items() if k.startswith(f"{name}[")
    )
    if not cols:  # one storey: the array has one element, kept as the plain field
        return np.asarray(fields[name], dtype=float)[:, None]
    return np.column_stack([v for _, v in cols]).astype(float)


def load_structure(path: str | Path, start_ns: int = 0, namespace: str = "") -> StructureTrace:
    """The structure signals of the recording ``path``, from ``start_ns`` on.

    ``namespace`` is the run's absolute namespace ("" for the root, else ``/NS``): its topics
    are recorded under it.

    Raises
    ------
    RuntimeError
        If the recording holds no storey states.
    """
    ns = namespace.rstrip("/")
    rec = load(Path(path), [ns + STATE, ns + COMMAND, ns + GROUND])
    state = rec.topics.get(ns + STATE)
    if state is None or len(state) < 2:
        raise RuntimeError(f"{path}: the recording has no structure states")
    stamps = state.stamp_ns if state.stamp_ns is not None else state.log_time_ns
    keep = stamps >= start_ns
    t = (stamps[keep] - start_ns) * 1e-9
    x = _columns(state.fields, "position")[keep]
    v = _columns(state.fields, "velocity")[keep]
    command = rec.topics.get(ns + COMMAND)
    if command is not None and len(command):
        force_t = (command.log_time_ns - start_ns) * 1e-9
        force = np.asarray(command.fields["effort"], dtype=float)
    else:
        force_t, force = np.zeros(0), np.zeros(0)
    ground = rec.topics.get(ns + GROUND)
    if ground is not None and len(ground):
        g_stamps = ground.stamp_ns if ground.stamp_ns is not None else ground.log_time_ns
        ground_t = (g_stamps - start_ns) * 1e-9
        accel = np.asarray(ground.fields["accel.linear.x"], dtype=float)
    else:
        ground_t, accel = np.zeros(0), np.zeros(0)
    return StructureTrace(t, x, v, force_t, force, ground_t, accel)
