"""``fwd evaluate DATASET`` — leave-one-subject-out accuracy, as the paper's Figures 10 and 11."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from typing import TYPE_CHECKING

from fwd.cli._common import LazyChoices, progress_line
from fwd.errors import ConfigError

if TYPE_CHECKING:
    from fwd.analysis.evaluation import Evaluation


CLASSIFIERS = LazyChoices("fwd.analysis.classify", "CLASSIFIERS")
VARIANTS = LazyChoices("fwd.analysis.features", "VARIANTS")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "evaluate", help="leave-one-subject-out accuracy of every classifier and feature variant",
        description="Prints the accuracy of every classifier on every feature variant (Figure 10), the "
        "accuracy per locomotion type over all of them (Figure 11) and a confusion matrix, by "
        "leave-one-subject-out cross-validation over a folder of labelled .fwdrec recordings.",
        epilog="examples:\n  fwd evaluate recordings/\n  fwd evaluate recordings/ --json\n"
        "  fwd evaluate recordings/ --plot accuracy.png",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("dataset", type=Path, metavar="DATASET", help="folder of labelled .fwdrec files")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--plot", type=Path, metavar="FILE.png", help="also plot Figures 10 and 11 (needs matplotlib)")
    parser.add_argument("--classifier", choices=CLASSIFIERS, default="svm_rbf", metavar="NAME",
                        help="for the confusion matrix: one of %(choices)s (default %(default)s)")
    parser.add_argument("--variant", choices=VARIANTS, default="relative_path", metavar="NAME",
                        help="for the confusion matrix: one of %(choices)s (default %(default)s)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fwd.analysis.dataset import load_dataset
    from fwd.analysis.evaluation import leave_one_subject_out

    print(f"reading {args.dataset} ...", file=sys.stderr)
    dataset = load_dataset(args.dataset, progress_line("  "))
    print(f"{len(dataset)} performances of {len(set(dataset.subjects))} subjects; cross-validating ...",
          file=sys.stderr)
    evaluation = leave_one_subject_out(dataset, progress=progress_line("  "))
    if args.json:
        print(json.dumps(evaluation.to_json(args.classifier, args.variant)))
    else:
        print(format_tables(evaluation, args.classifier, args.variant))
    if args.plot:
        plot(evaluation, args.plot)
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0


def format_tables(evaluation: Evaluation, classifier: str, variant: str) -> str:
    lines = [f"Leave-one-subject-out accuracy ({len(evaluation.labels)} performances, "
             f"{len(set(evaluation.subjects))} subjects) - cf. the paper's Figure 10", ""]
    lines.append(f"{'classifier':<12}" + "".join(f"{v:>17}" for v in VARIANTS))
    for name, row in evaluation.accuracy.items():
        lines.append(f"{name:<12}" + "".join(f"{100 * row[v]:16.1f}%" for v in VARIANTS))
    best = evaluation.best()
    lines += ["", f"best: {best[0]} on {best[1]}: {100 * best[2]:.1f}%", "",
              "Accuracy per type over all classifiers and variants (mean +- sd) - cf. Figure 11", ""]
    for kind, (mean, std) in evaluation.per_type().items():
        lines.append(f"{kind:<12}{100 * mean:6.1f}% +- {100 * std:4.1f}")
    matrix = evaluation.confusion(classifier, variant)
    short = [t[:10] for t in evaluation.types]
    lines += ["", f"Confusion matrix ({classifier}, {variant}): rows true type, columns predicted", ""]
    lines.append(f"{'':<12}" + "".join(f"{s:>11}" for s in short))
    for kind, row in zip(evaluation.types, matrix):
        lines.append(f"{kind:<12}" + "".join(f"{v:>11d}" for v in row))
    return "\n".join(lines)


def plot(evaluation: Evaluation, path: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise ConfigError("--plot needs matplotlib: pip install 'fwd[plot]'") from None
    import numpy as np

    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 4.8))
    names = list(evaluation.accuracy)
    width = 0.8 / len(VARIANTS)
    for i, variant in enumerate(VARIANTS):
        values = [100 * evaluation.accuracy[n][variant] for n in names]
        left.bar(np.arange(len(names)) + (i - 1.5) * width, values, width, label=variant)
    left.set_xticks(np.arange(len(names)), names, rotation=30)
    left.set_ylabel("accuracy (%)")
    left.set_ylim(0, 100)
    left.set_title("Accuracy by classifier and feature variant (LOSO)")
    left.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=4)
    per_type = evaluation.per_type()
    kinds = list(per_type)
    right.bar(kinds, [100 * per_type[k][0] for k in kinds], yerr=[100 * per_type[k][1] for k in kinds], capsize=3)
    right.set_ylim(0, 100)
    right.set_title("Accuracy per type (all classifiers and variants)")
    right.tick_params(axis="x", rotation=30)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
