"""One job: one input file read, completed and written, shared by ``complete`` and ``batch``.

:func:`execute` does the work and raises the library's typed errors; :func:`run_job` is
the same work for a batch, where a bad file becomes a "failed" :class:`Outcome` instead of
an exception. Every output is first written beside its destination under a temporary
name (the cloud, then the surface mesh, the preview, the review page and the report) and
renamed into place only when all are written, the report last: a run that fails or is
interrupted leaves every destination as it found it, and a report that parses and names
its output marks a finished file (what ``batch --resume`` checks, :func:`is_complete`).

The output-path guard both commands run before any work is :func:`check_outputs`
(:mod:`o3d_cpun.batch.paths`); the report's completion record and the resume check live in
:mod:`o3d_cpun.batch.resume`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import time
import warnings
from pathlib import Path
from typing import Any, Callable

from ..atomic import temp_beside, write_json
from ..errors import CompletionError
from .paths import OutputPathError, check_outputs
from .job import Color, Job, JobOptions, Outcome
from .resume import completion_record, is_complete, sha256
from ..core.models.schedule import fit_threads
from ..core.progress import announce

__all__ = ["Job", "JobOptions", "Outcome", "OutputPathError", "execute", "run_job",
           "is_complete", "check_outputs", "completion_record", "nothing_to_complete",
           "one_line", "sha256", "fit_threads", "Color"]

# --- one job ----------------------------------------------------------------------------

def run_job(job: Job, options: JobOptions) -> Outcome:
    """:func:`execute`, except that a bad file (or a bug) gives a "failed" Outcome with the
    error on one line instead of raising; the job's destinations are then as they were."""
    t0 = time.perf_counter()
    try:
        return execute(job, options)
    except Exception as e:
        return Outcome(job.input, job.output, "failed", error=one_line(e, job.input, job.source),
                       seconds=time.perf_counter() - t0)


def execute(job: Job, options: JobOptions,
            progress: Callable[[int, int, float], None] | None = None) -> Outcome:
    """Read, complete and write one file; returns a "done" Outcome.

    Raises the library's typed errors: :class:`OutputPathError` when an output is an
    input, :class:`~o3d_cpun.errors.CloudFileError` for an unreadable input or an output
    that cannot be written, the core's errors for a cloud that cannot be completed. On any
    error, and on KeyboardInterrupt, every destination is left as it was (all or nothing).
    """
    with fit_threads(options.threads):
        return _execute(job, options, progress)


def _execute(job: Job, options: JobOptions, progress) -> Outcome:
    t0 = time.perf_counter()
    cfg = options.config
    check_outputs([job.source], job.outputs())
    # a link to a file is written through: the file it points to is replaced
    dest = {p: os.path.realpath(p) if os.path.islink(p) else p for _, p in job.outputs()}
    for p in dest.values():
        _remove_stale_temps(Path(p))
    staged: dict[str, str] = {}
    try:
        from ..adapter.clouds import complete
        from ..io import read_cloud
        # the reader's warnings (a skipped property, invalid scanner points left out) and
        # the completion's reach the report, the summary, the page and the command line
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            t = time.perf_counter()
            announce(progress, "read")
            cloud = read_cloud(job.source, sample=options.sample, seed=cfg.seed)
            digest, size = sha256(job.source), os.path.getsize(job.source)
            read_s = time.perf_counter() - t
            n_read = len(caught)
            result = complete(cloud, cfg, progress=progress, viewpoint=options.viewpoint,
                              region=options.region)
        notes = list(dict.fromkeys(" ".join(str(w.message).split()) for w in caught))
        read_notes = [" ".join(str(w.message).split()) for w in caught[:n_read]]
        if read_notes:
            result = dataclasses.replace(result, report=dataclasses.replace(
                result.report, warnings=list(dict.fromkeys(read_notes
                                                           + list(result.report.warnings)))))
        # every output is written beside its destination under a temporary name and
        # renamed into place only when all of them are written: a run that fails or is
        # interrupted leaves every destination as it found it
        staged = {p: _temp_beside(dest[p]) for _, p in job.outputs()}
        out = dataclasses.replace(job, **{what: staged[p] for what, p in job.outputs()})
        t = time.perf_counter()
        announce(progress, "write")
        if job.output:
            _write_cloud(out.output, result, options, name=job.output)
        if job.mesh:
            _write_mesh(out.mesh, result, options, name=job.mesh)
        if job.preview:
            from ..review.preview import save_preview
            save_preview(result, out.preview, title=job.rel, **_colors(options))
        if job.html:
            from ..review.page import review_html
            seen = _colors(options).get("observed_color")
            review_html(result, out.html, title=job.rel, plotly_js=options.plotly_js,
                        **({} if seen is None else {"observed_color": seen}))
        write_s = time.perf_counter() - t
        report = dict(result.report)
        note = nothing_to_complete(report)
        if job.report:
            report["seconds"] = {**report.get("seconds", {}), "read": read_s, "write": write_s,
                                 "job": time.perf_counter() - t0}
            report.update(completion_record(job, options, notes, digest, size, note,
                                            written=out))
            write_json(out.report, report)
        # the report last: a report that names its output marks a finished job; under a
        # lock on the folders, so that two runs on the same outputs never interleave
        # (the one that renames last leaves all of its files, report and output alike)
        with _folders_locked(dest.values()):
            for _, p in job.outputs():
                os.replace(staged.pop(p), dest[p])
    except BaseException:
        for tmp in staged.values():
            _unlink(tmp)
        raise
    return Outcome(job.input, job.output, "done", int(report["points_in"]),
                   int(report["points_added"]), time.perf_counter() - t0,
                   warnings=" | ".join(notes), note=note, surfaces=hole_surfaces(report),
                   estimated_error=median_error(report))


