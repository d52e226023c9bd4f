"""Write a run's ``ncs_testbed.run`` metadata next to its logs, for the recorder to embed."""

from __future__ import annotations

import json
from pathlib import Path

from ncs_testbed.recording.metadata import run_metadata
from ncs_testbed.recording.structure_metadata import structure_metadata
from ncs_testbed.spec import LoopSpec
from ncs_testbed.structure_spec import StructureSpec

__all__ = ["write_metadata"]


def write_metadata(spec: LoopSpec | StructureSpec, out_dir: Path) -> Path:
    """The metadata of a run of ``spec`` as ``out_dir/run_metadata.json``; returns the path."""
    data = structure_metadata(spec) if isinstance(spec, StructureSpec) else run_metadata(spec)
    path = out_dir / "run_metadata.json"
    path.write_text(json.dumps(data, indent=2, allow_nan=False))
    return path
