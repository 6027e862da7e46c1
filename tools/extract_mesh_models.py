"""Take the face-mesh models out of the official ``mediapipe==0.10.21`` wheel.

    python tools/extract_mesh_models.py [--wheel PATH]

The ``mesh`` front end (:mod:`gaze_pipeline.vision.mesh`) runs three of MediaPipe's legacy Face Mesh
models through LiteRT. Google ships them only inside the ``mediapipe`` wheels up to 0.10.21 (later
wheels ship no model; their Tasks API downloads ``.task`` files), and that wheel cannot be a
dependency of the project: it requires numpy < 2 and opencv-contrib-python, a second cv2 beside
opencv-python-headless. So the three files are committed under ``gaze_pipeline/vision/mesh_models/``
with the wheel's Apache-2.0 licence and a NOTICE, and this script is how they got there: it
downloads the wheel from PyPI with pip (or reads ``--wheel``), checks the wheel's own RECORD hash of
each file, copies them and the licence, and writes ``SHA256SUMS``, which
``tests/test_mesh.py`` checks the committed files against.
"""

import argparse
import base64
import hashlib
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "gaze_pipeline" / "vision" / "mesh_models"
WHEEL = "mediapipe==0.10.21"
#: Path inside the wheel -> file name in OUT.
MODELS = {
    "mediapipe/modules/face_detection/face_detection_short_range.tflite": "face_detection_short_range.tflite",
    "mediapipe/modules/face_landmark/face_landmark.tflite": "face_landmark.tflite",
    "mediapipe/modules/iris_landmark/iris_landmark.tflite": "iris_landmark.tflite",
}
LICENSE = "mediapipe-0.10.21.dist-info/LICENSE"
RECORD = "mediapipe-0.10.21.dist-info/RECORD"


def download_wheel(folder: Path) -> Path:
    """The cp311 manylinux wheel of ``mediapipe==0.10.21``, downloaded by pip (no dependencies)."""
    subprocess.run(
        [sys.executable, "-m", "pip", "download", "--no-deps", "--only-binary", ":all:", "--python-version",
         "3.11", "--platform", "manylinux_2_28_x86_64", "-d", str(folder), WHEEL],
        check=True,
    )  # fmt: skip
    (wheel,) = folder.glob("mediapipe-0.10.21-*.whl")
    return wheel


def record_hashes(wheel: zipfile.ZipFile) -> dict[str, str]:
    """The wheel's RECORD: path -> sha256 hex digest."""
    hashes = {}
    for line in wheel.read(RECORD).decode().splitlines():
        path, digest, _ = line.rsplit(",", 2)
        if digest.startswith("sha256="):
            raw = base64.urlsafe_b64decode(digest[len("sha256=") :] + "==")
            hashes[path] = raw.hex()
    return hashes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--wheel", type=Path, help="a downloaded mediapipe-0.10.21 wheel (default: pip downloads it)"
    )
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = args.wheel or download_wheel(Path(tmp))
        OUT.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(path) as wheel:
            expected = record_hashes(wheel)
            sums = []
            for inner, name in MODELS.items():
                data = wheel.read(inner)
                digest = hashlib.sha256(data).hexdigest()
                if digest != expected[inner]:
                    sys.exit(f"{path}: {inner} does not match the wheel's RECORD; download the wheel again")
                (OUT / name).write_bytes(data)
                sums.append(f"{digest}  {name}")
                print(f"{name}: {len(data)} bytes, sha256 {digest}")
            (OUT / "LICENSE").write_bytes(wheel.read(LICENSE))
    (OUT / "SHA256SUMS").write_text("\n".join(sums) + "\n")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