@contextlib.contextmanager
def _folders_locked(paths: Any):
    """An exclusive advisory lock (``flock``) on the folder of each of ``paths``, taken in
    one order (so that two runs never wait on each other), for the moment the outputs are
    renamed into place; nothing is locked where the platform has no ``flock``."""
    try:
        import fcntl
    except ImportError:                       # pragma: no cover - Windows
        yield
        return
    fds = []
    try:
        for folder in sorted({os.path.dirname(os.path.abspath(p)) for p in paths}):
            try:
                fd = os.open(folder, os.O_RDONLY)
            except OSError:                   # a folder we may write but not read: unlocked
                continue
            fds.append(fd)
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        for fd in fds:
            os.close(fd)                      # closing releases the lock


def _temp_beside(path: str) -> str:
    """:func:`o3d_cpun.atomic.temp_beside` (the name :func:`_remove_stale_temps` knows), a
    failure as the file's CloudFileError."""
    try:
        return temp_beside(path)
    except OSError as e:
        from ..errors import CloudFileError
        raise CloudFileError(f"{path}: cannot be written ({e.strerror or e})") from e


def _colors(options: JobOptions) -> dict[str, Color]:
    """The colours the user gave (the writers' defaults otherwise)."""
    return {k: v for k, v in (("completed_color", options.completed_color),
                              ("observed_color", options.observed_color)) if v is not None}


def _write_cloud(path: str, result: Any, options: JobOptions, name: str = "") -> None:
    """The completed cloud written to ``path``; errors name ``name`` (the destination
    ``path`` is renamed onto), or ``path``."""
    from ..adapter.clouds import write_completed
    try:
        write_completed(path, result, **_colors(options))
    except CompletionError:
        raise
    except OSError as e:
        from ..errors import CloudFileError
        raise CloudFileError(f"{name or path}: cannot be written ({e.strerror or e})") from e


def _write_mesh(path: str, result: Any, options: JobOptions, name: str = "") -> None:
    """The screened Poisson surface of the completed cloud; a surface that cannot be made
    is an error of the same type that says it was the mesh (naming ``name`` or ``path``)."""
    from ..mesh.surface import reconstruct_mesh, write_mesh
    name = name or path
    try:
        write_mesh(path, reconstruct_mesh(result), **_colors(options))
    except CompletionError as e:
        raise _retitled(e, f"the surface mesh {name} cannot be made: {e}") from e
    except OSError as e:
        from ..errors import CloudFileError
        raise CloudFileError(f"{name}: the surface mesh cannot be written "
                             f"({e.strerror or e})") from e


def _retitled(e: CompletionError, message: str) -> CompletionError:
    """``e``'s type with another message (``e`` itself where the type wants more)."""
    try:
        return type(e)(message)
    except Exception:
        return e


