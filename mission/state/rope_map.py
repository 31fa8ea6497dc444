"""The paper's rope map (its "SLAM"): where the drone is and where the rope has been, on two small grids.

Grid D holds the drone's cell, from the flight's pose estimate (``mission.state.pose``: dead reckoning
corrected by rope sightings). Grid R is a histogram of where the rope group was seen, placed from the
same estimate. Both are ``cells x cells`` squares of ``cell_m`` in the horizontal plane, centred on the
first place the rope was seen; positions beyond the edge fall in the edge cell. A search starts where the
rope was last seen (``last_seen_xy_m``), on the same estimate, and widens from there.
"""

from __future__ import annotations

import numpy as np

from mission.state.pose import PoseEstimate


class RopeMap:
    """The drone's cell and a histogram of rope sightings in a horizontal grid, both on the pose estimate."""

    def __init__(self, pose: PoseEstimate, cells: int = 11, cell_m: float = 0.05) -> None:
        self.pose = pose
        self.cells = cells
        self.cell_m = cell_m
        self.rope_counts = np.zeros((cells, cells), dtype=np.float64)
        self.origin_xy_m: np.ndarray | None = None
        self.last_seen_xy_m: np.ndarray | None = None
        """Where the rope group was last seen by a sighting the pose estimate took: where a search starts."""

    @property
    def drone_xy_m(self) -> np.ndarray:
        """Where the drone is, by the pose estimate."""
        return self.pose.xy_m

    def observe_rope(self, distance_m: float, lateral_m: float, taken: bool = True) -> None:
        """Count one sighting of the rope group, ``distance_m`` ahead and centred ``lateral_m`` right of the camera,
        in grid R; one the pose estimate ``taken`` is also where the rope was last seen."""
        rope_xy = self.pose.rope_xy_m(distance_m, lateral_m)
        if taken:
            self.last_seen_xy_m = rope_xy
        if self.origin_xy_m is None:
            self.origin_xy_m = rope_xy
        row, col = self.cell_of(rope_xy)
        self.rope_counts[row, col] += 1.0

    def cell_of(self, xy_m: np.ndarray) -> tuple[int, int]:
        """Grid cell (row = forward, col = right) of a map position, clipped to the grid."""
        origin = self.origin_xy_m if self.origin_xy_m is not None else self.drone_xy_m
        half = self.cells // 2
        col, row = np.floor((np.asarray(xy_m) - origin) / self.cell_m + 0.5).astype(int) + half
        return int(np.clip(row, 0, self.cells - 1)), int(np.clip(col, 0, self.cells - 1))

    def cell_centre_m(self, row: int, col: int) -> np.ndarray:
        """Map position of a cell's centre."""
        origin = self.origin_xy_m if self.origin_xy_m is not None else self.drone_xy_m
        half = self.cells // 2
        return origin + self.cell_m * np.array([col - half, row - half], dtype=float)

    def drone_cell(self) -> tuple[int, int]:
        """Grid D: the drone's cell."""
        return self.cell_of(self.drone_xy_m)

    def likely_rope_cells(self) -> list[tuple[int, int]]:
        """Cells where the rope was seen, most sightings first (ties: nearest the drone first)."""
        rows, cols = np.nonzero(self.rope_counts)
        drone_xy = self.drone_xy_m

        def rank(cell: tuple[int, int]) -> tuple[float, float]:
            distance_m = float(np.linalg.norm(self.cell_centre_m(*cell) - drone_xy))
            return (-self.rope_counts[cell], distance_m)

        return sorted(zip(rows.tolist(), cols.tolist()), key=rank)

    def most_likely_rope_m(self) -> np.ndarray | None:
        """Map position of the most likely rope cell, or None before the rope was ever seen."""
        cells = self.likely_rope_cells()
        return self.cell_centre_m(*cells[0]) if cells else None
