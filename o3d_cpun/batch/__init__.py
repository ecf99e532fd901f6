"""Batches: many scans through one configuration, files on disk or clouds in memory.

:mod:`.job` says what a job is and :mod:`.jobs` runs one (read, complete, write, report);
:mod:`.plan` maps an input tree to its outputs, checked by :mod:`.paths` before any work;
:mod:`.pool` runs jobs on worker processes, :mod:`.runner` the whole batch (local or on
Dask, :func:`run_batch`), :mod:`.resume` the report's completion record that ``--resume``
checks, :mod:`.summary` the summary CSV, and :mod:`.many` the same pool on in-memory
clouds (:func:`complete_many`). It may import everything below it (core, io, adapter,
mesh, review, base modules); only the CLI imports it.
"""

from ..errors import WorkerDiedError
from .job import Job, JobOptions, Outcome
from .jobs import OutputPathError, is_complete, run_job, sha256
from .many import Failure, complete_many
from .plan import INDEX_NAME, MESH_SUFFIX, NoInputsError, check_plan, plan_jobs
from .pool import available_cores, exit_status, run_local, threads_per_worker
from .runner import BatchResult, run_batch, write_json
from .summary import SUMMARY_FIELDS, write_summary

__all__ = ["Job", "JobOptions", "Outcome", "BatchResult", "NoInputsError", "OutputPathError",
           "WorkerDiedError", "plan_jobs", "check_plan", "run_job", "run_batch", "run_local",
           "is_complete", "write_summary", "write_json", "threads_per_worker",
           "available_cores", "exit_status", "sha256", "SUMMARY_FIELDS", "MESH_SUFFIX",
           "INDEX_NAME", "complete_many", "Failure"]
