"""``python -m train``: train and evaluate a fault classifier (Hydra entry point)."""

import os
from pathlib import Path

import hydra
from omegaconf import DictConfig

from gearsim.overrides import exit_on_parameter_error

from .config import register
from .loop import run

register()


def _run_folder_follows_output_dir(argv: list) -> list:
    """``output_dir=X`` also makes X Hydra's run folder (its ``.hydra/`` record of the config
    and the log), so that a run given its folder leaves no time-stamped folder elsewhere; a
    ``hydra.run.dir=`` of the caller's or a sweep (``-m``) is left as it is."""
    given = [a.split("=", 1)[1] for a in argv if a.startswith("output_dir=")]
    sweep = {"-m", "--multirun"} & set(argv)
    if not given or sweep or any(a.startswith("hydra.run.dir=") for a in argv):
        return argv
    return [*argv, f"hydra.run.dir={given[-1]}"]


@hydra.main(config_path="../conf", config_name="train", version_base="1.3")
@exit_on_parameter_error
def main(cfg: DictConfig) -> None:
    metrics = run(cfg)
    if int(os.environ.get("RANK", "0")) == 0:
        print(summary_lines(metrics, cfg.output_dir))


def summary_lines(metrics: dict, out_dir) -> str:
    """The run's last words: per evaluation set the fault-type accuracy and severity macro-F1
    (the feature baseline's beside them), and where the report, metrics and checkpoint are."""
    base_ft = metrics.get("baseline_fault_type_accuracy") or {}
    base_sev = metrics.get("baseline_severity_macro_f1") or {}
    lines = []
    for name, m in metrics.items():
        if isinstance(m, dict) and "fault_type" in m and "severity" in m:
            line = (f"{name}: fault type accuracy {m['fault_type']['accuracy']:.3f}, "
                    f"severity macro-F1 {m['severity']['macro_f1']:.3f}")
            if name in base_ft:
                line += (f" (feature baseline {base_ft[name]:.3f} and "
                         f"{base_sev.get(name, float('nan')):.3f})")
            lines.append(line)
    out = Path(out_dir)
    lines.append(f"outputs in {out}/: report {out / 'report.md'}, metrics {out / 'metrics.json'}, "
                 f"checkpoint {out / 'best.pt'}")
    return "\n".join(lines)


if __name__ == "__main__":
    import sys
    sys.argv[1:] = _run_folder_follows_output_dir(sys.argv[1:])
    main()
