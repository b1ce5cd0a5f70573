"""``python -m train.evaluate checkpoint=PATH data.path=FILE [data.split=...]``.

``checkpoint=[A,B,...]`` evaluates the ensemble of those checkpoints (mean class
probabilities). With ``out_dir=DIR`` the confusion matrices and breakdowns are written there as
figures, and every window's predictions and class probabilities as
``predictions_<dataset>_<split>.csv``. ``eval_turns=K`` makes a synchronous-average model
(``model=tsa_cnn``) average its logits over K equal turns of its averages instead of the number
its checkpoint was trained with (``SynchronousAverages.eval_turns``; checkpoints from before
the option evaluate with one).
"""

import json

import hydra
from omegaconf import DictConfig

from gearsim.cli import exit_on_parameter_error

from .data import TASKS
from .engine import evaluate


@hydra.main(config_path="../conf", config_name="evaluate", version_base="1.3")
@exit_on_parameter_error
def main(cfg: DictConfig) -> None:
    checkpoint = cfg.checkpoint
    if not isinstance(checkpoint, str):  # a list: an ensemble
        checkpoint = [str(c) for c in checkpoint]
    m = evaluate(checkpoint, cfg.data.path, cfg.data.split, out_dir=cfg.out_dir,
                 eval_turns=cfg.eval_turns)
    print(json.dumps({t: {"accuracy": m[t]["accuracy"], "macro_f1": m[t]["macro_f1"]}
                      for t in TASKS}))
    if "by_snr" in m:  # fault-type accuracy by severity and SNR band: where it is lost
        print(json.dumps({"by_snr": m["by_snr"]}))
    if "by_arrangement" in m:  # fault type by where the faults sit (one tooth, ...)
        print(json.dumps({"by_arrangement": m["by_arrangement"]}))
    if "fault_size" in m:  # a checkpoint with the fault-size head: its errors (m)
        print(json.dumps({"fault_size": m["fault_size"]}))


if __name__ == "__main__":
    main()
