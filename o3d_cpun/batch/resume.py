"""The completion record: the report keys that tie a report to its input, output and the
files beside it, written by every job (:func:`completion_record`) and checked by
``batch --resume`` (:func:`is_complete`).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any, Sequence

from ..atomic import to_jsonable
from ..config import CompletionConfig
from ..core.models.schedule import thread_cap
from .job import Job, JobOptions

__all__ = ["completion_record", "is_complete", "sha256"]

#: Bytes read at a time when hashing a file.
_CHUNK = 1 << 20


def completion_record(job: Job, options: JobOptions, notes: Sequence[str], input_sha256: str,
                      input_bytes: int, note: str = "",
                      written: Job | None = None) -> dict[str, Any]:
    """The report keys that tie a report to its input, output and the files beside it
    (mesh, preview, html: the name and SHA-256 of each one written), checked on resume.
    ``written``: the same job with the paths its files were written to (temporary names
    beside the destinations), when they are not yet in place."""
    w = job if written is None else written
    extras: dict[str, Any] = {}
    for (what, p), (_, wp) in zip(job.extras(), w.extras()):
        extras[what] = Path(p).name
        extras[f"{what}_sha256"] = sha256(wp)
    return {
        "input": job.rel,
        "input_bytes": input_bytes,
        "input_sha256": input_sha256,
        "sample": options.sample,
        "output": Path(job.output).name if job.output else None,
        "output_bytes": Path(w.output).stat().st_size if job.output else None,
        "output_sha256": sha256(w.output) if job.output else None,
        "completed_color": to_jsonable(options.completed_color),
        "observed_color": to_jsonable(options.observed_color),
        "warnings": list(notes),
        "note": note,
        "threads": thread_cap(),
        **extras,
    }


def is_complete(job: Job, options: JobOptions) -> bool:
    """True when the job's output and report (and its mesh, preview and page, where
    wanted) exist, the report parses, names the output, matches the output's and the
    input's size and SHA-256 (and the name and SHA-256 of each wanted mesh, preview and
    page), and was made with the same sample, colours and configuration (threads aside)."""
    if not job.report:
        return False
    o = Path(job.output)
    if not all(os.path.isfile(p) for _, p in job.extras()):
        return False
    try:
        rep = json.loads(Path(job.report).read_text(encoding="utf-8"))
        if not (isinstance(rep, dict) and rep.get("output") == o.name
                and rep.get("output_bytes") == o.stat().st_size
                and rep.get("input_bytes") == os.path.getsize(job.source)
                and rep.get("sample") == options.sample
                and rep.get("completed_color") == to_jsonable(options.completed_color)
                and rep.get("observed_color") == to_jsonable(options.observed_color)
                and _same_config(rep.get("config"), options.config)):
            return False
        if not all(rep.get(what) == Path(p).name for what, p in job.extras()):
            return False
        # the sizes agree: now the content (an edited input of the same size is redone)
        return (rep.get("input_sha256") == sha256(job.source)
                and rep.get("output_sha256") == sha256(o)
                and all(rep.get(f"{what}_sha256") == sha256(p) for what, p in job.extras()))
    except (OSError, ValueError):
        return False


def _same_config(saved: Any, cfg: CompletionConfig) -> bool:
    """Whether a report's ``config`` is ``cfg`` (threads aside). A field the report lacks
    counts at its default (``solver`` at "adam", the only solver before the field was
    added); a field the report has and ``cfg`` lacks makes them differ."""
    if not isinstance(saved, dict):
        return False
    now = to_jsonable(cfg.to_dict())
    defaults = to_jsonable(CompletionConfig().to_dict())
    defaults["solver"] = "adam"
    saved = {**{k: v for k, v in defaults.items() if k not in saved}, **saved}
    saved.pop("threads", None)
    now.pop("threads", None)
    return saved == now


def sha256(path: str | os.PathLike) -> str:
    """The SHA-256 of a file, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(_CHUNK), b""):
            h.update(block)
    return h.hexdigest()

