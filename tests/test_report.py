"""report.md (train/report.py): where the fault-type errors lie, and the results against the
project's quality targets."""

import numpy as np
import pytest

from gearsim import ParameterError


def test_the_report_says_where_the_fault_type_errors_lie():
    from train.report import fault_type_errors
    # rows true, columns predicted: healthy, crack, spall, crack + spall
    c = [[10, 1, 0, 0], [2, 8, 0, 1], [3, 0, 7, 4], [0, 2, 5, 6]]
    by = {"rows": [{"severity": "1", "windows": 4, "called_healthy": 0.5},
                   {"severity": "2", "windows": 6, "called_healthy": 0.5}]}
    text = fault_type_errors("test", {"fault_type": {"confusion": c}, "by_snr": by})
    assert text.startswith("Of the 18 fault-type errors on `test` (36.7% of its 49 windows): ")
    for part in ("5 windows with a fault called healthy (2 of them level 1)",
                 "1 window without a fault called faulty",
                 "9 windows: a spall and a crack + spall taken for each other",
                 "3 windows: a crack and a crack + spall taken for each other"):
        assert part in text
    assert "a crack and a spall" not in text     # none of those
    assert fault_type_errors("x", {"fault_type": {"confusion": np.eye(4).tolist()}}) == (
        "On `x` no fault-type errors.")


def test_the_report_sets_the_results_against_the_targets():
    from omegaconf import OmegaConf

    from train.checks import _check_targets
    from train.report import _target_lines
    cfg = OmegaConf.create({"targets": {"fault_type_accuracy": 0.99, "severity_macro_f1": 0.9,
                                        "reference_fault_type_accuracy": 0.99,
                                        "shifted_set": "rig_shifted",
                                        "shifted_fault_type_accuracy": 0.9,
                                        "heldout_set": "rig_heldout",
                                        "heldout_fault_type_accuracy": 0.85,
                                        "heldout_reference_fault_type_accuracy": 0.95}})
    metrics = {"test": {"fault_type": {"accuracy": 0.995}, "severity": {"macro_f1": 0.7}},
               "test+reference": {"fault_type": {"accuracy": 0.985},
                                  "severity": {"macro_f1": 0.8}},
               "rig_shifted": {"fault_type": {"accuracy": 0.8}},
               "rig_heldout": {"fault_type": {"accuracy": 0.86}},
               "baseline_fault_type_accuracy": {"test": 0.3, "rig_shifted": 0.25,
                                                "test+reference": 0.99}}
    evals = {"test": ("d.h5", "test"), "test+reference": ("d.h5", "test"),
             "rig_shifted": ("rig_shifted.h5", "all"), "rig_heldout": ("h.h5", "all")}
    text = "\n".join(_target_lines(metrics, evals, cfg))
    assert "| test: fault type accuracy >= 0.99 | 0.995 | yes |" in text
    assert "| test: severity macro-f1 >= 0.9 | 0.700 | **no** |" in text
    assert "| test + reference: fault type accuracy >= 0.99 | 0.985 | **no** |" in text
    assert "| rig_shifted: fault type accuracy >= 0.9 | 0.800 | **no** |" in text
    assert "| rig_heldout: fault type accuracy >= 0.85 | 0.860 | yes |" in text
    # a target whose set was not evaluated says so
    assert ("| rig_heldout + reference: fault type accuracy >= 0.95 | not evaluated (no such "
            "set with reference records) | |") in text
    assert ("| rig_shifted: fault type ahead of the feature baseline (0.250) | 0.800 | yes |"
            in text)
    assert ("| test+reference: fault type ahead of the feature baseline (0.990) | 0.985 | "
            "**no** |") in text
    assert "docs/results.md" in text                    # a target missed: where to read why
    assert _target_lines(metrics, evals, OmegaConf.create({"targets": None})) == []
    for bad, words in (({"fault_type_accuracy": 1.5}, "targets.fault_type_accuracy"),
                       ({"accuracy": 0.9}, "targets: unknown key"),
                       ({"heldout_reference_fault_type_accuracy": -0.1},
                        "targets.heldout_reference_fault_type_accuracy")):
        with pytest.raises(ParameterError, match=words):
            _check_targets(OmegaConf.create({"targets": bad}))
