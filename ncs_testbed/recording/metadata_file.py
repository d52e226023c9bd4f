"""Write a run's ``ncs_testbed.run`` metadata next to its logs, for the recorder to embed.

The file's place is known without computing it (:func:`metadata_path`), so that a lockstep
launcher can start the node processes first and write the file while they start: its content
(the exact margins) needs the theory's imports, 0.6–0.9 s of CPU in a fresh process (measured
on a 2-core host), and the recorder of a lockstep run waits for the file before it says it is
ready (:mod:`ncs_testbed.ros.recorder`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ncs_testbed.spec import LoopSpec
    from ncs_testbed.structure_spec import StructureSpec

__all__ = ["metadata_path", "write_metadata"]


def metadata_path(out_dir: Path) -> Path:
    """Where :func:`write_metadata` puts the metadata of a run in ``out_dir``."""
    return out_dir / "run_metadata.json"


def write_metadata(spec: LoopSpec | StructureSpec, out_dir: Path) -> Path:
    """The metadata of a run of ``spec`` as ``out_dir/run_metadata.json``; returns the path.

    The file appears whole or not at all (written aside, then renamed), so that a recorder that
    polls for it never reads half of it.
    """
    # Imported here: naming the file (above) must not pay for the theory.
    from ncs_testbed.recording.metadata import run_metadata
    from ncs_testbed.recording.structure_metadata import structure_metadata
    from ncs_testbed.structure_spec import StructureSpec

    data = structure_metadata(spec) if isinstance(spec, StructureSpec) else run_metadata(spec)
    path = metadata_path(out_dir)
    part = path.with_name(path.name + ".part")
    part.write_text(json.dumps(data, indent=2, allow_nan=False))
    os.replace(part, path)
    return path
