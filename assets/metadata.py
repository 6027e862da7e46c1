"""Metadata that stays small in the instance's event log: tables as Markdown without ``nan``, and
pictures as a thumbnail that links the full file in the warehouse."""

import base64

import cv2
import dagster as dg
import numpy as np
import pandas as pd

from gaze_pipeline.report import markdown_table

#: The largest thumbnail inlined in metadata (its base64 Markdown), in bytes.
THUMBNAIL_BYTES = 60_000


def table(df: pd.DataFrame, index: bool = False, floatfmt: str = ".3f") -> dg.MetadataValue:
    """``df`` as the report's Markdown table: numbers with ``floatfmt``, missing values as
    :data:`~gaze_pipeline.report.BLANK`."""
    return dg.MetadataValue.md(markdown_table(df.reset_index() if index else df, floatfmt))


def thumbnail(image: np.ndarray, alt: str, width: int = 600) -> dg.MetadataValue:
    """A JPEG of ``image`` at most ``width`` pixels wide, inlined as base64 Markdown of at most
    :data:`THUMBNAIL_BYTES` (smaller and coarser until it fits)."""
    quality = 80
    while True:
        scale = min(1.0, width / image.shape[1])
        small = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        ok, jpeg = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, quality])
        md = f"![{alt}](data:image/jpeg;base64,{base64.b64encode(jpeg.tobytes()).decode()})"
        if len(md) <= THUMBNAIL_BYTES or width <= 100:
            return dg.MetadataValue.md(md)
        width, quality = int(width * 0.75), max(40, quality - 10)


def png_bytes(image: np.ndarray) -> bytes:
    ok, png = cv2.imencode(".png", image)
    if not ok:
        raise ValueError("OpenCV could not encode the picture as PNG")
    return png.tobytes()


def contact_sheet(images: list[np.ndarray], per_row: int = 3, width: int = 480) -> np.ndarray:
    """``images`` (BGR) scaled to ``width`` pixels and laid out ``per_row`` to a row on white."""
    tiles = [cv2.resize(im, (width, round(im.shape[0] * width / im.shape[1])), interpolation=cv2.INTER_AREA)
             for im in images]  # fmt: skip
    rows = []
    for i in range(0, len(tiles), per_row):
        row = tiles[i : i + per_row] + [np.full((1, width, 3), 255, np.uint8)] * (
            per_row - len(tiles[i : i + per_row])
        )
        height = max(t.shape[0] for t in row)
        rows.append(
            np.hstack(
                [np.pad(t, ((0, height - t.shape[0]), (0, 0), (0, 0)), constant_values=255) for t in row]
            )
        )
    return np.vstack(rows)
