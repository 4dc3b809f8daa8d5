"""``python -m checkvalve.schemas``: write the JSON Schema of every result file beside this module.

One ``<file stem>.schema.json`` per stage kind's main result file (``cd_fit.schema.json`` for
``cd_fit.json``, ...) and ``stage.schema.json`` for the stage records; run it after changing a record.
"""

from __future__ import annotations

import json

from checkvalve.report.coverage import CoverageSummary
from checkvalve.schemas import schema_path
from checkvalve.workflow.results import STAGE_RESULTS
from checkvalve.workflow.runner import RESULT_FILE, StageResult

__all__ = ["SCHEMAS", "main"]

#: schema name (the result file's stem) -> the record it describes
SCHEMAS = {RESULT_FILE[kind].removesuffix(".json"): cls for kind, cls in STAGE_RESULTS.items()} | {
    "stage": StageResult,
    "coverage": CoverageSummary,
}


def main() -> None:
    for name, cls in SCHEMAS.items():
        path = schema_path(name)
        path.write_text(json.dumps(cls.json_schema(), indent=2) + "\n")
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
