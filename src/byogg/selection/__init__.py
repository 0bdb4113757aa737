"""Selection stage: the grasp nearest to the camera, the distance trigger and the arrival rule."""

from byogg.selection.nearest import (
    Selection,
    SelectionConfig,
    select_nearest,
    select_on_arrival,
    surface_ahead,
)

__all__ = ["Selection", "SelectionConfig", "select_nearest", "select_on_arrival", "surface_ahead"]
