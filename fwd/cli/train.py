"""``fwd train DATASET -o MODEL.json`` — fit a locomotion model on labelled recordings."""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

from fwd.cli._common import LazyChoices, progress_line


CLASSIFIERS = LazyChoices("fwd.analysis.classify", "CLASSIFIERS")
VARIANTS = LazyChoices("fwd.analysis.features", "VARIANTS")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "train", help="train a locomotion classifier on a folder of labelled recordings",
        description="DATASET is a folder of .fwdrec recordings labelled type, subject and finger_mm "
        "(fwd record --label ...). The model file is JSON (feature vectors, labels, classifier and "
        "variant) and is refitted when loaded.",
        epilog="examples:\n  fwd train recordings/ -o model.json\n"
        "  fwd train recordings/ -o model.json --classifier knn5 --variant relative_path",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("dataset", type=Path, metavar="DATASET", help="folder of labelled .fwdrec files")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="MODEL", help="model JSON to write")
    parser.add_argument("--classifier", choices=CLASSIFIERS, default="svm_rbf", metavar="NAME",
                        help="one of %(choices)s (default %(default)s)")
    parser.add_argument("--variant", choices=VARIANTS, default="relative_path", metavar="NAME",
                        help="one of %(choices)s (default %(default)s)")
    parser.add_argument("--source-note", default="", metavar="TEXT", help="where the data came from (stored)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fwd.analysis.dataset import load_dataset
    from fwd.analysis.model import LocomotionModel

    dataset = load_dataset(args.dataset, progress_line("reading "))
    note = args.source_note or f"fwd train {args.dataset.name}: {len(dataset)} performances"
    model = LocomotionModel(args.classifier, args.variant, source=note)
    model.fit(dataset.features[args.variant], dataset.labels, dataset.subjects)
    model.save(args.output)
    counts = ", ".join(f"{k} {v}" for k, v in sorted(Counter(dataset.labels).items()))
    print(f"trained {args.classifier} on {args.variant}: {len(dataset)} performances of "
          f"{len(set(dataset.subjects))} subjects ({counts}); wrote {args.output}", file=sys.stderr)
    return 0
