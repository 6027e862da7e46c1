"""The 68 iBUG 300-W points of the paper's features, taken from MediaPipe's 468-point face mesh.

The mesh's topology is fixed, so a vertex index means the same place on every face; each iBUG point
(0-based, dlib's order: jaw 0-16, brows 17-26, nose 27-35, person's right eye 36-41, left eye 42-47,
mouth 48-67) is one vertex. iBUG's jaw points lie on the visible silhouette of the face, which moves
over the skin as the head turns, while a mesh vertex stays on the skin: the jaw agrees least.
"""

import numpy as np

#: Mesh vertex of each iBUG point, shape (68,).
IBUG68_FROM_MESH = np.array(
    [162, 234, 93, 58, 172, 136, 149, 148, 152, 377, 378, 365, 397, 288, 323, 454, 389]  # jaw
    + [71, 63, 105, 66, 107, 336, 296, 334, 293, 301]  # brows
    + [168, 197, 5, 4, 75, 97, 2, 326, 305]  # nose
    + [33, 160, 158, 133, 153, 144, 362, 385, 387, 263, 373, 380]  # eyes
    + [61, 39, 37, 0, 267, 269, 291, 405, 314, 17, 84, 181]  # outer lips
    + [78, 82, 13, 312, 308, 317, 14, 87],  # inner lips
    dtype=np.intp,
)
