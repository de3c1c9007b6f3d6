"""The ``grasp`` command line: one subcommand per job, each in the module that owns it.

Every subcommand is a ``main(argv) -> int`` function in its own module, imported only
when it runs, so ``grasp --help`` stays fast and one stage's dependencies never load
for another.
"""

from __future__ import annotations

import importlib
import sys

#: subcommand -> (module, one-line help). Each module defines ``main(argv) -> int``.
COMMANDS: dict[str, tuple[str, str]] = {
    "bench": ("planner.bench", "run a benchmark: core, search, plan, batch"),
    "figures": ("planner.planar.figures", "write the planar figures (paper Figs. 2-5) and results"),
    "view": ("planner.viewer", "web viewer (viser): regions, contacts, the hand, squeeze playback"),
    "plan": ("planner.plan", "plan a validated grasp of a mesh: grasp plan MESH --out plan.json"),
    "library": ("planner.library.cli", "grasp library: list | show | add | export"),
    "batch": ("planner.library.batch", "plan many meshes into a grasp library (processes or Ray)"),
}

USAGE = "usage: grasp COMMAND [ARGS...]\n\ncommands:\n" + "\n".join(
    f"  {name:<10} {text}" for name, (_, text) in COMMANDS.items()
)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    if not args or args[0] in ("-h", "--help"):
        print(USAGE)
        return 0 if args else 2
    if args[0] in ("-V", "--version"):
        from planner import __version__

        print(f"grasp (planner) {__version__}")
        return 0
    name, rest = args[0], args[1:]
    if name not in COMMANDS:
        print(f"grasp: unknown command {name!r}\n\n{USAGE}", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[name][0])
    return int(module.main(rest))


if __name__ == "__main__":
    raise SystemExit(main())
