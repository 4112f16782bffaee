"""The learned bunch detector: a small segmentation network (EfficientNet-Lite0 encoder) run
by ONNX Runtime, its post-processing into instances with calibrated scores, and its
training (:mod:`~vendemmia.perception.learned.train`, which needs PyTorch: the ``train``
extra). Import :class:`LearnedDetector` from here; nothing here downloads anything.
"""

from vendemmia.perception.learned.detector import LearnedDetector, default_model_path

__all__ = ["LearnedDetector", "default_model_path"]
