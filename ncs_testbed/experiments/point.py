"""One grid point of a sweep: its onset search, the single entry point a sweep's worker calls.

Kept apart from the sweep's bookkeeping (:mod:`ncs_testbed.experiments.sweep`) so that the local
pool and a Dask worker (:mod:`ncs_testbed.experiments.cluster`) run exactly the same function,
and so that a worker that keeps its node processes between runs can replace it in one place.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path
from typing import Any

from ncs_testbed.experiments.onset import OnsetError, find_onset, predictions, with_duration
from ncs_testbed.experiments.runner import RunSettings
from ncs_testbed.jsonable import finite_or_none

__all__ = ["run_point"]


def run_point(settings: RunSettings, out: Path, rtol: float) -> dict[str, Any]:
    """Find the onset of one grid point (its runs recorded under ``out/runs``); its result row.

    This is what a worker runs for a point, here or on a cluster. A point without an onset
    (no sign change of σ, a rejected fit, a failed run) is returned with its ``error``, not
    raised: one bad point must not stop a sweep.

    Parameters
    ----------
    settings : RunSettings
        The point's loop (its duration and fit start are set here from the predicted onset
        frequency, 6 periods).
    out : pathlib.Path
        The point's folder; recordings of an earlier, unfinished attempt in it are replaced.
    rtol : float
        Relative tolerance of the search.

    Returns
    -------
    dict
        :meth:`OnsetResult.as_dict` with ``runs`` as their number, or the predictions with the
        ``error``; ``wall_time_s`` either way.
    """
    t0 = time.monotonic()
    pred: dict[str, float] = {}
    # A worker that died mid-point leaves part of its runs; a retry starts from a clean folder.
    shutil.rmtree(out / "runs", ignore_errors=True)
    try:
        pred = predictions(settings)
        settings = with_duration(settings, pred["omega_sampled"], periods=6)
        result = find_onset(settings, out, workers=1, rtol=rtol, extras=False)
        d = result.as_dict()
        d["runs"] = len(result.runs)
    except (OnsetError, RuntimeError, ValueError) as exc:
        d = {
            "kp": settings.kp,
            "ki": settings.ki,
            "error": str(exc),
            "wall_time_s": time.monotonic() - t0,
            **pred,
        }
    return finite_or_none(d)
