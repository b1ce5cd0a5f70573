"""Classifiers: plain ``nn.Module``s with one head per task (fault type, severity, location).

One module per model family: :mod:`~train.models.wdcnn` (the default), :mod:`~train.models.resnet`,
:mod:`~train.models.spectrum`, :mod:`~train.models.order_tracked` (order tracking in front of
any of them) and :mod:`~train.models.synchronous` (the synchronous-average model, its front end
in :mod:`~train.models.averaging`), :mod:`~train.models.teeth` (the tooth-symmetry model, its
per-tooth channels in :mod:`~train.models.toothwise`); the heads in :mod:`~train.models.heads`, the torch DSP they
share in :mod:`train.frontend`. A config's ``_target_`` names the class by its module
(``train.models.wdcnn.WDCNN``).
"""

from .heads import FAULT_TYPE_PARTS, MultiHead, fault_type_from_parts
from .order_tracked import OrderTracked
from .resnet import ResNet1D
from .spectrum import SpectrumCNN
from .synchronous import SynchronousAverages
from .teeth import ToothSymmetry
from .wdcnn import WDCNN

__all__ = ["WDCNN", "ResNet1D", "SpectrumCNN", "OrderTracked", "SynchronousAverages", "ToothSymmetry",
           "MultiHead", "FAULT_TYPE_PARTS", "fault_type_from_parts", "TRUSTED_MODEL_TARGETS",
           "RENAMED_MODEL_TARGETS"]

#: the ``_target_``s a checkpoint's stored model config may name (``train.checkpoint.
#: load_checkpoint`` refuses any other, so a checkpoint file cannot make Hydra call an
#: arbitrary function); a model class of your own is added here before loading its checkpoints
TRUSTED_MODEL_TARGETS = {f"{cls.__module__}.{cls.__name__}" for cls in
                         (WDCNN, ResNet1D, SpectrumCNN, OrderTracked, SynchronousAverages,
                          ToothSymmetry)}

#: the ``_target_``s of checkpoints written while the models were one module, and the class
#: each names now (``train.checkpoint.load_checkpoint`` reads them as those)
RENAMED_MODEL_TARGETS = {f"train.models.{cls.__name__}": f"{cls.__module__}.{cls.__name__}"
                         for cls in (WDCNN, ResNet1D, SpectrumCNN, OrderTracked,
                                     SynchronousAverages)}