def hole_surfaces(report: Any) -> str:
    """What filled the holes, from ``report["holes"]``: "plane 1, radial 2" (each surface
    with its count of holes, the most used first); "" without a selection."""
    kinds = [h.get("surface") for h in report.get("holes") or [] if isinstance(h, dict)]
    counts = {k: kinds.count(k) for k in dict.fromkeys(kinds) if isinstance(k, str)}
    return ", ".join(f"{k} {n}" for k, n in sorted(counts.items(), key=lambda kv: -kv[1]))


def median_error(report: Any) -> float | None:
    """The completed points' median estimated error in % of the bounding-box diagonal,
    from ``report["fit"]["error_estimate"]`` (of separate pieces the largest); None when
    nothing was completed."""
    fit = report.get("fit") or {}
    parts = fit.get("pieces") if isinstance(fit.get("pieces"), list) else [fit]
    medians = [p["error_estimate"].get("median") for p in parts
               if isinstance(p, dict) and isinstance(p.get("error_estimate"), dict)]
    medians = [float(m) for m in medians if isinstance(m, (int, float))]
    return round(100.0 * max(medians), 4) if medians else None


def nothing_to_complete(report: Any) -> str:
    """Why nothing was added, as one sentence starting "nothing to complete: " ("" when
    points were): the core's own reason (``nothing_completed``) where the report has
    it; otherwise derived from the regions and the grid cells below the density
    threshold."""
    if report.get("points_added", 0):
        return ""
    own = report.get("nothing_completed")
    if isinstance(own, str) and own:
        return f"nothing to complete: {own}"
    regions = report.get("regions") or []
    missing, total = report.get("cells_missing"), report.get("cells_total")
    cells = (f"{missing} of {total} cells below the density threshold"
             if missing is not None and total is not None else "")
    if not regions:
        if missing:
            why = f"{cells}, but none forms a region (see --min-region-cells)"
        else:
            why = cells or "no cell below the density threshold"
        return f"nothing to complete: no missing region found ({why})"
    return (f"nothing to complete: {len(regions)} missing region(s) found but no point "
            "generated in them (see --density-scale and --max-new-points)")



# --- helpers ----------------------------------------------------------------------------

def one_line(e: BaseException, path: str, source: str | None = None) -> str:
    """``Type: message`` on one line, naming the file (as ``path``, where the message has
    the absolute ``source``) when the message does not; option names as the command line
    spells them (``--on-invalid drop``, not ``on_invalid='drop'``)."""
    msg = cli_spelling(" ".join(str(e).split()) or type(e).__name__)
    if source and source != path:
        msg = msg.replace(source, path)
    if path not in msg:
        msg = f"{path}: {msg}"
    return f"{type(e).__name__}: {msg}"


def cli_spelling(msg: str) -> str:
    """Rewrite ``field='value'`` / ``field=value`` of a configuration field in a message as
    the command-line option ``--field value``."""
    from ..config import config_fields
    names = "|".join(sorted((f.name for f in config_fields()), key=len, reverse=True))
    pat = re.compile(rf"(?<![\w.-])({names})=(?:'([^']*)'|\"([^\"]*)\"|([^\s,;)]+))")

    def flag(m: re.Match) -> str:
        value = next(g for g in m.groups()[1:] if g is not None)
        return f"--{m.group(1).replace('_', '-')} {value}"
    return pat.sub(flag, msg)



def _unlink(p: str | None) -> None:
    """Remove a file if it is there; never a folder, never an error."""
    if p and not os.path.isdir(p):
        with contextlib.suppress(OSError):
            os.unlink(p)


def _remove_stale_temps(path: Path) -> None:
    """Temporary files of an earlier, killed writer of ``path`` (``.{stem}.XXXXXXXX{suffix}``,
    the names ``tempfile.mkstemp`` gives in the atomic writers)."""
    pat = re.compile(rf"^\.{re.escape(path.stem)}\.[a-z0-9_]{{8}}{re.escape(path.suffix)}$")
    try:
        names = os.listdir(path.parent)
    except OSError:
        return
    for n in names:
        if pat.match(n):
            _unlink(str(path.parent / n))
