"""The ``vendemmia`` command line.

    vendemmia bench control [--ticks N] [--json PATH]
    vendemmia bench sim [--json PATH]
    vendemmia eval perception [--scenes N] [--seed S] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def _write_json(path: str | None, figures: dict[str, Any]) -> None:
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(figures, indent=2, sort_keys=True) + "\n")
        print(f"wrote {path}")


def _bench_control(args: argparse.Namespace) -> int:
    from vendemmia.bench.control import format_control_benchmark, run_control_benchmark

    figures = run_control_benchmark(ticks=args.ticks, seed=args.seed)
    print(format_control_benchmark(figures))
    _write_json(args.json, figures)
    return 0


def _bench_sim(args: argparse.Namespace) -> int:
    from vendemmia.bench.sim import format_sim_benchmark, run_full_sim_benchmark

    figures = run_full_sim_benchmark(seconds=args.seconds)
    print(format_sim_benchmark(figures))
    _write_json(args.json, figures)
    return 0


def _eval_perception(args: argparse.Namespace) -> int:
    from vendemmia.perception.evaluation import evaluate_perception, format_evaluation

    figures = evaluate_perception(scenes=args.scenes, seed=args.seed)
    print(format_evaluation(figures))
    _write_json(args.json, figures)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``vendemmia`` command."""
    parser = argparse.ArgumentParser(
        prog="vendemmia",
        description="Shared-control grape harvesting: simulation, control and perception.",
    )
    commands = parser.add_subparsers(dest="command", required=True)

    bench = commands.add_parser("bench", help="benchmarks that print figures")
    bench_kind = bench.add_subparsers(dest="kind", required=True)
    control = bench_kind.add_parser(
        "control", help="full control tick vs. OSQP and quadprog cascades"
    )
    control.add_argument("--ticks", type=int, default=5000, help="closed-loop ticks (≥ 100)")
    control.add_argument("--seed", type=int, default=0)
    control.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    control.set_defaults(handler=_bench_control)
    sim = bench_kind.add_parser("sim", help="simulation real-time factor and rendering time")
    sim.add_argument("--seconds", type=float, default=4.0, help="simulated seconds per run")
    sim.add_argument("--json", metavar="PATH")
    sim.set_defaults(handler=_bench_sim)

    evaluate = commands.add_parser("eval", help="evaluations on generated scenes")
    eval_kind = evaluate.add_subparsers(dest="kind", required=True)
    perception = eval_kind.add_parser("perception", help="detection and cut-point accuracy")
    perception.add_argument("--scenes", type=int, default=50)
    perception.add_argument("--seed", type=int, default=0)
    perception.add_argument("--json", metavar="PATH")
    perception.set_defaults(handler=_eval_perception)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``vendemmia`` console script."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    args = build_parser().parse_args(argv)
    from vendemmia.errors import VendemmiaError

    try:
        return int(args.handler(args))
    except VendemmiaError as exc:
        print(f"vendemmia: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
