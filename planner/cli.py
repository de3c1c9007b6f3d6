"""The ``grasp`` command line: one subcommand per job, each in the module that owns it.

Every subcommand is a ``main(argv) -> int`` function in its own module, imported only
when it runs, so ``grasp --help`` stays fast and one stage's dependencies never load
for another.

Every command exits the same way (:func:`main` sees to it for all of them):

- 0 success; 3 a plan found no grasp (``grasp plan``); 2 bad input, with one line on
  standard error and nothing written (a :class:`planner.exceptions.PlannerError` or an
  unreadable file that reaches this far is reported as such; argparse errors are 2 too);
- 130 on Ctrl-C (``KeyboardInterrupt``): one line, no traceback; output files are
  written atomically (:mod:`planner.outfile`), so none is left half-written;
- 141 (128 + SIGPIPE, what a shell shows for a process a closed pipe stopped), quietly,
  when standard output is a pipe whose reader went away (``grasp library list | head``).

Anything else is a bug in the planner and keeps its traceback.
"""

from __future__ import annotations

import importlib
import os
import sys

from planner.exceptions import PlannerError

#: subcommand -> (module, one-line help). Each module defines ``main(argv) -> int``.
COMMANDS: dict[str, tuple[str, str]] = {
    "bench": ("planner.bench", "run a benchmark: core, search, plan, batch, baseline"),
    "figures": ("planner.planar.figures", "write the planar figures (paper Figs. 2-5) and results"),
    "view": ("planner.viewer", "web viewer (viser): regions, contacts, the hand, squeeze playback"),
    "plan": ("planner.plan", "plan a validated grasp of a mesh: grasp plan MESH --out plan.json"),
    "library": ("planner.library.cli", "grasp library: list | show | add | export"),
    "batch": ("planner.library.batch", "plan many meshes into a grasp library (processes or Ray)"),
}

USAGE = "usage: grasp COMMAND [ARGS...]\n\ncommands:\n" + "\n".join(
    f"  {name:<10} {text}" for name, (_, text) in COMMANDS.items()
)


#: Exit codes of every command (see the module docstring).
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141


def _one_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def _dispatch(args: list[str]) -> int:
    if not args or args[0] in ("-h", "--help"):
        print(USAGE)
        return 0 if args else EXIT_BAD_INPUT
    if args[0] in ("-V", "--version"):
        from planner import __version__

        print(f"grasp (planner) {__version__}")
        return 0
    name, rest = args[0], args[1:]
    if name not in COMMANDS:
        print(f"grasp: unknown command {name!r}\n\n{USAGE}", file=sys.stderr)
        return EXIT_BAD_INPUT
    module = importlib.import_module(COMMANDS[name][0])
    return int(module.main(rest))


def _silence_stdout() -> None:
    """Point standard output's descriptor at the null device (``os.dup2``: nothing is
    written to it) so that the interpreter's final flush cannot fail again."""
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, sys.stdout.fileno())
        os.close(null)
    except (AttributeError, OSError, ValueError):
        pass


def main(argv: list[str] | None = None) -> int:
    """Run ``grasp ARGS`` and return its exit code (see the module docstring)."""
    args = sys.argv[1:] if argv is None else list(argv)
    name = f" {args[0]}" if args and args[0] in COMMANDS else ""
    try:
        try:
            return _dispatch(args)
        finally:  # here, also after argparse's SystemExit, so a broken pipe is caught
            if sys.stdout is not None:
                sys.stdout.flush()
    except KeyboardInterrupt:
        print(f"grasp{name}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except (PlannerError, OSError) as exc:
        print(f"grasp{name}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
