"""The options of the command line: the parser of ``o3d-cpun complete``, ``batch`` and
``params`` built from the :class:`~o3d_cpun.CompletionConfig` fields (the main settings in
``--help``, the expert ones too in ``--help-all``), the settings those options and
``--config FILE.toml`` give (:func:`config_from_args`) and the TOML that ``params``
prints (:func:`to_toml`); with the exit statuses and the usage error they share with
:mod:`o3d_cpun.cli.commands`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path
from typing import Any, Iterator, Sequence

from ..config import CompletionConfig, allowed, config_fields
from ..presets import apply_preset, preset_names
from ..errors import CompletionError, ConfigError

__all__ = ["build_parser", "add_config_arguments", "config_from_args", "to_toml",
           "UsageError", "PROG", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INTERRUPTED"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
PROG = "o3d-cpun"
_DEST = "cfg_"
#: Keys a configuration file may not hold because they are options of the writers.
_WRITER_OPTIONS = {"completed_color": "--completed-color R G B",
                   "observed_color": "--observed-color R G B"}


class UsageError(CompletionError, ValueError):
    """Bad arguments or configuration: exit status 2, nothing run, nothing written."""


# --- the parser -------------------------------------------------------------------------

def _parse_type(f: dataclasses.Field) -> type:
    if f.default is None:
        return int if "int" in str(f.type) and "float" not in str(f.type) else float
    return int if isinstance(f.default, int) else float


def _fmt_default(v: Any) -> str:
    if isinstance(v, tuple):
        return " ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v)
    if isinstance(v, bool):
        return "on" if v else "off"
    if isinstance(v, float):
        return f"{v:g}"
    return "None" if v is None else str(v)


def _field_help(f: dataclasses.Field) -> str:
    m = f.metadata
    rng = ""
    if m["kind"] == "off_or_factor":
        rng = f"; 0 or [1, {_num(m['hi'])}]"
    elif m["lo"] is not None and m["hi"] is not None:
        rng = f"; {'(' if m['lo_open'] else '['}{_num(m['lo'])}, {_num(m['hi'])}]"
    return f"{m['doc']} (default: {_fmt_default(f.default)}{rng})".replace("%", "%%")


def _num(x: float) -> str:
    if isinstance(x, int):
        return str(x)
    return str(int(x)) if x.is_integer() and abs(x) < 1e15 else f"{x:g}"


def _add_field(group: Any, f: dataclasses.Field, shown: bool) -> None:
    m = f.metadata
    flag = "--" + f.name.replace("_", "-")
    kw: dict[str, Any] = dict(dest=_DEST + f.name, default=None,
                              help=_field_help(f) if shown else argparse.SUPPRESS)
    if isinstance(f.default, bool):
        group.add_argument(flag, action=argparse.BooleanOptionalAction, **kw)
        return
    if m["kind"] == "layers":
        kw.update(nargs=2, type=int, metavar=("FIRST", "SECOND"))
    elif m["choices"]:
        kw.update(choices=m["choices"], metavar="{" + ",".join(m["choices"]) + "}")
    else:
        t = _parse_type(f)
        kw.update(type=t, metavar="PERCENT" if m["kind"] == "percent" else
                  ("N" if t is int else "X"))
    group.add_argument(flag, **kw)


def add_config_arguments(parser: argparse.ArgumentParser, show_all: bool = False) -> None:
    """``--config`` and one option per CompletionConfig field (each
    defaulting to None, i.e. not given); the expert ones are listed only with
    ``show_all`` and accepted always."""
    parser.add_argument("--config", metavar="FILE.toml", type=Path,
                        help="read settings from a TOML file (keys as below with _ for -); "
                             "options override it")
    parser.add_argument("--preset", choices=preset_names(), default=None,
                        help="start from a preset ('fast': less time, 'paper': the paper's "
                             "training); options win")
    main = parser.add_argument_group("main settings")
    for f in config_fields("main"):
        _add_field(main, f, True)
    expert = parser.add_argument_group("expert settings") if show_all else main
    for f in config_fields("expert"):
        _add_field(expert, f, show_all)


class _HelpAll(argparse.Action):
    """``--help-all``: the command's help with the expert settings listed, then exit."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS,
                 default: Any = argparse.SUPPRESS, help: str | None = None,
                 command: str = "") -> None:
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)
        self.command = command

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        _subparsers(build_parser(show_all=True))[self.command].print_help()
        parser.exit()


