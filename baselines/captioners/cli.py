"""``ex2-captions``: the house-captions dataset and the captioner's training.

    ex2-captions build [-o runs/captions/house-captions-v1.json.gz]   views and references
    ex2-captions show [FILE] [--n 5]                                    a few views and their captions
    ex2-captions backbone                                               train the visual backbone
    ex2-captions regions                                                regions of every view (frozen backbone)
    ex2-captions train --layers 2                                       the Transformer: XE, then SCST
    ex2-captions export --layers 2 -o baselines/checkpoints/captioner-L2.pt
    ex2-captions pack runs/captions/captioner-L6/checkpoint.pt -o OUT   a checkpoint to carry elsewhere
    ex2-captions evaluate --captioner baselines.captioners.transformer [--split test]
                                                                        a captioner's quality on held-out views

Each training phase resumes when run again with the same arguments
(``baselines.captioners.training``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ex2_gym.interrupts import one_line_interrupt


def _check_output(parser: argparse.ArgumentParser, path: Path) -> None:
    """Exit with the problem (status 2) when ``-o path`` cannot be written, before any work."""
    from ex2_gym.paths import output_file_problem

    problem = output_file_problem(path)
    if problem:
        parser.exit(2, f"ex2-captions: error: {problem}\n")


def _pack(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """``ex2-captions pack``: a training checkpoint packed to carry to another machine."""
    from baselines.captioners.training import TrainingError, pack_checkpoint

    if args.out.resolve() == args.checkpoint.resolve():
        parser.error(f"-o {str(args.out)!r} is the checkpoint being packed: packing drops Adam's moments and "
                     "halves the weights' precision, so write the packed copy elsewhere")
    _check_output(parser, args.out)
    try:
        out = pack_checkpoint(args.checkpoint, args.out)
    except TrainingError as exc:
        parser.exit(2, f"ex2-captions: error: {exc}\n")
    print(f"packed {args.checkpoint} ({args.checkpoint.stat().st_size / 1e6:.0f} MB) -> {out} "
          f"({out.stat().st_size / 1e6:.0f} MB); the same training command resumes from it")
    return 0


@one_line_interrupt("ex2-captions", "a training keeps its last checkpoint and resumes from it with the same "
                    "command; an evaluation or export wrote nothing")
def main(argv: list[str] | None = None) -> int:
    from baselines.captioners.dataset import DEFAULT_PATH, DatasetError, build, load, write

    parser = argparse.ArgumentParser(prog="ex2-captions", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p_build = sub.add_parser("build", help="render the views and write their reference captions")
    p_build.add_argument("-o", "--out", type=Path, default=DEFAULT_PATH, help="dataset file to write (.json.gz)")
    p_build.add_argument("--houses", type=int, default=None, help="houses per split (default: all)")
    p_build.add_argument("--splits", default="train,val,test", help="comma-separated splits to build")
    p_show = sub.add_parser("show", help="print views of a dataset and their references")
    p_show.add_argument("path", type=Path, nargs="?", default=DEFAULT_PATH)
    p_show.add_argument("--split", default="train")
    p_show.add_argument("--n", type=int, default=5)
    p_eval = sub.add_parser("evaluate", help="a captioner's quality on held-out views (CIDEr-D, BLEU-4, Cov, P, F1)")
    p_eval.add_argument("--captioner", required=True, help="captioner module or module:factory")
    p_eval.add_argument("--captioner-option", action="append", default=[], metavar="KEY=VALUE")
    p_eval.add_argument("--dataset", type=Path, default=DEFAULT_PATH)
    p_eval.add_argument("--split", default="test", help="the dataset split whose views are described")
    p_eval.add_argument("--limit-views", type=int, default=0, help="only the first N views (0: all)")
    p_eval.add_argument("-o", "--out", type=Path, default=None,
                        help="results JSON (default runs/captions/quality-<captioner>-<split>.json)")
    p_pack = sub.add_parser("pack", help="a training checkpoint small enough to carry to another machine")
    p_pack.add_argument("checkpoint", type=Path, help="a captioner run's checkpoint.pt")
    p_pack.add_argument("-o", "--out", type=Path, required=True, help="the packed checkpoint to write")
    from dataclasses import fields

    from baselines.captioners.training import CaptionArgs

    for name, help_text in (("backbone", "train the visual backbone"), ("regions", "compute the regions"),
                            ("train", "train the captioner"), ("export", "write the shipped captioner")):
        p = sub.add_parser(name, help=help_text)
        for f in fields(CaptionArgs):
            p.add_argument("--" + f.name.replace("_", "-"), type=type(f.default), default=f.default)
        if name == "export":
            p.add_argument("-o", "--out", type=Path, required=True, help="weights file to write (.pt)")
    args = parser.parse_args(argv)
    from ex2_gym.device import hold_freed_memory

    hold_freed_memory()
    if args.command in ("backbone", "regions", "train", "export"):
        if args.command == "export":
            _check_output(parser, args.out)
        return _train(parser, args)
    if args.command == "pack":
        return _pack(parser, args)
    if args.command == "evaluate":
        return _evaluate(parser, args)
    if args.command == "build":
        splits = tuple(s for s in args.splits.split(",") if s)
        bad = [s for s in splits if s not in ("train", "val", "test")]
        if bad or not splits or (args.houses is not None and args.houses < 1):
            parser.error(f"--splits {args.splits!r} / --houses {args.houses}: splits are train, val, test; houses >= 1")
        if not args.out.name.endswith(".json.gz"):
            parser.error(f"-o {str(args.out)!r}: the dataset is a .json.gz file")
        _check_output(parser, args.out)
        doc = build(splits, args.houses)
        write(doc, args.out)
        counts = ", ".join(f"{k} {len(v)}" for k, v in doc["splits"].items())
        print(f"wrote {args.out}: {counts} views, 5+ references each, checksum {doc['checksum'][:12]}")
        return 0
    try:
        doc = load(args.path)
    except DatasetError as exc:
        parser.exit(2, f"ex2-captions: error: {exc}\n")
    views = doc["splits"].get(args.split)
    if views is None:
        parser.exit(2, f"ex2-captions: error: {args.path} has splits {', '.join(doc['splits'])}, not {args.split!r}\n")
    for v in views[: args.n]:
        print(f"{v['house']} {v['pose']} ({v['agent']}, {v['room']}): {', '.join(v['kinds']) or 'no objects'}")
        for r in v["references"]:
            print(f"    {r}")
    return 0


def _train(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    from dataclasses import fields

    from baselines.captioners.dataset import DatasetError
    from baselines.captioners.training import (
        CaptionArgs,
        TrainingError,
        TrainingStopped,
        compute_regions,
        export_captioner,
        train_backbone,
        train_captioner,
    )

    a = CaptionArgs(**{f.name: getattr(args, f.name) for f in fields(CaptionArgs)})
    from baselines.captioners.transformer import PAPER_LAYERS

    if a.layers not in PAPER_LAYERS:
        parser.error(f"--layers {a.layers}: the paper's captioners have 1, 2, 3 or 6 layers")
    from baselines.captioners.transformer_model import LR_SCHEDULES

    if a.lr_schedule not in LR_SCHEDULES:
        parser.error(f"--lr-schedule {a.lr_schedule!r}: expected {' or '.join(LR_SCHEDULES)}")
    ranges = {"seed": (0, 2**32 - 1), "backbone_epochs": (0, 1000), "xe_epochs": (0, 1000), "scst_epochs": (0, 1000),
              "views_per_batch": (1, 10_000), "checkpoint_every_s": (1, 10**7), "threads": (1, 256),
              "limit_views": (0, 10**9)}
    for name, (low, high) in ranges.items():
        value = getattr(a, name)
        if not low <= value <= high:
            parser.error(f"--{name.replace('_', '-')} {value:.3g}: expected {low} to {high:,}")
    try:
        if args.command == "backbone":
            print(f"backbone: {train_backbone(a)}")
        elif args.command == "regions":
            print(f"regions: {compute_regions(a)}")
        elif args.command == "train":
            print(f"captioner: {train_captioner(a)}")
        else:
            print(f"wrote {export_captioner(a, args.out)}")
    except (DatasetError, TrainingError, FileNotFoundError) as exc:
        parser.exit(2, f"ex2-captions: error: {exc}\n")
    except TrainingStopped as exc:  # the shell's code for a process ended by that signal
        parser.exit(128 + exc.signum, f"ex2-captions: {exc}\n")
    return 0


def _evaluate(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    import re

    from baselines.captioners.dataset import DatasetError
    from baselines.captioners.quality import evaluate_captioner, quality_table
    from ex2_gym.captioning import CaptionerError
    from ex2_gym.evaluation.arguments import parse_options
    from ex2_gym.metrics.speech_records import write_json

    if args.limit_views < 0:
        parser.error(f"--limit-views {args.limit_views}: expected 0 (all) or more")
    try:
        options = parse_options(args.captioner_option, "--captioner-option")
        result = evaluate_captioner(args.captioner, options, args.dataset, args.split, args.limit_views)
    except (DatasetError, CaptionerError, ValueError) as exc:
        parser.exit(2, f"ex2-captions: error: {exc}\n")
    name = re.sub(r"[^A-Za-z0-9._+-]", "_", args.captioner.rpartition(".")[2] +
                  "".join(f"-{v}" for v in options.values()))
    out = args.out or Path("runs/captions") / f"quality-{name}-{args.split}.json"
    write_json(result, out)
    print(quality_table([result]))
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
