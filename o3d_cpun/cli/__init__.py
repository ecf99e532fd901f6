"""The command line: ``o3d-cpun complete``, ``o3d-cpun batch`` and ``o3d-cpun params``.

:mod:`.options` builds the parser from the :class:`~o3d_cpun.CompletionConfig` fields and
reads ``--config`` files; :mod:`.commands` runs them. The top layer: it may import
everything in the package, and nothing imports it but ``python -m o3d_cpun``.
"""

from .commands import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, UsageError,
                   build_parser, config_from_args, console, exit_code, main, to_toml)

__all__ = ["main", "console", "build_parser", "config_from_args", "exit_code", "to_toml",
           "UsageError", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INTERRUPTED"]