def _help_all(p: argparse.ArgumentParser, command: str) -> None:
    p.add_argument("--help-all", action=_HelpAll, command=command,
                   help="show this help with the expert settings too, and exit")


def _subparsers(p: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line, like every other message; no
    abbreviations (``--epoch`` is not taken as ``--epochs``), and a mistyped option gets the
    nearest ones it could have meant."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        hint = ""
        if message.startswith("unrecognized arguments: "):
            import difflib
            known = sorted({o for a in _all_actions(self) for o in a.option_strings
                            if o.startswith("--")})
            for word in message[len("unrecognized arguments: "):].split():
                if word.startswith("--"):
                    near = difflib.get_close_matches(word.split("=")[0], known, n=1,
                                                     cutoff=0.6)
                    if near:
                        hint = f"; did you mean {' or '.join(near)}?"
                        break
        self.exit(EXIT_USAGE, f"{PROG}: error: {message}{hint} (see {self.prog} --help)\n")


def _all_actions(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """The parser's actions and its subcommands' (an unknown option of ``complete`` is
    reported by the top-level parser)."""
    out = list(parser._actions)
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sub in a.choices.values():
                out += _all_actions(sub)
    return out


def _formatter(prog: str) -> argparse.HelpFormatter:
    return argparse.HelpFormatter(prog, max_help_position=32)


def _color(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and 0.0 <= v <= 1.0):
        raise argparse.ArgumentTypeError(f"a colour component is in [0, 1], got {text}")
    return v


def _progress_option(p: argparse.ArgumentParser, log: str) -> None:
    p.add_argument("--progress", choices=("auto", "bar", "log", "none"), default="auto",
                   help=f"a bar on a terminal, {log} otherwise (default: auto)")


def _writer_options(p: argparse.ArgumentParser) -> None:
    from ..adapter.colors import COMPLETED_COLOR, OBSERVED_COLOR
    p.add_argument("--completed-color", nargs=3, type=_color, metavar=("R", "G", "B"),
                   help=f"colour of the completed points, 0-1 each (default: "
                        f"{_fmt_default(tuple(COMPLETED_COLOR))})")
    p.add_argument("--observed-color", nargs=3, type=_color, metavar=("R", "G", "B"),
                   help=f"colour of observed points where the input has none (default: "
                        f"{_fmt_default(tuple(OBSERVED_COLOR))})")
    p.add_argument("--sample", type=int, metavar="N",
                   help="for a mesh input: sample N points from its surface (seeded by "
                        "--seed) instead of using its vertices")
    p.add_argument("-q", "--quiet", action="store_true", help="print only errors")


def build_parser(show_all: bool = False) -> argparse.ArgumentParser:
    """The parser of the three commands; ``show_all`` lists the expert settings in help."""
    from .._version import version
    from ..io import CLOUD_SUFFIXES, MESH_SUFFIXES, OUTPUT_SUFFIXES
    p = _Parser(
        prog=PROG, formatter_class=_formatter,
        description="Complete incomplete 3D point clouds with complex-valued product-unit "
                    "networks (CPUN).",
        epilog="Exit status: 0 done, 1 an input failed, 2 usage or configuration error, "
               "130 interrupted. Each command's options: o3d-cpun COMMAND --help.")
    p.add_argument("--version", action="version", version=f"{PROG} {version()}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    c = sub.add_parser("complete", help="complete one file", formatter_class=_formatter,
                       usage=f"{PROG} complete IN [-o OUT] [--report R] [--html H] [options]",
                       description="Complete one point cloud or mesh file: the completed "
                       "cloud (-o), its report, review page, preview or surface, at least "
                       "one of them.")
    _help_all(c, "complete")
    c.add_argument("input", metavar="IN", help=f"a cloud ({' '.join(CLOUD_SUFFIXES)}) or a "
                   f"mesh (.ply with faces, {' '.join(MESH_SUFFIXES)})")
    c.add_argument("-o", "--output", metavar="OUT", type=Path,
                   help=f"the completed cloud ({' or '.join(OUTPUT_SUFFIXES)}) with the fields "
                        "completed and confidence")
    c.add_argument("--report", metavar="FILE.json", type=Path, help="write the JSON report")
    c.add_argument("--preview", metavar="FILE.png", type=Path,
                   help="write a figure of the observed and the completed points")
    c.add_argument("--html", metavar="FILE.html", type=Path,
                   help="write a review page: an offline 3-D view of the result and its report")
    c.add_argument("--mesh", metavar="FILE.ply", type=Path,
                   help="also write a screened Poisson surface of the completed cloud")
    c.add_argument("--viewpoint", nargs=3, type=float, metavar=("X", "Y", "Z"),
                   help="the cloud is one depth camera's view from this camera centre: "
                        "complete the side it could not see")
    c.add_argument("--region", nargs=6, type=float,
                   metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"),
                   help="complete only the holes this axis-aligned box (min corner, max "
                        "corner, in the cloud's units) touches")
    c.add_argument("--mkdir", action="store_true",
                   help="create the output folders that do not exist (default: refuse)")
    _progress_option(c, "a line per stage")
    _writer_options(c)
    add_config_arguments(c, show_all)

    b = sub.add_parser("batch", help="complete many files", formatter_class=_formatter,
                       usage=f"{PROG} batch INPUT... --out DIR [options]",
                       description="Complete every input file into a mirrored tree under "
                       "DIR: X.ply with X.report.json beside it, and a summary CSV.")
    _help_all(b, "batch")
    b.add_argument("inputs", metavar="INPUT", nargs="+",
                   help="files, folders (searched recursively) or globs ('scans/**/*.ply')")
    b.add_argument("--out", metavar="DIR", required=True, type=Path, help="output folder")
    b.add_argument("--format", choices=tuple(s[1:] for s in OUTPUT_SUFFIXES), default="ply",
                   help="output format (default: ply)")
    where = b.add_mutually_exclusive_group()
    where.add_argument("-j", "--jobs", type=int, metavar="N", default=1,
                       help="local worker processes, 0 = in this process (default: 1)")
    where.add_argument("--dask-scheduler", metavar="ADDRESS",
                       help="run on a Dask cluster (tcp://host:8786); paths must be the same "
                            "on every worker")
    b.add_argument("--resume", action="store_true",
                   help="skip inputs whose output and report are complete and unchanged")
    b.add_argument("--summary", metavar="FILE.csv", type=Path,
                   help="the summary CSV (default: DIR/summary.csv)")
    b.add_argument("--previews", action="store_true", help="write X.png beside each output")
    b.add_argument("--html", action="store_true",
                   help="write a review page X.html beside each output and DIR/index.html")
    b.add_argument("--mesh", action="store_true",
                   help="write a surface X.mesh.ply beside each output (screened Poisson)")
    _progress_option(b, "a line per file")
    _writer_options(b)
    add_config_arguments(b, show_all)

    q = sub.add_parser("params", help="print the settings as TOML", formatter_class=_formatter,
                       usage=f"{PROG} params [--all] [--config FILE.toml] [settings]",
                       description="Print the settings in force (defaults, --config, "
                       "options) as a TOML file to edit and pass back with --config.")
    _help_all(q, "params")
    q.add_argument("--all", action="store_true", help="list the expert settings too")
    add_config_arguments(q, show_all)
    return p


# --- configuration ------------------------------------------------------------------------

def config_from_args(args: argparse.Namespace) -> CompletionConfig:
    """Defaults (or ``--preset``'s), then the TOML file, then the options; raises
    UsageError naming the source."""
    cfg = CompletionConfig()
    if getattr(args, "preset", None):
        cfg = apply_preset(args.preset)
    if args.config is not None:
        values = _read_toml(args.config)
        for key, opt in _WRITER_OPTIONS.items():
            if key in values:
                raise UsageError(f"{args.config}: {key} is not a setting of the completion; "
                                 f"give the colour on the command line: {opt}")
        try:
            cfg = cfg.replace(**values)
        except ConfigError as e:
            raise UsageError(f"{args.config}: {e}") from e
    for f in config_fields():
        v = getattr(args, _DEST + f.name, None)
        if v is None:
            continue
        try:
            cfg = cfg.replace(**{f.name: tuple(v) if isinstance(v, list) else v})
        except ConfigError as e:
            raise UsageError(f"--{f.name.replace('_', '-')}: {e}") from e
    return cfg


#: A --config file larger than this is refused unread (every setting takes under 4 KB).
MAX_CONFIG_BYTES = 1 << 20


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        import tomllib
    except ImportError:  # pragma: no cover - Python 3.10
        try:
            import tomli as tomllib  # type: ignore[no-redef]
        except ImportError as e:
            raise UsageError("--config needs Python >= 3.11 or: pip install tomli") from e
    from ..io.common import special_kind
    kind = special_kind(path)
    if kind and kind != "a folder":
        raise UsageError(f"{path}: is {kind}, not a TOML file")
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_CONFIG_BYTES + 1)
        if len(data) > MAX_CONFIG_BYTES:
            raise UsageError(f"{path}: larger than {MAX_CONFIG_BYTES // 1024} KB: not a "
                             "settings file (o3d-cpun params writes one of about 3 KB)")
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise UsageError(f"{path}: is a folder, not a TOML file") from None
    except OSError as e:
        raise UsageError(f"{path}: cannot be read ({e.strerror or e})") from None
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]                   # a byte-order mark, as some editors write UTF-8
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise UsageError(f"{path}: not UTF-8 text (byte {e.start}); a TOML file is UTF-8")\
            from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise UsageError(f"{path}: not valid TOML: {e}") from None


