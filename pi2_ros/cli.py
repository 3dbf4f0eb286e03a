"""The `pi2` command: training, benchmarks, bags and reports.

Each subcommand lives in its own module, which provides ``add_arguments(parser)`` and ``run(args) -> int``;
this file only maps names to modules. Subcommand modules keep their heavy imports inside ``run``.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys
from collections.abc import Sequence

# (command words, module, one-line help)
COMMANDS: list[tuple[tuple[str, ...], str, str]] = [
    (("train",), "pi2_ros.train", "train a task: start the learner and executor nodes, stop them at the end"),
    (("bench", "viapoint"), "pi2_ros.bench.viapoint", "via-point arm benchmark (the paper's table)"),
    (("bench", "tune"), "pi2_ros.bench.tune", "tune every updater alike on the tuning seeds (settings file)"),
    (("bench", "dog"), "pi2_ros.bench.dog", "robot-dog gap-jump benchmark (the paper's Fig. 2)"),
    (("bench", "optimum"), "pi2_ros.bench.optimum",
     "the via-point arm's noiseless cost at its optimum (CMA-ES run to convergence)"),
    (
        ("bench", "transport"),
        "pi2_ros.bench.transport",
        "ROS cost per roll-out against in-process and the floor",
    ),
    (("bench", "hosts"), "pi2_ros.bench.hosts",
     "training across emulated hosts: roll-outs/s against hosts and runs, Amdahl, slow links"),
    (("bench", "pi2-update"), "pi2_ros.bench.pi2_update", "time one PI2 update on one core"),
    (("bench", "recording"), "pi2_ros.bench.recording", "recording overhead: train with and without a bag"),
    (("bag", "info"), "pi2_ros.recording.info", "a recorded run: topics, counts, duration, config, cost"),
    (("bag", "recover"), "pi2_ros.recording.recover", "make the bag of a killed run complete and valid"),
    (("replay",), "pi2_ros.replay", "publish a bag's topics again, or --rerun its roll-outs"),
    (("report",), "pi2_ros.report", "learning curves, summary table and movement pictures from bags"),
]


def _available() -> list[tuple[tuple[str, ...], str, str]]:
    return [c for c in COMMANDS if importlib.util.find_spec(c[1]) is not None]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pi2",
        description="PI2 learning of DMP policies on ROS 2: train, benchmark, inspect and replay runs.",
    )
    groups: dict[str, argparse._SubParsersAction] = {}
    top = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for words, module, help_text in _available():
        subs = top
        for depth, word in enumerate(words[:-1]):
            key = " ".join(words[: depth + 1])
            if key not in groups:
                group = subs.add_parser(word, help=f"{word} subcommands")
                groups[key] = group.add_subparsers(dest=f"sub{depth}", metavar="SUBCOMMAND", required=True)
            subs = groups[key]
        sub = subs.add_parser(words[-1], help=help_text, description=help_text)
        sub.set_defaults(_module=module)
        importlib.import_module(module).add_arguments(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(importlib.import_module(args._module).run(args) or 0)
    except KeyboardInterrupt:
        print("pi2: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader of our output went away (`pi2 bag info BAG | head`): as a Unix filter, stop quietly.
        # stdout is pointed at /dev/null so the interpreter's final flush does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
