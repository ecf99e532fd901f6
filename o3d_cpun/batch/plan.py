"""Planning a batch: every input file mapped to its own outputs (the input tree mirrored
under the output folder) by :func:`plan_jobs`, and the whole plan checked before the first
fit by :func:`check_plan` (no output replaces an input, no two outputs share a path, every
output folder is writable).
"""

from __future__ import annotations

import os
import re
from pathlib import Path, PurePosixPath
from typing import Iterable, Sequence

from ..errors import CompletionError
from ..io import INPUT_SUFFIXES, OUTPUT_SUFFIXES
from .job import Job
from .paths import OutputPathError, check_outputs, inside as _inside

__all__ = ["plan_jobs", "check_plan", "NoInputsError", "MESH_SUFFIX", "INDEX_NAME"]

#: What ``X.ply``'s surface mesh is called (``batch --mesh``): ``X.mesh.ply``.
MESH_SUFFIX = ".mesh.ply"
#: The review index of ``batch --html``, in the output folder.
INDEX_NAME = "index.html"
_MAGIC = re.compile(r"[*?\[]")


class NoInputsError(CompletionError, ValueError):
    """The batch inputs name nothing to process (a missing path, a glob without matches)."""


def plan_jobs(inputs: Sequence[str | os.PathLike], out_dir: str | os.PathLike,
              fmt: str = "ply", previews: bool = False, html: bool = False,
              meshes: bool = False) -> list[Job]:
    """One job per input file; the output tree mirrors the input tree.

    ``inputs`` are files, folders (searched recursively for the types in
    :data:`~o3d_cpun.io.INPUT_SUFFIXES`; hidden files and folders skipped, links to
    folders not followed) or globs (``**`` allowed). Each input is named by its path
    relative to the deepest folder that holds every input's root (a folder itself, a
    file's folder, a glob's fixed part), as spelt, never by where a symbolic link points:
    ``batch scans/ --out done/`` writes ``done/a/b.ply`` for ``scans/a/b.pcd``. An output
    is the relative path without its suffix plus ``.ply`` (or ``.pcd``); inputs that would
    share an output keep their whole name (``a.xyz`` and ``a.pcd`` give ``a.xyz.ply`` and
    ``a.pcd.ply``), and so on until every output is distinct. Each output ``X.ply`` has its
    report ``X.report.json`` beside it, and where asked for its preview ``X.png``
    (``previews``), review page ``X.html`` (``html``; the batch's index is then
    ``out_dir/index.html``) and surface ``X.mesh.ply`` (``meshes``). Names are chosen so
    that no two of all these files share a path: an input whose files would meet another
    input's (``x.mesh.xyz`` gives ``x.mesh.ply``, the mesh of ``x.ply``) or the index
    keeps its whole name too.

    Files under ``out_dir`` (also through a link) are never inputs, so ``out_dir`` may lie
    inside an input folder; an input folder at or inside ``out_dir``, or a file named
    explicitly there, is refused.

    Raises NoInputsError for a path that does not exist, a glob that matches nothing, or
    no input file at all; OutputPathError for an input at or inside ``out_dir``.
    """
    suffix = "." + fmt.lower().lstrip(".")
    if suffix not in OUTPUT_SUFFIXES:
        raise NoInputsError(f"unsupported output format {fmt!r}; use one of "
                            f"{', '.join(s[1:] for s in OUTPUT_SUFFIXES)}")
    outs = {os.path.abspath(out_dir), os.path.realpath(out_dir)}

    def in_out(p: str) -> bool:
        return any(_inside(q, o) for q in (os.path.abspath(p), os.path.realpath(p))
                   for o in outs)

    found: dict[str, str] = {}            # absolute path (links kept) -> as spelt
    roots: list[str] = []
    for arg in map(os.fspath, inputs):
        if _MAGIC.search(arg):
            import glob
            hits = [h for h in sorted(glob.glob(arg, recursive=True))
                    if os.path.isfile(h) and Path(h).suffix.lower() in INPUT_SUFFIXES]
            if not hits:
                raise NoInputsError(f"{arg}: the pattern matches no {'/'.join(INPUT_SUFFIXES)}"
                                    " file")
            hits = [h for h in hits if not in_out(h)]
            roots.append(_glob_root(arg))
        elif os.path.isdir(arg):
            if in_out(arg):
                raise OutputPathError(f"{arg}: the input folder is --out {out_dir} or lies "
                                      "inside it; choose an output folder outside the inputs")
            hits = sorted(h for h in _walk(arg) if not in_out(h))
            roots.append(os.path.abspath(arg))
        elif os.path.lexists(arg):
            if in_out(arg):
                raise OutputPathError(f"{arg}: the input lies inside --out {out_dir}; choose "
                                      "an output folder outside the inputs")
            hits = [arg]
            roots.append(os.path.dirname(os.path.abspath(arg)))
        else:
            raise NoInputsError(f"{arg}: no such file or folder")
        for h in hits:
            found.setdefault(os.path.abspath(h), h)
    if not found:
        raise NoInputsError("no input files: the inputs hold no "
                            f"{' '.join(INPUT_SUFFIXES)} file outside --out")
    try:
        base = os.path.commonpath(roots)
    except ValueError:                    # different drives: names alone
        base = ""
    rels: dict[str, PurePosixPath] = {}
    for f in found:
        rel = os.path.relpath(f, base) if base else os.path.basename(f)
        if rel.startswith(".."):
            rel = os.path.basename(f)
        rels[f] = PurePosixPath(Path(rel).as_posix())
    extras = [(".report.json", True), (".png", previews), (".html", html),
              (MESH_SUFFIX, meshes)]
    suffixes = [suffix] + [s for s, wanted in extras if wanted]
    names = _output_names(list(rels.values()), suffixes, {INDEX_NAME} if html else set())
    out = Path(os.path.abspath(out_dir))

    def beside(name: str, ending: str, wanted: bool = True) -> str | None:
        return str(out / (name + ending)) if wanted else None

    jobs = []
    for f in sorted(found, key=lambda f: rels[f].as_posix()):
        name = names[rels[f]]
        jobs.append(Job(input=found[f], rel=rels[f].as_posix(), output=beside(name, suffix),
                        report=beside(name, ".report.json"),
                        preview=beside(name, ".png", previews), path=f,
                        html=beside(name, ".html", html),
                        mesh=beside(name, MESH_SUFFIX, meshes)))
    return jobs


