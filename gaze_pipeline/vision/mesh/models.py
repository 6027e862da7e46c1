"""Model files of the face-mesh front end, checked and loaded once per process (LiteRT)."""

import hashlib
import os
import sys
import tempfile
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

import numpy as np

from gaze_pipeline.errors import ModelNotFoundError

MODEL_DIR = Path(__file__).parents[1] / "mesh_models"
#: The three model files and their roles.
MODEL_FILES = {
    "detector": "face_detection_short_range.tflite",
    "landmarks": "face_landmark.tflite",
    "iris": "iris_landmark.tflite",
}
_RESTORE = (
    "restore it: in a clone, git checkout -- gaze_pipeline/vision/mesh_models/ "
    "(or python tools/extract_mesh_models.py); else reinstall gaze-pipeline"
)


def mesh_model_path(role: str) -> Path:
    """Path of one of the committed face-mesh models, checked against ``mesh_models/SHA256SUMS``.

    Parameters
    ----------
    role : {"detector", "landmarks", "iris"}

    Raises
    ------
    ModelNotFoundError
        If the file is missing or its sha256 is not the one recorded; the message names the file and
        says how to restore it.
    """
    path = MODEL_DIR / MODEL_FILES[role]
    expected = _recorded_sums().get(path.name)
    if not path.is_file():
        raise ModelNotFoundError(f"{path}: face-mesh {role} model missing; {_RESTORE}")
    if expected is None or _sha256(path) != expected:
        raise ModelNotFoundError(f"{path}: face-mesh {role} model corrupt (sha256 differs); {_RESTORE}")
    return path


@lru_cache(maxsize=1)
def _recorded_sums() -> dict[str, str]:
    sums = MODEL_DIR / "SHA256SUMS"
    if not sums.is_file():
        raise ModelNotFoundError(f"{sums}: face-mesh model checksums missing; {_RESTORE}")
    return {name: digest for digest, name in (line.split() for line in sums.read_text().splitlines() if line)}


@lru_cache(maxsize=8)
def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class _Model:
    """One LiteRT interpreter, loaded once per process and role (about 10 ms each)."""

    def __init__(self, role: str) -> None:
        from ai_edge_litert.interpreter import Interpreter  # imported here: only this front end needs it

        path = mesh_model_path(role)
        try:
            with _stderr_to(tempfile.TemporaryFile()):
                # LiteRT's C++ prints "INFO: Created TensorFlow Lite XNNPACK delegate" on every load.
                self._it = Interpreter(model_path=str(path), num_threads=1)
                self._it.allocate_tensors()
        except (RuntimeError, ValueError) as err:
            raise ModelNotFoundError(
                f"{path}: face-mesh {role} model does not load ({err}); {_RESTORE}"
            ) from err
        self._input = self._it.get_input_details()[0]["index"]
        self._outputs = [d["index"] for d in self._it.get_output_details()]
        self.size = int(self._it.get_input_details()[0]["shape"][1])

    def __call__(self, tensor: np.ndarray) -> list[np.ndarray]:
        self._it.set_tensor(self._input, tensor[None])
        self._it.invoke()
        return [self._it.get_tensor(i)[0] for i in self._outputs]


@contextmanager
def _stderr_to(sink) -> None:
    """File descriptor 2 (where C++ libraries log) into ``sink`` for the block."""
    sys.stderr.flush()
    saved = os.dup(2)
    os.dup2(sink.fileno(), 2)
    try:
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        sink.close()


@lru_cache(maxsize=3)
def _model(role: str) -> _Model:
    return _Model(role)


def _tensor(crop: np.ndarray, scale: float, offset: float = 0.0) -> np.ndarray:
    """A crop as the models take it: float32, ``crop / scale + offset``, three channels (a
    grayscale crop repeated, as an RGB frame of a gray scene)."""
    tensor = crop.astype(np.float32) * np.float32(1 / scale) + np.float32(offset)
    return np.repeat(tensor[:, :, None], 3, axis=2) if tensor.ndim == 2 else tensor
