"""Write the results of `evaluate_folders`: metrics.json, metrics.csv, metrics.md (a table shaped like
the paper's Fig. 4, then which of its numbers can be set beside the paper's) and two plots, speed_histograms.png and jerk_per_joint.png. Every file is
written atomically.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from gesture.files import atomic_write_bytes

SUMMARY_COLUMNS = (
    "files",
    "jerk_mean",
    "jerk_std",
    "acceleration_mean",
    "acceleration_std",
    "global_cca",
    "cca_per_file_mean",
    "cca_per_file_std",
    "hellinger",
)


def json_ready(value: object) -> object:
    """`value` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(value, dict):
        return {key: json_ready(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def fgd_cell(fgd: dict[str, float | None] | None, lengths: list[int], precision: int) -> str:
    """FGD values joined by ' / ' in chunk-length order, '–' for a skipped one or when FGD was skipped."""
    if not fgd:
        return "–"
    return " / ".join(number(fgd[str(length)], precision) for length in lengths)


def number(value: float, precision: int) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.{precision}f}"


def fgd_header(title: str, lengths: list[int]) -> str:
    return f"{title} ({' / '.join(str(n) for n in lengths)} frames)" if lengths else title


BESIDE_PAPER_NAMES = {
    "jerk": "Average jerk",
    "acceleration": "Average acceleration",
    "global_cca": "Global CCA",
    "hellinger": "Hellinger distance",
    "raw_fgd": "Raw FGD",
    "fgd": "FGD (feature space)",
}


def beside_paper_text(results: dict) -> str:
    """Markdown lines saying, per metric, whether it can be set beside the paper's numbers."""
    lines = ["Beside the paper's (GENEA 2022 full-body) numbers:", ""]
    for key, verdict in results["beside_paper"].items():
        lines.append(f"- {BESIDE_PAPER_NAMES[key]}: {verdict}")
    return "\n".join(lines) + "\n"


def comparable_metrics(results: dict) -> str:
    """The metrics that can be set beside the paper's, joined by `;` (the CSV's last column)."""
    return ";".join(key for key, verdict in results["beside_paper"].items() if verdict == "yes")


def markdown_report(results: dict) -> str:
    """metrics.md: a warning when FGD in the organisers' convention is not normalised by their
    published statistics, the table, then which of its numbers can be set beside the paper's."""
    warning = results.get("normalisation_warning")
    head = f"**Warning:** {warning}\n\n" if warning else ""
    return head + markdown_table(results) + "\n" + beside_paper_text(results)


def markdown_table(results: dict) -> str:
    """The Fig. 4-shaped table: a row per condition (natural first), jerk and acceleration as
    mean ± std over files, global CCA, Hellinger distance, feature-space FGD and raw-space FGD
    per chunk length."""
    lengths, raw_lengths = results["fgd_chunk_lengths"], results["raw_fgd_chunk_lengths"]
    header = ["Condition", "Average jerk (cm/s³)", "Average acceleration (cm/s²)", "Global CCA"]
    header += ["Hellinger distance", fgd_header("FGD", lengths), fgd_header("Raw FGD", raw_lengths)]
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    for name, row in results["conditions"].items():
        jerk = f"{number(row['jerk_mean'], 2)} ± {number(row['jerk_std'], 2)}"
        acceleration = f"{number(row['acceleration_mean'], 2)} ± {number(row['acceleration_std'], 2)}"
        lines.append(
            f"| {name} | {jerk} | {acceleration} | {number(row['global_cca'], 5)} | "
            f"{number(row['hellinger'], 5)} | {fgd_cell(row['fgd'], lengths, 3)} | "
            f"{fgd_cell(row['raw_fgd'], raw_lengths, 3)} |"
        )
    return "\n".join(lines) + "\n"


def csv_text(results: dict) -> str:
    """One CSV row per condition: the summary columns, one `fgd_<frames>` column per chunk length,
    one `raw_fgd_<frames>` column per raw-FGD chunk length, then `beside_paper`: the metrics that
    can be set beside the paper's, `;`-separated (the same on every row)."""
    lengths, raw_lengths = results["fgd_chunk_lengths"], results["raw_fgd_chunk_lengths"]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    header = [*(f"fgd_{n}" for n in lengths), *(f"raw_fgd_{n}" for n in raw_lengths)]
    writer.writerow(["condition", *SUMMARY_COLUMNS, *header, "beside_paper"])
    comparable = comparable_metrics(results)
    for name, row in results["conditions"].items():
        fgd = [row["fgd"][str(n)] if row["fgd"] else "" for n in lengths]
        raw = [
            row["raw_fgd"][str(n)] if row["raw_fgd"] and row["raw_fgd"][str(n)] is not None else ""
            for n in raw_lengths
        ]
        writer.writerow([name, *(row[column] for column in SUMMARY_COLUMNS), *fgd, *raw, comparable])
    return buffer.getvalue()


def figure_png(figure: Figure) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    return buffer.getvalue()


def speed_histogram_figure(results: dict) -> Figure:
    """Normalised speed histograms of every condition (frequency in % against cm/s); the first
    condition is natural motion."""
    settings = results["metrics_settings"]
    figure = Figure(figsize=(8, 4.5), layout="constrained")
    axes = figure.add_subplot()
    for name, row in results["conditions"].items():
        frequencies = np.asarray(row["speed_histogram"]) * 100
        centres = (np.arange(frequencies.size) + 0.5) * settings["bin_width"]
        axes.plot(centres, frequencies, label=f"{name} (H = {row['hellinger']:.3f})")
    # Most mass sits at low speeds: show the range that holds 99 % of natural motion's speeds.
    natural = np.cumsum(results["conditions"]["natural"]["speed_histogram"])
    shown = (int(np.searchsorted(natural, 0.99)) + 1) * settings["bin_width"]
    axes.set_xlim(0.0, min(settings["max_speed"], max(shown, 1.0)))
    # Static joints pile up in the first bin; a log scale keeps the rest of the curves readable.
    axes.set_yscale("log", nonpositive="mask")
    axes.set_xlabel("Joint speed (cm/s)")
    axes.set_ylabel(f"Frequency (%, bins of {settings['bin_width']} cm/s)")
    axes.set_title(f"Speed histograms (bins to {settings['max_speed']} cm/s; faster speeds not counted)")
    axes.legend()
    return figure


def jerk_figure(results: dict) -> Figure:
    """Per-joint average jerk of every condition as grouped bars."""
    joints = results["joints"]
    names = list(results["conditions"])
    figure = Figure(figsize=(max(8.0, 0.22 * len(joints)), 5), layout="constrained")
    axes = figure.add_subplot()
    width = 0.8 / len(names)
    positions = np.arange(len(joints))
    for k, name in enumerate(names):
        axes.bar(positions + k * width, results["conditions"][name]["jerk_per_joint"], width, label=name)
    axes.set_xticks(positions + 0.4 - width / 2, joints, rotation=90, fontsize=7)
    axes.set_ylabel("Average jerk (cm/s³)")
    axes.set_title("Average jerk per joint")
    axes.legend()
    return figure


def write_report(results: dict, output_dir: Path) -> dict[str, Path]:
    """Write the report files into `output_dir` (created); returns kind -> path."""
    output_dir = Path(output_dir)
    paths = {
        "json": output_dir / "metrics.json",
        "csv": output_dir / "metrics.csv",
        "markdown": output_dir / "metrics.md",
        "speed_histograms": output_dir / "speed_histograms.png",
        "jerk_per_joint": output_dir / "jerk_per_joint.png",
    }
    text = json.dumps(json_ready(results), indent=2, allow_nan=False) + "\n"
    atomic_write_bytes(paths["json"], text.encode("utf-8"))
    atomic_write_bytes(paths["csv"], csv_text(results).encode("utf-8"))
    atomic_write_bytes(paths["markdown"], markdown_report(results).encode("utf-8"))
    atomic_write_bytes(paths["speed_histograms"], figure_png(speed_histogram_figure(results)))
    atomic_write_bytes(paths["jerk_per_joint"], figure_png(jerk_figure(results)))
    return paths
