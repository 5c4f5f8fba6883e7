"""The daemon's seam to the estimator: model cache, per-user estimators, calibration.

Only this module imports :mod:`gloved.estimator`, so the reader and supervisor never depend on
its internals. Models are looked up in ``[daemon] model_dir`` first (``<glove_type>.npz``, e.g.
the output of ``glovectl fit``), then among the shipped defaults (``gloved/models``).
"""

from __future__ import annotations

import pathlib
import threading
from typing import Any

import numpy as np

from gloved.drivers import registry
from gloved.estimator.calibration import RITUAL_POSES, CalibrationError, calibrate_poses
from gloved.estimator.estimator import Estimator
from gloved.estimator.handsize import UserCalibration
from gloved.estimator.model import Model, default_model_path

#: (pose name, prompt) of each pose of the calibration ritual, in order (the estimator's poses)
RITUAL_STEPS: tuple[tuple[str, str], ...] = tuple((p.name, p.prompt) for p in RITUAL_POSES)

__all__ = [
    "RITUAL_STEPS",
    "CalibrationError",
    "ModelCache",
    "UnitConverter",
    "calibrate",
    "make_estimator",
    "pattern_names",
    "skeleton",
    "unit_converter",
]


class ModelCache:
    """Loads each glove type's model once (thread-safe); errors are re-raised as ValueError."""

    def __init__(self, model_dir: str = "") -> None:
        self.model_dir = pathlib.Path(model_dir).expanduser() if model_dir else None
        #: glove type -> (file, its identity when loaded, model)
        self._models: dict[str, tuple[pathlib.Path, tuple[int, ...] | None, Model]] = {}
        self._lock = threading.Lock()

    def path(self, glove_type: str) -> pathlib.Path:
        if self.model_dir is not None:
            own = self.model_dir / f"{glove_type}.npz"
            if own.exists():
                return own
        return default_model_path(glove_type)

    def get(self, glove_type: str) -> Model:
        with self._lock:
            entry = self._models.get(glove_type)
            if entry is None:
                path = self.path(glove_type)
                if not path.exists():
                    raise ValueError(
                        f"no model for glove type {glove_type!r}: {path} does not exist; fix: run "
                        "`make models` (shipped defaults) or `glovectl fit` and set "
                        "[daemon] model_dir"
                    )
                ident = _file_identity(path)
                entry = self._models[glove_type] = (
                    path,
                    ident,
                    Model.load(path, glove_type=glove_type),
                )
            return entry[2]

    def reloaded(self, model_dir: str) -> ModelCache:
        """The cache of a reloaded configuration: a model already loaded is kept when the same
        file, unchanged, would be loaded again; any other loads afresh on first use.

        A reload that changes no model must not rebuild the estimators: a new model object made
        every reader build its estimator again at its next connection, about 0.4 MB of fresh
        heap per glove each time (docs/daemon.md, Growth in the soak)."""
        new = ModelCache(model_dir)
        with self._lock:
            for glove_type, (path, ident, model) in self._models.items():
                unchanged = ident is not None and _file_identity(path) == ident
                if unchanged and new.path(glove_type) == path:
                    new._models[glove_type] = (path, ident, model)
        return new

    def clear(self) -> None:
        with self._lock:
            self._models.clear()


def _file_identity(path: pathlib.Path) -> tuple[int, ...] | None:
    """Device, inode, size and modification time of ``path`` (None if it cannot be read)."""
    try:
        st = path.stat()
    except OSError:
        return None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


#: the published ratios' smoothing over frames (the estimator's ``ratio_smoothing``): 0.5 keeps
#: them from flickering between patterns (mean frame-to-frame change of the ratios on real motion
#: -43 %, top-pattern changes 2.8 -> 1.7 a second, DG5) at a mean delay of one frame, and leaves
#: the angles' error unchanged (docs/modelling.md)
RATIO_SMOOTHING = 0.5


