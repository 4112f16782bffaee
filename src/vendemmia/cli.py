"""The ``vendemmia`` command line.

    vendemmia harvest [--scenario S] [--seed N | --seeds A-B] [--config FILE] [--out DIR]
                      [--world default|vineyard] [--backend classical|learned] [--viewer]
                      [--video] [--no-record]
    vendemmia campaign SPEC [--workers K] [--ray ADDRESS|local] [--store PATH] [--out DIR]
                       [--retry-failed]
    vendemmia bench control [--ticks N] [--json PATH]
    vendemmia bench sim [--json PATH]
    vendemmia eval perception [--scenes N] [--seed S] [--backend classical|learned]
                              [--world default|vineyard]
                              [--real PATH [--split all|train|calibration|validation]
                              [--min-score P]] [--model PATH] [--threads N] [--json PATH]
    vendemmia train perception [--data PATH] [--out PATH] [--seed N] [--epochs N]
                               [--batch N] [--input-width PX] [--threads N]
    vendemmia render frames [--out DIR] [--shots visible:0,wrist:2,...]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import Any

# perception.detector.BACKENDS, spelt here so that the parser does not import perception
BACKENDS = ("classical", "learned")
LOOKS = ("default", "vineyard")  # mission.config.WorldSettings.look's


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
    from vendemmia.perception.detector import make_detector

    if args.real:
        from vendemmia.perception.learned.data import fixed_split, load_coco
        from vendemmia.perception.real_evaluation import evaluate_real, format_real

        # Photos have no depth: the learned backend reports bunches only.
        detector = make_detector(args.backend, peduncles=False, model=args.model,
                                 threads=args.threads)
        photos = load_coco(args.real)
        if args.split != "all":
            photos = fixed_split(photos)[args.split]
        figures = evaluate_real(args.real, detector, backend=args.backend,
                                min_score=args.min_score, images=photos)
        figures["split"] = args.split
        print(format_real(figures))
    else:
        from vendemmia.perception.evaluation import evaluate_perception, format_evaluation
        from vendemmia.world.config import WorldConfig

        world = WorldConfig.vineyard() if args.world == "vineyard" else WorldConfig()
        figures = evaluate_perception(scenes=args.scenes, seed=args.seed,
                                      detector=make_detector(args.backend, model=args.model,
                                                             threads=args.threads),
                                      world=world)
        figures["backend"] = args.backend
        figures["world"] = args.world
        print(f"backend: {args.backend}")
        print(format_evaluation(figures))
    _write_json(args.json, figures)
    return 0


def _render_frames(args: argparse.Namespace) -> int:
    from vendemmia.errors import InputError
    from vendemmia.mission.plan import OBSERVATION_ARM
    from vendemmia.world.frames import DEFAULT_SHOTS, write_frames

    shots = list(DEFAULT_SHOTS)
    if args.shots:
        try:
            shots = [(name, int(seed)) for name, seed in
                     (item.split(":", 1) for item in args.shots.split(","))]
        except ValueError:
            raise InputError("shots", f"expected scenario:seed,..., got {args.shots!r}") \
                from None
    for path in write_frames(args.out, OBSERVATION_ARM, shots):
        print(f"wrote {path}")
    return 0


def _train_perception(args: argparse.Namespace) -> int:
    try:
        from vendemmia.perception.learned.train import TrainConfig, train
    except ImportError as exc:  # pragma: no cover - depends on the installed extras
        print(f"vendemmia: training needs the 'train' extra (PyTorch): {exc}", file=sys.stderr)
        return 2
    epochs = {} if args.epochs is None else {"epochs": args.epochs}
    cfg = TrainConfig(data=Path(args.data), out=Path(args.out), seed=args.seed,
                      threads=args.threads, batch=args.batch, input_width=args.input_width,
                      **epochs)
    train(cfg)
    return 0


def _parse_seeds(text: str) -> list[int]:
    """``"0-19"`` or ``"1,4,7"`` → the seeds."""
    from vendemmia.errors import InputError

    try:
        if "-" in text:
            first, last = (int(v) for v in text.split("-", 1))
            seeds = list(range(first, last + 1))
        else:
            seeds = [int(v) for v in text.split(",")]
    except ValueError:
        raise InputError("seeds", f"expected A-B or a comma-separated list, got {text!r}") \
            from None
    if not seeds or min(seeds) < 0:
        raise InputError("seeds", f"expected non-negative seeds, got {text!r}")
    return seeds


def _harvest(args: argparse.Namespace) -> int:
    from rich.console import Console

    from vendemmia.mission.config import HarvestConfig, WorldSettings
    from vendemmia.mission.console import progress_bar, seeds_table, summary_table
    from vendemmia.mission.run import RunOptions, new_run_folder, run_harvest
    from vendemmia.world.scenario import Scenario

    scenario = Scenario.parse(args.scenario).value
    config = HarvestConfig.from_toml(args.config) if args.config else HarvestConfig()
    if args.world is not None:
        config = config.model_copy(update={"world": WorldSettings(look=args.world)})
    if args.backend is not None:
        config = config.model_copy(update={"harvest": config.harvest.model_copy(
            update={"detector": args.backend})})
    seeds = _parse_seeds(args.seeds) if args.seeds else [args.seed]
    console = Console()
    options = RunOptions(record=not args.no_record, video=args.video, viewer=args.viewer,
                         echo=len(seeds) == 1)
    summaries = []
    for seed in seeds:
        root = Path(args.out) if args.out else None
        if root is not None and len(seeds) > 1:
            root = root / f"{scenario}-{seed}"
        folder = root if root is not None else new_run_folder("runs", scenario, seed)
        with progress_bar(console, f"{scenario} seed {seed}",
                          config.harvest.max_sim_time) as update:
            summary = run_harvest(scenario, seed, config, folder, options=options,
                                  progress=update)
        summaries.append(summary)
        if len(seeds) == 1:
            console.print(summary_table(summary))
            console.print(f"run folder: {summary['folder']}")
    if len(seeds) > 1:
        console.print(seeds_table(summaries))
    _write_json(args.json, {"runs": summaries} if len(seeds) > 1 else summaries[0])
    return 0 if all(s["status"] == "completed" for s in summaries) else 1


def _campaign(args: argparse.Namespace) -> int:
    from rich.console import Console

    from vendemmia.campaign.campaign import run_campaign
    from vendemmia.campaign.console import (
        campaign_progress,
        campaign_table,
        failures_table,
        faults_table,
    )
    from vendemmia.campaign.spec import load_spec
    from vendemmia.errors import InputError

    spec = load_spec(args.spec)
    if args.workers < 1:
        raise InputError("workers", f"expected at least 1, got {args.workers}")
    out = Path(args.out) if args.out else Path("runs") / "campaigns" / spec.name
    store = Path(args.store) if args.store else out / "campaign.sqlite"
    console = Console()
    where = f"Ray {args.ray}" if args.ray else f"{args.workers} local worker(s)"
    with ExitStack() as stack:
        bar: dict[str, Any] = {}

        def start(total: int, done: int) -> None:
            console.print(f"campaign {spec.name}: {total} runs, {done} already in {store}; "
                          f"running {total - done} on {where}")
            bar["update"] = stack.enter_context(
                campaign_progress(console, spec.name, total, done))

        report = run_campaign(spec, store, out, workers=args.workers, ray_address=args.ray,
                              retry_failed=args.retry_failed, on_start=start,
                              on_result=lambda r: bar["update"](r))
    console.print(campaign_table(report))
    for table in (faults_table(report), failures_table(report)):
        if table is not None:
            console.print(table)
    timing = report["timing"]
    console.print(f"{timing['runs_executed']} runs in {timing['wall_s']:.0f} s "
                  f"({timing['runs_per_minute'] or 0:.1f} runs/min, {timing['backend']}); "
                  f"wrote {out / 'campaign.json'}, {out / 'campaign.png'}; store {store}")
    return 0 if report["failed_runs"] == 0 and report["missing_runs"] == 0 else 1


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``vendemmia`` command."""
    parser = argparse.ArgumentParser(
        prog="vendemmia",
        description="Shared-control grape harvesting: simulation, control and perception.",
    )
    commands = parser.add_subparsers(dest="command", required=True)

    harvest = commands.add_parser(
        "harvest", help="run a shared-control harvest in the simulated vineyard"
    )
    harvest.add_argument("--scenario", default="occluded",
                         help="visible, wrist, occluded (default: the paper's), multi, absent")
    harvest.add_argument("--seed", type=int, default=0)
    harvest.add_argument("--seeds", help="several runs one after the other, e.g. 0-19")
    harvest.add_argument("--config", metavar="FILE", help="a TOML file of settings")
    harvest.add_argument("--world", choices=LOOKS,
                         help="the world's look (default: the config's [world] look, "
                              "else default); vineyard: the row's look and stereo depth")
    harvest.add_argument("--backend", choices=BACKENDS,
                         help="perception's bunch detector (default: the config's "
                              "[harvest] detector, else classical)")
    harvest.add_argument("--out", metavar="DIR", help="the run folder (default: runs/...)")
    harvest.add_argument("--viewer", action="store_true", help="MuJoCo's viewer (display)")
    harvest.add_argument("--video", action="store_true", help="the head camera as MP4")
    harvest.add_argument("--no-record", action="store_true",
                         help="no bag and no figures (faster)")
    harvest.add_argument("--json", metavar="PATH", help="also write the summary here")
    harvest.set_defaults(handler=_harvest)

    campaign = commands.add_parser(
        "campaign", help="many harvests over scenarios × seeds × variants, with faults")
    campaign.add_argument("spec", metavar="SPEC", help="the campaign's TOML or YAML file")
    campaign.add_argument("--workers", type=int, default=1,
                          help="local worker processes (or the CPUs of --ray local)")
    campaign.add_argument("--ray", metavar="ADDRESS",
                          help="run on a Ray cluster: its address, or 'local' to start one")
    campaign.add_argument("--store", metavar="PATH",
                          help="the SQLite store (default: OUT/campaign.sqlite)")
    campaign.add_argument("--out", metavar="DIR",
                          help="campaign.json, campaign.png, the runs (default: "
                               "runs/campaigns/<name>)")
    campaign.add_argument("--retry-failed", action="store_true",
                          help="run again the runs stored as failed")
    campaign.set_defaults(handler=_campaign)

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
    perception.add_argument("--backend", choices=BACKENDS, default="learned",
                            help="the detector (default: learned)")
    perception.add_argument("--real", metavar="PATH",
                            help="evaluate on a COCO folder of real photos instead")
    perception.add_argument("--min-score", type=float, default=0.5,
                            help="with --real: score threshold of precision/recall/F1")
    perception.add_argument("--split", choices=("all", "train", "calibration", "validation"),
                            default="all",
                            help="with --real: the photos of the fixed split only")
    perception.add_argument("--model", metavar="PATH",
                            help="learned backend: an ONNX model instead of the shipped one")
    perception.add_argument("--threads", type=int, default=1,
                            help="learned backend: ONNX Runtime's intra-op threads (default 1)")
    perception.add_argument("--world", choices=LOOKS, default="default",
                            help="simulated scenes: the default frames or the vineyard's look "
                                 "and stereo depth (WorldConfig.vineyard())")
    perception.add_argument("--json", metavar="PATH")
    perception.set_defaults(handler=_eval_perception)

    render = commands.add_parser("render", help="pictures of the simulated cameras")
    render_kind = render.add_subparsers(dest="kind", required=True)
    frames = render_kind.add_parser(
        "frames", help="head-camera RGB and depth PNGs at the observation posture")
    frames.add_argument("--out", default="docs/frames", metavar="DIR")
    frames.add_argument("--shots", help="scenario:seed pairs, e.g. visible:0,multi:1")
    frames.set_defaults(handler=_render_frames)
    training = commands.add_parser("train", help="train a learned component")
    train_kind = training.add_subparsers(dest="kind", required=True)
    tp = train_kind.add_parser("perception", help="the learned bunch detector (ONNX)")
    tp.add_argument("--data", default="../shared/data/wgisd-train", metavar="PATH",
                    help="the COCO folder of real photos")
    tp.add_argument("--out", default="runs/perception-train", metavar="PATH",
                    help="where bunch_net.onnx, bunch_net.json and train_log.csv go")
    tp.add_argument("--seed", type=int, default=0)
    tp.add_argument("--epochs", type=int, default=None,
                    help="passes over the training images (default: the shipped model's, 130)")
    tp.add_argument("--batch", type=int, default=8)
    tp.add_argument("--input-width", type=int, default=512,
                    help="the network input's width (px, a multiple of 32)")
    tp.add_argument("--threads", type=int, default=None,
                    help="PyTorch threads (default: all cores)")
    tp.set_defaults(handler=_train_perception)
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
