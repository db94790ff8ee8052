"""The run driver below both pipelines: run context, resumable stage store, strict JSON,
figures, warnings capture.

It knows neither pipeline: ``f16.paper`` (``f16-robust reproduce``) and ``f16.study``
(``f16-robust study``) pass it their settings, their stages and their renderer.
"""

from .run import Context, recording_warnings, run_command, save_figure, to_json
from .store import (
    MANIFEST,
    STORE_FORMAT,
    DamagedStageError,
    OutputFolderError,
    StageStore,
    claim_folder,
    folder_owner,
    read_stage,
    write_text_atomic,
)

__all__ = ["MANIFEST", "STORE_FORMAT", "Context", "DamagedStageError", "OutputFolderError",
           "StageStore", "claim_folder", "folder_owner", "read_stage", "recording_warnings",
           "run_command", "save_figure", "to_json", "write_text_atomic"]