def make_estimator(model: Model, calibration: dict[str, Any] | None) -> Estimator:
    """An estimator with the user's hand size, gain and offset (``None``: model defaults) and
    the daemon's ratio smoothing."""
    if calibration is None:
        return Estimator.from_model(model, ratio_smoothing=RATIO_SMOOTHING)
    cal = UserCalibration.from_dict(calibration)
    return Estimator.from_model(
        model,
        hand_size_cm=cal.h_size_cm,
        gain=cal.gain,
        offset=cal.offset,
        ratio_smoothing=RATIO_SMOOTHING,
    )


def calibrate(model: Model, readings: dict[str, np.ndarray]) -> dict[str, Any]:
    """The ritual's pose readings ({pose: (5,)}, model units) -> the JSON-able calibration of
    one user, by the estimator's one calibration (the same function ``glovectl evaluate
    --adapt calibrate`` runs). Raises :class:`CalibrationError` (a ValueError) naming why the
    poses cannot calibrate."""
    return calibrate_poses(model, readings).to_dict()


def pattern_names(model: Model) -> list[str]:
    return [str(p) for p in model.pattern_names]


class UnitConverter:
    """Maps a frame's raw values (the glove's own units) into the model's units.

    ``counts``: the protocol's raw values are ADC counts (its spec says so), so a glove whose
    full scale differs from the model's (the 8-bit 5DT serial glove: 255; a 10-bit LucidGloves
    board: 1023) is rescaled; the DG5 VHand reports thousandths of full flexion whatever the
    unit and is never rescaled. ``scale`` is the model's full scale over the glove's (1.0 when
    they agree); a glove whose full scale is learnt while streaming (LucidGloves) passes its
    current :attr:`Glove.full_scale` with each frame. Published ``raw`` values stay in the
    glove's own units; estimates and the calibration ritual use the converted ones.
    """

    def __init__(self, counts: bool, glove_max: float, model_max: float) -> None:
        self.counts = bool(counts)
        self.model_max = float(model_max)
        self.glove_max = float(glove_max)
        self.scale = self._scale(self.glove_max)

    def _scale(self, glove_max: float) -> float:
        if not self.counts or glove_max <= 0 or glove_max == self.model_max:
            return 1.0
        return self.model_max / glove_max

    def __call__(self, raw: tuple[float, ...], full_scale: float | None = None
                 ) -> tuple[float, ...]:  # fmt: skip
        if full_scale is not None and full_scale != self.glove_max and self.counts:
            self.glove_max = float(full_scale)
            self.scale = self._scale(self.glove_max)
        s = self.scale
        return raw if s == 1.0 else tuple(v * s for v in raw)


def unit_converter(info: Any, model: Model) -> UnitConverter:
    """The converter for a glove (``GloveInfo``) feeding ``model``."""
    return UnitConverter(
        registry.spec(info.protocol).counts, float(info.raw_max), float(model.raw_max)
    )


def skeleton(
    angles_deg: list[float],
    ratios: dict[str, float],
    h_size_cm: float | None,
    hand: str,
) -> tuple[list[float], list[float], list[float]]:
    """The OpenXR hand skeleton of one pose (the estimator's ``hand_skeleton``): 15 angles
    (degrees), the pattern ratios by name, the hand size (cm; None: the default) and the side
    (``left``; anything else is drawn as a right hand), as the wire's flat lists: positions
    (26 x 3, m), orientations (26 x 4, quaternions x, y, z, w) and radii (26, m).

    The skeleton's module is imported on the first call (someone subscribed to a skeleton):
    a daemon nobody asks for skeletons never holds its 1 MB."""
    from gloved.estimator.skeleton import hand_skeleton

    s = hand_skeleton(angles_deg, ratios, h_size_cm, hand)
    return s.positions.ravel().tolist(), s.orientations.ravel().tolist(), s.radii.tolist()
