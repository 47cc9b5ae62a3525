"""Input/output: datasets (NetCDF/Zarr), checkpoints, run summaries."""

from chuteflow.io.checkpoint import CheckpointWriter, load_checkpoint, save_checkpoint
from chuteflow.io.dataset import DatasetWriter, RunResult, open_run, snapshot_dataset

__all__ = ["DatasetWriter", "CheckpointWriter", "open_run", "RunResult", "snapshot_dataset",
           "save_checkpoint", "load_checkpoint"]
