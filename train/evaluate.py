"""``python -m train.evaluate checkpoint=PATH data.path=FILE [data.split=...]``.

``reference=true|false|auto`` diagnoses each window against its instance's healthy reference
record (``/reference/signals``; ``auto``, the default: where the checkpoint was trained with
references and the dataset holds them). Any file of the dataset schema reads: version 1, and
version 2 with or without references.

``data.split=auto`` (the default) scores the test split of a checkpoint's own training data
(the file, or one generated from the same config) and every window of any other dataset;
``test``, ``val``, ``train`` or ``all`` choose (a warning where they reach windows the
checkpoint was trained or validated on).

``checkpoint=[A,B,...]`` evaluates the ensemble of those checkpoints (mean class
probabilities). With ``out_dir=DIR`` the confusion matrices and breakdowns are written there as
figures, every window's predictions and class probabilities as
``predictions_<dataset>_<split>.csv`` and all the metrics printed here (and the per-class ones)
as ``metrics_<dataset>_<split>.json``. ``eval_turns=K`` makes a synchronous-average model
(``model=tsa_cnn``) average its logits over K equal turns of its averages instead of the number
its checkpoint was trained with (``SynchronousAverages.eval_turns``; checkpoints from before
the option evaluate with one).
"""

from pathlib import Path

import hydra
from omegaconf import DictConfig

from gearsim._io import atomic_write
from gearsim.overrides import exit_on_parameter_error

from .data import TASKS
from .integrity import json_text
from .report import written_by_train
from .metrics import evaluate, evaluation_split


@hydra.main(config_path="../conf", config_name="evaluate", version_base="1.3")
@exit_on_parameter_error
def main(cfg: DictConfig) -> None:
    checkpoint = cfg.checkpoint
    if not isinstance(checkpoint, str):  # a list: an ensemble
        checkpoint = [str(c) for c in checkpoint]
    split = evaluation_split(checkpoint, cfg.data.path, cfg.data.split)
    reference = cfg.get("reference", "auto")
    m = evaluate(checkpoint, cfg.data.path, split, out_dir=cfg.out_dir,
                 eval_turns=cfg.eval_turns, device=cfg.device, reference=reference)
    tag = split + ("_reference" if m["reference"] else "")
    if cfg.out_dir is not None:  # everything, with what it was measured on
        record = {"checkpoint": checkpoint if isinstance(checkpoint, list) else [checkpoint],
                  "dataset": str(cfg.data.path), "split": split, **m}
        with atomic_write(Path(cfg.out_dir) / f"metrics_{Path(cfg.data.path).stem}_{tag}"
                          ".json", "w", what="the metrics", own=written_by_train) as fh:
            fh.write(json_text(record, indent=2))
    print(f"{cfg.data.path}, split {split}" + (" (data.split=auto)"
                                               if cfg.data.split == "auto" else "")
          + (", against the reference records" if m["reference"] else ", without references"))
    for t in TASKS:  # per class: precision, recall, and the confusion matrix's rows
        print(class_table(t, m[t]))
    if cfg.out_dir is None:
        print("(out_dir=DIR writes the confusion matrices as figures, every window's "
              "predictions and these metrics as JSON)")
    # how honest the probabilities are (expected calibration error with the checkpoint's
    # temperatures and without), and the share of windows unlike the training data
    print(json_text({"calibration": m["calibration"],
                      "out_of_distribution": m.get("out_of_distribution")}))
    # the machine-readable lines last
    print(json_text({t: {"accuracy": m[t]["accuracy"], "macro_f1": m[t]["macro_f1"]}
                      for t in TASKS}))
    if "by_snr" in m:  # fault-type accuracy by severity and SNR band: where it is lost
        print(json_text({"by_snr": m["by_snr"]}))
    if "by_arrangement" in m:  # fault type by where the faults sit (one tooth, ...)
        print(json_text({"by_arrangement": m["by_arrangement"]}))
    if "fault_size" in m:  # a checkpoint with the fault-size head: its errors (m)
        print(json_text({"fault_size": m["fault_size"]}))


def class_table(task: str, metrics: dict) -> str:
    """A task's per-class precision and recall and its confusion matrix (rows the true
    classes, columns the predicted ones, in the schema's class order) as plain text."""
    from datagen.schema import CLASS_NAMES

    names = CLASS_NAMES[task]
    width = max(len(n) for n in names) + 2
    lines = [f"{task}: {'class':<{width}}{'precision':>10}{'recall':>8}   confusion (rows true)"]
    for name, row in zip(names, metrics["confusion"]):
        p = metrics["precision"].get(name)
        r = metrics["recall"].get(name)
        lines.append(f"{'':{len(task) + 2}}{name:<{width}}"
                     f"{'' if p is None else f'{p:.3f}':>10}{'' if r is None else f'{r:.3f}':>8}"
                     f"   {' '.join(f'{c:5d}' for c in row)}")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