def to_toml(cfg: CompletionConfig, expert: bool = False) -> str:
    """The settings as TOML under a heading per group, each key with its documentation
    as a comment. Without ``expert`` only the expert settings that differ from their
    defaults are listed (so the file still gives back ``cfg``)."""
    values = cfg.to_dict()
    defaults = CompletionConfig().to_dict()
    lines = [f"# {PROG} settings (pass back with --config FILE.toml)", "",
             "# --- main settings ---", ""]
    lines += _toml_fields(config_fields("main"), values)
    changed = [f for f in config_fields("expert") if values[f.name] != defaults[f.name]]
    if expert:
        lines += ["# --- expert settings ---", ""]
        lines += _toml_fields(config_fields("expert"), values)
    elif changed:
        lines += ["# --- expert settings (those changed; params --all lists every one) ---", ""]
        lines += _toml_fields(changed, values)
    else:
        lines += ["# expert settings at their defaults: o3d-cpun params --all lists them", ""]
    return "\n".join(lines)


def _toml_fields(fields: Iterator[dataclasses.Field] | list, values: dict) -> list[str]:
    lines = []
    for f in fields:
        lines.append(f"# {f.metadata['doc']} ({allowed(f)})")
        v = values[f.name]
        lines.append(f"# {f.name} =   (None: unset)" if v is None
                     else f"{f.name} = {json.dumps(v)}")
        lines.append("")
    return lines
