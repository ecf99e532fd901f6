"""One job: one input file read, completed and written, shared by ``complete`` and ``batch``.

:func:`execute` does the work and raises the library's typed errors; :func:`run_job` is
the same work for a batch, where a bad file becomes a "failed" :class:`Outcome` instead of
an exception. The order of the writes is fixed: stale temporary files and the old report
removed, the cloud written, then the surface mesh, the preview and the review page, the
report last; so a report that parses and names its output marks a finished file (what
``batch --resume`` checks, :func:`is_complete`).

:func:`check_outputs` is the guard both commands run before any work: no output may be an
input (compared by real path, and by inode for existing files), no two outputs may share
a path, and every output's folder must exist or be creatable and be writable.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import tempfile
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from .atomic import to_jsonable, write_json
from .config import CompletionConfig
from .errors import CompletionError

__all__ = ["Job", "JobOptions", "Outcome", "OutputPathError", "execute", "run_job",
           "is_complete", "check_outputs", "completion_record", "nothing_to_complete",
           "one_line", "sha256", "torch_threads", "Color"]

Color = tuple[float, float, float]
#: Bytes read at a time when hashing a file.
_CHUNK = 1 << 20


class OutputPathError(CompletionError, ValueError):
    """An output would replace an input, two outputs would share a path, or an output
    cannot be written where it is asked for (a folder in the way, a read-only folder)."""


@dataclass(frozen=True)
class Job:
    """One input file and where its results go.

    ``input`` is the path as the user gave it (for messages and the summary), ``path`` the
    absolute one that is read (a Dask worker's working folder is not the client's), ``rel``
    the posix path relative to the input root (the name in the mirrored tree); ``output``
    is the completed cloud, ``report`` the JSON report, ``preview`` the PNG figure,
    ``html`` the review page (:func:`o3d_cpun.review.review_html`) and ``mesh`` the
    surface (:func:`o3d_cpun.mesh.write_mesh`); each None when not wanted.
    """

    input: str
    rel: str
    output: str
    report: str | None = None
    preview: str | None = None
    path: str = ""
    html: str | None = None
    mesh: str | None = None

    @property
    def source(self) -> str:
        return self.path or self.input

    def extras(self) -> list[tuple[str, str]]:
        """(what, path) of the files written beside the cloud: mesh, preview, page."""
        return [(what, p) for what, p in (("mesh", self.mesh), ("preview", self.preview),
                                          ("html", self.html)) if p]

    def outputs(self) -> list[tuple[str, str]]:
        """(what, path) of every file this job writes."""
        out = [("output", self.output)]
        if self.report:
            out.append(("report", self.report))
        return out + self.extras()


@dataclass(frozen=True)
class JobOptions:
    """What every job of a run shares (picklable: it travels to the workers).

    ``threads`` is the torch thread count for the whole job (0 = leave torch's setting);
    the colours are the writer's (None = :data:`o3d_cpun.colors.COMPLETED_COLOR` and
    ``OBSERVED_COLOR``)."""

    config: CompletionConfig
    sample: int | None = None
    threads: int = 0
    completed_color: Color | None = None
    observed_color: Color | None = None


@dataclass
class Outcome:
    """The result of one job: ``status`` is "done", "skipped", "failed" or "interrupted"
    (and "pending" in the summary a running batch rewrites). ``note`` says why nothing was
    added when nothing was."""

    input: str
    output: str
    status: str
    points_in: int | None = None
    points_added: int | None = None
    seconds: float | None = None
    error: str = ""
    warnings: str = ""
    note: str = ""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


# --- one job ----------------------------------------------------------------------------

def run_job(job: Job, options: JobOptions) -> Outcome:
    """:func:`execute`, except that a bad file (or a bug) gives a "failed" Outcome with the
    error on one line instead of raising; the job's outputs are then absent, so no stale
    result of an earlier run sits beside a failure."""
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
    error, and on KeyboardInterrupt, every output of the job is removed (all or nothing).
    """
    with torch_threads(options.threads):
        return _execute(job, options, progress)


