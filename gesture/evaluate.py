"""Objective evaluation entry point (GENEA 2022 metrics; conf/evaluate.yaml):

    python -m gesture.evaluate natural=DIR generated=DIR output=DIR [fgd_model=FILE]

Writes metrics.json / .csv / .md and plots to `output` and prints the Markdown table. Feature-space
FGD uses `fgd_model`, or trains one on the natural folder and saves it as `output/fgd_autoencoder.pt`;
`raw_fgd=null` / `fgd=null` skip the two FGDs; `export_positions=DIR` writes the positions evaluated
as the organisers' `.npy` files (docs/evaluation.md).
"""

from __future__ import annotations

import logging
from pathlib import Path

from hydra.utils import instantiate
from omegaconf import DictConfig, ListConfig

from gesture.cli import command
from gesture.errors import InputError
from gesture.evaluation.compare import evaluate_folders
from gesture.evaluation.joint_fit import check_evaluation_joints
from gesture.evaluation.report import markdown_report, write_report

log = logging.getLogger(__name__)

FGD_FILE_NAME = "fgd_autoencoder.pt"


def generated_folders(generated: str | ListConfig | DictConfig | None) -> dict[str, Path]:
    """`generated` from the config -> condition name -> folder (a list names them by folder)."""
    if generated is None:
        return {}
    if isinstance(generated, DictConfig):
        return {str(name): Path(folder) for name, folder in generated.items()}
    folders = [Path(generated)] if isinstance(generated, str) else [Path(f) for f in generated]
    names = [folder.name for folder in folders]
    if len(set(names)) != len(names):
        raise InputError(
            f"generated folders share a name ({names}); give them names with generated={{name: DIR}}"
        )
    return dict(zip(names, folders, strict=True))


def run(cfg: DictConfig) -> dict:
    """Evaluate as `cfg` (conf/evaluate.yaml) says, write the report, print the table; returns the
    results. InputError before any work when the natural motion lacks the evaluation joints, naming
    the joint sets that fit its skeleton (`check_evaluation_joints`)."""
    output = Path(cfg.output)
    check_evaluation_joints(Path(cfg.natural), list(cfg.evaluation.joints), cfg.evaluation.name)
    fgd_enabled = cfg.fgd is not None
    given_model = None
    if fgd_enabled and cfg.fgd_model is not None:
        from gesture.evaluation.fgd import load_fgd  # torch: only for feature-space FGD

        given_model = load_fgd(Path(cfg.fgd_model))
    results = evaluate_folders(
        Path(cfg.natural),
        generated_folders(cfg.generated),
        joints=list(cfg.evaluation.joints),
        positions=cfg.positions,
        metrics=instantiate(cfg.metrics),
        npy_positions=cfg.npy_positions,
        paper_joints=cfg.evaluation.paper_tier,
        drop_last_frame=cfg.official_drop_last_frame,
        raw_fgd=instantiate(cfg.raw_fgd) if cfg.raw_fgd is not None else None,
        fgd_statistics=Path(cfg.fgd_statistics) if cfg.fgd_statistics is not None else None,
        fgd_model=given_model,
        fgd_training=instantiate(cfg.fgd) if fgd_enabled else None,
        fgd_save_path=output / FGD_FILE_NAME,
        export_positions=Path(cfg.export_positions) if cfg.export_positions is not None else None,
        export_layout=instantiate(cfg.export_layout),
    )
    paths = write_report(results, output)
    log.info("report written to %s", paths["markdown"].parent)
    print(markdown_report(results))
    return results


main = command("evaluate")(run)


if __name__ == "__main__":
    main()
