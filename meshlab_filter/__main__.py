"""``python -m meshlab_filter``: print every filter of this package and its parameters."""

from __future__ import annotations

from .registry import filter_list, format_filter_parameter_list


def main() -> None:
    print("\n\n".join(format_filter_parameter_list(name) for name in filter_list()))


if __name__ == "__main__":
    main()
