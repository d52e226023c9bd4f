"""Faults in the structure loop: a killed node, a frozen controller (the plant's watchdog).

A killed node ends the run naming it; a frozen controller puts the plant in its safe state (the
command watchdog) and ends a wall run naming it.

The structure nodes are built on the same node shell as the motor loop's: the same liveness
watch (:mod:`ncs_testbed.liveness`) and the same lockstep protocol, so these cases check that
they inherit both. No Fast DDS shared-memory entry is left in /dev/shm by the killed nodes
(the loop runs over UDP only).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ncs_testbed.margins.structure.layout import Sensor
from ncs_testbed.recording.arrays import load
from ncs_testbed.ros.lockstep_run import LockstepRunError, run_lockstep
from ncs_testbed.structure_spec import StructureSpec
from tests.integration.helpers import fast_dds_shm_names

pytestmark = [pytest.mark.integration, pytest.mark.robustness]

EXE = str(Path(sys.executable).parent / "ncs-testbed")
TWO = (Sensor(4, 1.0, 0.018), Sensor(2, 0.5, 0.0))


@pytest.mark.parametrize("name", ["shear_frame_sim", "structure_controller", "channel_2"])
def test_a_killed_structure_node_ends_a_lockstep_run_naming_it(tmp_path, name):
    before = fast_dds_shm_names()
    spec = StructureSpec(sensors=TWO, time_mode="lockstep", duration=3600.0,
                         record=str(tmp_path / "run.mcap"))  # fmt: skip
    t0 = time.monotonic()
    with pytest.raises(LockstepRunError) as info:
        run_lockstep(spec, tmp_path, on_started=lambda group: group.kill(name))
    assert f"node {name} exited with code -9" in str(info.value)
    assert time.monotonic() - t0 < 60  # teardown of the others, never the hour of the run
    assert fast_dds_shm_names() - before == set()


def test_a_frozen_controller_trips_the_watchdog_and_ends_the_wall_run_naming_it(tmp_path):
    out, mcap = tmp_path / "run", tmp_path / "run.mcap"
    proc = subprocess.Popen(
        [EXE, "run", "--system", "structure", "--rate-hz", "250", "--sensor", "4:1:0.018",
         "--sensor", "2:0.5:0", "--initial-velocity", "0,0,0,0,0.1", "--duration", "60",
         "--record", str(mcap), "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "processes.json").is_file():
                break
            time.sleep(0.2)
        # Every node is started; discovery and the first commands take a few s on a slow host.
        time.sleep(10.0)
        assert proc.poll() is None, proc.communicate()[1]
        pids = json.loads((out / "processes.json").read_text())
        os.kill(pids["structure_controller"], signal.SIGSTOP)
        stopped_ns = time.time_ns()
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 1, err
    assert "structure_controller: controller is not responding" in err
    assert "shear_frame_sim: structure is not responding" not in err
    # The plant went to its safe state: the watchdog (0.5 s) zeroed the force, and every state
    # after that shows it (the recording, cut at teardown, still reads).
    rec = load(mcap, ["/structure/state", "/diagnostics"])
    key = "shear_frame_sim: structure/watchdog_expiries"
    expiries = rec.topics["/diagnostics"].fields[key]
    assert np.nanmax(expiries) >= 1
    state = rec.topics["/structure/state"]
    late = state.stamp_ns > stopped_ns + 2_000_000_000  # 2 s after the stop: watchdog + margin
    assert late.any()
    assert np.all(state.fields["effort[3]"][late] == 0.0)  # the force at storey 4