@contextlib.contextmanager
def torch_threads(threads: int):
    """Run the block with ``threads`` torch threads (0: torch's setting as it is), then
    give the caller back its own setting (in-process runs)."""
    if not threads:
        yield
        return
    import torch
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _execute(job: Job, options: JobOptions, progress) -> Outcome:
    t0 = time.perf_counter()
    cfg = options.config
    check_outputs([job.source], job.outputs())
    for _, p in job.outputs():
        _remove_stale_temps(Path(p))
    _unlink(job.report)                      # no report: not finished, whatever happens
    try:
        from . import complete
        from .io import read_cloud
        t = time.perf_counter()
        cloud = read_cloud(job.source, sample=options.sample, seed=cfg.seed)
        digest, size = sha256(job.source), os.path.getsize(job.source)
        read_s = time.perf_counter() - t
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = complete(cloud, cfg, progress=progress)
        notes = [" ".join(str(w.message).split()) for w in caught]
        t = time.perf_counter()
        _write_cloud(job.output, result, options)
        if job.mesh:
            _write_mesh(job.mesh, result, options)
        if job.preview:
            from .preview import save_preview
            save_preview(result, job.preview, title=job.rel, **_colors(options))
        if job.html:
            from .review import review_html
            seen = _colors(options).get("observed_color")
            review_html(result, job.html, title=job.rel,
                        **({} if seen is None else {"observed_color": seen}))
        write_s = time.perf_counter() - t
        report = dict(result.report)
        note = nothing_to_complete(report)
        if job.report:
            report["seconds"] = {**report.get("seconds", {}), "read": read_s, "write": write_s,
                                 "job": time.perf_counter() - t0}
            report.update(completion_record(job, options, notes, digest, size, note))
            write_json(job.report, report)
    except BaseException:
        for what, p in job.outputs():
            _unlink(p)
        raise
    return Outcome(job.input, job.output, "done", int(report["points_in"]),
                   int(report["points_added"]), time.perf_counter() - t0,
                   warnings=" | ".join(notes), note=note)


def _colors(options: JobOptions) -> dict[str, Color]:
    """The colours the user gave (the writers' defaults otherwise)."""
    return {k: v for k, v in (("completed_color", options.completed_color),
                              ("observed_color", options.observed_color)) if v is not None}


def _write_cloud(path: str, result: Any, options: JobOptions) -> None:
    from . import write_completed
    try:
        write_completed(path, result, **_colors(options))
    except CompletionError:
        raise
    except OSError as e:
        from .errors import CloudFileError
        raise CloudFileError(f"{path}: cannot be written ({e.strerror or e})") from e


def _write_mesh(path: str, result: Any, options: JobOptions) -> None:
    """The screened Poisson surface of the completed cloud; a surface that cannot be made
    is an error of the same type that says it was the mesh."""
    from .mesh import reconstruct_mesh, write_mesh
    try:
        write_mesh(path, reconstruct_mesh(result), **_colors(options))
    except CompletionError as e:
        raise _retitled(e, f"the surface mesh {path} cannot be made: {e}") from e
    except OSError as e:
        from .errors import CloudFileError
        raise CloudFileError(f"{path}: the surface mesh cannot be written "
                             f"({e.strerror or e})") from e


def _retitled(e: CompletionError, message: str) -> CompletionError:
    """``e``'s type with another message (``e`` itself where the type wants more)."""
    try:
        return type(e)(message)
    except Exception:
        return e


def completion_record(job: Job, options: JobOptions, notes: Sequence[str], input_sha256: str,
                      input_bytes: int, note: str = "") -> dict[str, Any]:
    """The report keys that tie a report to its input, output and the files beside it
    (mesh, preview, html: the name and SHA-256 of each one written), checked on resume."""
    import torch
    o = Path(job.output)
    extras: dict[str, Any] = {}
    for what, p in job.extras():
        extras[what] = Path(p).name
        extras[f"{what}_sha256"] = sha256(p)
    return {
        "input": job.rel,
        "input_bytes": input_bytes,
        "input_sha256": input_sha256,
        "sample": options.sample,
        "output": o.name,
        "output_bytes": o.stat().st_size,
        "output_sha256": sha256(o),
        "completed_color": to_jsonable(options.completed_color),
        "observed_color": to_jsonable(options.observed_color),
        "warnings": list(notes),
        "note": note,
        "threads": torch.get_num_threads(),
        **extras,
    }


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