def _output_names(rels: list[PurePosixPath], suffixes: Sequence[str] = (".ply",),
                  reserved: set[str] = frozenset()) -> dict[PurePosixPath, str]:
    """Each relative path's output name without the suffix: the path less its suffix, or
    the whole path where one of the files it names (the name plus each of ``suffixes``)
    is named by another input too or is one of ``reserved`` (repeated until no file is
    named twice; whole paths are distinct and end in an input suffix, which no suffix of
    ``suffixes`` is followed by, so this ends)."""
    whole: set[PurePosixPath] = set()
    while True:
        names = {r: r.as_posix() if r in whole else r.with_suffix("").as_posix() for r in rels}
        claims: dict[str, set[PurePosixPath]] = {}
        for r, name in names.items():
            for s in suffixes:
                claims.setdefault(name + s, set()).add(r)
        shared = [rs for f, rs in claims.items() if len(rs) > 1 or f in reserved]
        if not shared:
            return names
        promote = {r for rs in shared for r in rs} - whole
        if not promote:                     # cannot happen: see above
            raise OutputPathError(f"inputs {sorted(r.as_posix() for r in shared[0])} would "
                                  "share one output")
        whole |= promote


def _walk(folder: str) -> Iterable[str]:
    for dirpath, dirnames, filenames in os.walk(folder):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for f in filenames:
            if not f.startswith(".") and Path(f).suffix.lower() in INPUT_SUFFIXES:
                yield os.path.join(dirpath, f)


def _glob_root(pattern: str) -> str:
    parts = Path(pattern).parts
    fixed = []
    for part in parts[:-1]:
        if _MAGIC.search(part):
            break
        fixed.append(part)
    return os.path.abspath(os.path.join(*fixed)) if fixed else os.getcwd()




def check_plan(jobs: Sequence[Job], summary: str | os.PathLike | None = None,
               also_inputs: Iterable[str | os.PathLike] = (),
               index: str | os.PathLike | None = None) -> None:
    """Everything :func:`run_batch` checks before the first fit: no output, report,
    mesh, preview, review page, summary or review ``index`` replaces an input (or
    ``also_inputs``: a configuration file), no two share a path, and every one of their
    folders is (or can be made) a writable folder. Raises OutputPathError naming the
    first problem."""
    inputs = [j.source for j in jobs] + [os.fspath(p) for p in also_inputs]
    outputs = [(what, p) for j in jobs for what, p in j.outputs()]
    if summary is not None:
        outputs.append(("--summary", os.fspath(summary)))
    if index is not None:
        outputs.append(("the review index", os.fspath(index)))
    check_outputs(inputs, outputs, probe=True)

