"""``python -m train.evaluate checkpoint=PATH data.path=FILE [data.split=...]``.

``checkpoint=[A,B,...]`` evaluates the ensemble of those checkpoints (mean class
probabilities).
"""

import json

import hydra
from omegaconf import DictConfig

from gearsim.cli import exit_on_parameter_error

from .engine import evaluate


@hydra.main(config_path="../conf", config_name="evaluate", version_base="1.3")
@exit_on_parameter_error
def main(cfg: DictConfig) -> None:
    checkpoint = cfg.checkpoint
    if not isinstance(checkpoint, str):  # a list: an ensemble
        checkpoint = [str(c) for c in checkpoint]
    m = evaluate(checkpoint, cfg.data.path, cfg.data.split, out_dir=cfg.out_dir)
    print(json.dumps({t: {"accuracy": v["accuracy"], "macro_f1": v["macro_f1"]}
                      for t, v in m.items()}))


if __name__ == "__main__":
    main()
