"""`wbc schema`: the JSON Schemas of the files a user writes, for TOML editors.

Each is written from the one schema (wbc.base.schema) of its file kind: the scenario
(tasks/NAME.toml), the rig (robots/NAME.toml) and the sweep. Taplo and Even Better TOML take
them by a first-line directive ``#:schema ./schemas/scenario.schema.json`` or by a rule of a
``.taplo.toml`` (README, "Editing files with a schema").
"""

from __future__ import annotations

import json
from pathlib import Path

from ..base.files import atomic_write, check_output_folder
from ..core.robot import rig_json_schema
from ..lab.scenario import scenario_json_schema
from .sweep import sweep_json_schema

SCHEMAS = {"scenario": scenario_json_schema, "rig": rig_json_schema, "sweep": sweep_json_schema}


def write_schemas(out: Path) -> list[Path]:
    """Write KIND.schema.json into `out` for every file kind (SCHEMAS); their paths."""
    check_output_folder(out)
    paths = []
    for kind, make in SCHEMAS.items():
        text = json.dumps(make(), indent=2) + "\n"
        path = out / f"{kind}.schema.json"
        atomic_write(path, lambda fh, text=text: fh.write(text.encode()))
        paths.append(path)
    return paths
