"""Converters from public RGB-D dataset layouts to byogg sequence folders (``byogg convert ...``).

* :func:`convert_tum_rgbd`: a TUM RGB-D sequence (rgb.txt, depth.txt, groundtruth.txt).
* :func:`convert_7scenes`: a Microsoft 7-Scenes sequence or scene (frame-*.color/depth/pose).
* :func:`convert_tum_pairs`: TUM frame pairs in the case_*/img_prev.png layout.
* :func:`convert_gqcnn`: the gqcnn example RGB-D images, into a depth data set folder (still frames).

Each writes the sequence contract of :mod:`byogg.io.sequence` (depth in uint16 mm, ``poses.txt``
with world = the camera of frame 0, ``meta.json`` with the source, its licence and what was
assumed), atomically. The datasets are not byogg's: they are read from where the user keeps them
and are never part of the repository or a package.
"""

from byogg.io.datasets.gqcnn import convert_gqcnn
from byogg.io.datasets.seven_scenes import convert_7scenes
from byogg.io.datasets.tum_pairs import convert_tum_pairs
from byogg.io.datasets.tum_rgbd import TUM_CAMERAS, convert_tum_rgbd

__all__ = ["TUM_CAMERAS", "convert_7scenes", "convert_gqcnn", "convert_tum_pairs", "convert_tum_rgbd"]
