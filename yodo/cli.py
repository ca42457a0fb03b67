"""`yodo <stage> [hydra overrides]` and `yodo bench <name> [key=value ...]`."""

from __future__ import annotations

import json
import sys

from yodo.errors import YodoError
from yodo.stages import BENCHES, STAGES, resolve


def _help() -> str:
    lines = ["usage: yodo <stage> [hydra overrides ...]", "       yodo bench <name> [key=value ...]", "",
             "stages:"]
    lines += [f"  {s.name:<14} {s.help}" for s in STAGES.values()]
    lines += ["", "benchmarks (print one JSON object):"]
    lines += [f"  {name:<14} {doc}" for name, (_, doc) in BENCHES.items()]
    lines += ["", "Each stage is a Hydra app: `yodo <stage> --cfg job` prints its config,",
              "`yodo <stage> --help` its options. Configs live in conf/."]
    return "\n".join(lines)


def _bench(args: list[str]) -> int:
    if not args or args[0] not in BENCHES:
        name = args[0] if args else ""
        print(f"yodo bench: error: unknown benchmark '{name}'; known: {', '.join(BENCHES)}", file=sys.stderr)
        return 2
    try:
        result = resolve(BENCHES[args[0]][0])(args[1:])
    except YodoError as e:
        print(f"yodo bench {args[0]}: error: {e}", file=sys.stderr)
        return e.exit_code
    print(json.dumps(result))
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_help())
        return 0
    cmd, rest = argv[0], argv[1:]
    if cmd == "bench":
        return _bench(rest)
    if cmd not in STAGES:
        print(f"yodo: error: unknown stage '{cmd}'; known stages: {', '.join(STAGES)} (and 'bench')",
              file=sys.stderr)
        return 2
    if STAGES[cmd].one_core:
        from yodo.cores import pin_one_core

        pin_one_core()
    from yodo.hydra_app import run_stage

    return run_stage(STAGES[cmd], rest)


if __name__ == "__main__":
    sys.exit(main())
