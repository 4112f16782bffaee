"""The pluggable detector interface.

A detector turns one RGB-D frame into image-space detections: bunch instance masks and
peduncle masks, each with a *calibrated* score (a probability that the detection is right).
Localisation, the peduncle prior, multi-view fusion and the score threshold are the
pipeline's business, not the detector's, so a learned backend (e.g. Mask R-CNN with
monocular depth, as in the paper) only has to implement :meth:`Detector.detect`.

Contract of ``detect(frame)``:

- returns a list of :class:`~vendemmia.perception.types.Detection`, masks of the frame's size;
- bunch instances do not share pixels (overlapping bunches are split);
- a peduncle's ``parent`` is the index of its bunch in the same list (−1 if unknown);
- it returns every candidate it has, low scores included: the pipeline applies the
  threshold;
- it never reads anything but the frame (no simulator segmentation or ground truth).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from vendemmia.camera import RgbdFrame
from vendemmia.errors import InputError
from vendemmia.perception.types import Detection


@runtime_checkable
class Detector(Protocol):
    """Anything with ``detect(frame) -> list[Detection]`` (see module docstring)."""

    def detect(self, frame: RgbdFrame) -> list[Detection]:
        """Bunch and peduncle detections of ``frame``, every candidate with its score."""
        ...


def check_detector(detector: object) -> Detector:
    """Return ``detector`` if it implements :class:`Detector`, else raise InputError."""
    if not isinstance(detector, Detector):
        raise InputError("detector", f"{type(detector).__name__} has no detect(frame) method")
    return detector


def check_frame(frame: object) -> RgbdFrame:
    """Return ``frame`` if it is an RgbdFrame, else raise InputError."""
    if not isinstance(frame, RgbdFrame):
        raise InputError("frame", f"expected an RgbdFrame, got {type(frame).__name__}")
    return frame


BACKENDS = ("classical", "learned")  # the detectors :func:`make_detector` builds by name


def make_detector(backend: str, peduncles: bool = True, model: str | None = None,
                  threads: int = 1) -> Detector:
    """The detector of a backend name: ``classical`` (:class:`~vendemmia.perception.
    ColourDetector`) or ``learned`` (:class:`~vendemmia.perception.learned.LearnedDetector`;
    ``model``: an ONNX file instead of the shipped one; ``threads``: the network's intra-op
    threads; ``peduncles``: whether it looks for them, geometrically)."""
    if backend == "classical":
        from vendemmia.perception.colour_detector import ColourDetector

        return ColourDetector()
    if backend == "learned":
        from vendemmia.perception.learned import LearnedDetector

        return LearnedDetector(model, threads=threads, peduncles=peduncles)
    raise InputError("backend", f"expected one of {BACKENDS}, got {backend!r}")
