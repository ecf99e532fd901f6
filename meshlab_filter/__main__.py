"""``python -m meshlab_filter``: this package's filters and their parameters.

    python -m meshlab_filter                   # the filter names
    python -m meshlab_filter --params          # each filter's main parameters
    python -m meshlab_filter --params --all    # and its expert parameters
"""

from __future__ import annotations

import argparse

from .registry import filter_list, format_filter_parameter_list


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m meshlab_filter",
                                 description="List this package's PyMeshLab filters.")
    ap.add_argument("--params", action="store_true", help="print each filter's main parameters")
    ap.add_argument("--all", action="store_true",
                    help="the expert parameters too (implies --params)")
    args = ap.parse_args(argv)
    if not (args.params or args.all):
        print("\n".join(filter_list()))
        return 0
    print("\n\n".join(format_filter_parameter_list(name, expert=args.all)
                      for name in filter_list()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