# --- resume -----------------------------------------------------------------------------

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
    counts at its default; a field the report has and ``cfg`` lacks makes them differ."""
    if not isinstance(saved, dict):
        return False
    now = to_jsonable(cfg.to_dict())
    defaults = to_jsonable(CompletionConfig().to_dict())
    saved = {**{k: v for k, v in defaults.items() if k not in saved}, **saved}
    saved.pop("threads", None)
    now.pop("threads", None)
    return saved == now


# --- outputs never replace inputs ------------------------------------------------------

def check_outputs(inputs: Iterable[str | os.PathLike],
                  outputs: Iterable[tuple[str, str | os.PathLike]], *,
                  probe: bool = False) -> None:
    """Refuse, before any work, outputs that would replace an input or each other.

    Parameters
    ----------
    inputs : every file the run reads (clouds, a configuration file)
    outputs : (what, path) of every file the run writes; ``what`` names it in messages
        ("--report", "report")
    probe : also check that every output's folder is, or can be made, a writable folder
        (a temporary file is created and removed in its nearest existing folder)

    Raises
    ------
    OutputPathError : an output is an input (the same real path, or an existing file that
        is the same file: a hard link), two outputs share a real path, an output is a
        folder, a file stands where an output's folder should be, or (``probe``) a folder
        is not writable.
    """
    by_key: dict[str, str] = {}
    by_inode: dict[tuple[int, int], str] = {}
    for p in inputs:
        p = os.fspath(p)
        by_key.setdefault(_key(p), p)
        with contextlib.suppress(OSError):
            st = os.stat(p)
            by_inode.setdefault((st.st_dev, st.st_ino), p)
    outs = [(what, os.fspath(p)) for what, p in outputs]
    folders: dict[str, tuple[str, str]] = {}
    for what, p in outs:
        k = _key(p)
        inp = by_key.get(k)
        if inp is None:
            with contextlib.suppress(OSError):
                st = os.stat(p)
                inp = by_inode.get((st.st_dev, st.st_ino))
        if inp is not None:
            how = "is" if _key(inp) == k else "is a hard link to"
            raise OutputPathError(f"{what} {p} {how} the input {inp}: an output never "
                                  "replaces an input; choose another output path")
        if os.path.isdir(p):
            raise OutputPathError(f"{what} {p} is a folder; it must be a file path")
        folders.setdefault(os.path.dirname(os.path.abspath(p)), (what, p))
    insensitive = False
    if probe:
        probed: set[str] = set()
        for folder, (what, p) in folders.items():
            base = _existing_ancestor(folder, what, p)
            if base not in probed:
                probed.add(base)
                insensitive |= _probe(base, what, p)
    else:
        for folder, (what, p) in folders.items():
            _existing_ancestor(folder, what, p)
    seen: dict[str, tuple[str, str]] = {}
    for what, p in outs:
        k = _key(p)
        if insensitive:
            k = k.casefold()              # A.ply and a.ply are one file there
        if k in seen:
            w0, p0 = seen[k]
            raise OutputPathError(f"{w0} {p0} and {what} {p} are the same file: every output "
                                  "of a run needs its own path")
        seen[k] = (what, p)


def _key(p: str) -> str:
    return os.path.normcase(os.path.realpath(p))


def _existing_ancestor(folder: str, what: str, p: str) -> str:
    """The deepest existing folder at or above ``folder``; a file on the way is an error."""
    d = folder
    while not os.path.exists(d):
        parent = os.path.dirname(d)
        if parent == d:
            break
        d = parent
    if not os.path.isdir(d):
        raise OutputPathError(f"{what} {p}: {d} is a file, not a folder, so the output "
                              "cannot be written below it")
    return d


def _probe(folder: str, what: str, p: str) -> bool:
    """Create and remove a temporary file in ``folder`` (OutputPathError when that fails);
    returns whether the folder's file system ignores case."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".o3d-cpun-Probe.", dir=folder)
    except OSError as e:
        raise OutputPathError(f"{what} {p}: cannot write in {folder} "
                              f"({e.strerror or e})") from None
    try:
        os.close(fd)
        name = os.path.basename(tmp)
        other = os.path.join(folder, name.swapcase())
        return os.path.exists(other)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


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
    from .config import config_fields
    names = "|".join(sorted((f.name for f in config_fields()), key=len, reverse=True))
    pat = re.compile(rf"(?<![\w.-])({names})=(?:'([^']*)'|\"([^\"]*)\"|([^\s,;)]+))")

    def flag(m: re.Match) -> str:
        value = next(g for g in m.groups()[1:] if g is not None)
        return f"--{m.group(1).replace('_', '-')} {value}"
    return pat.sub(flag, msg)


def sha256(path: str | os.PathLike) -> str:
    """The SHA-256 of a file, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(_CHUNK), b""):
            h.update(block)
    return h.hexdigest()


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
