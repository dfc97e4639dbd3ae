"""Shortest paths through a room's free space: occupancy grid + Dijkstra.

The walls are inflated by the person's radius plus a margin; distance fields
to a goal cell come from scipy's Dijkstra on the 8-connected grid and are
cached per goal cell (the drone moves slowly across cells). A chaser heads
for the farthest cell of its descent path it can see in a straight line.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from catchme.eval.sim.world import World, segment_distance


class GridPlanner:
    """Occupancy grid of a world with cached Dijkstra distance fields.

    Parameters
    ----------
    world : World
        Room geometry (only the vertical faces matter).
    clearance : float
        Inflation of the walls (m): the person's radius plus a margin.
    cell : float
        Grid resolution (m); choice, 0.1 m resolves 1 m corridors.
    lookahead : int
        Cells of descent path examined for a visible waypoint; choice.
    """

    def __init__(self, world: World, clearance: float, cell: float = 0.1, lookahead: int = 25):
        x0, y0, x1, y1 = world.bounds
        self.x0, self.y0, self.cell = x0, y0, cell
        self.nx = int(math.ceil((x1 - x0) / cell))
        self.ny = int(math.ceil((y1 - y0) / cell))
        gx = x0 + (np.arange(self.nx) + 0.5) * cell
        gy = y0 + (np.arange(self.ny) + 0.5) * cell
        X, Y = np.meshgrid(gx, gy, indexing="ij")
        pts = np.stack([X.ravel(), Y.ravel()], 1)
        free = np.ones(len(pts), bool)
        for k in range(len(world.seg)):
            free &= segment_distance_many(pts, world.seg[k]) > clearance
        self.free = free.reshape(self.nx, self.ny)
        self.lookahead = lookahead
        self.graph = self._graph()
        self.cache: dict[int, np.ndarray] = {}

    def _graph(self):
        idx = np.arange(self.nx * self.ny).reshape(self.nx, self.ny)
        rows, cols, w = [], [], []
        for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
            i1, j0, j1 = self.nx - di, max(0, -dj), self.ny - max(0, dj)
            a = idx[0:i1, j0:j1]
            b = idx[di:i1 + di, j0 + dj:j1 + dj]
            ok = self.free.ravel()[a.ravel()] & self.free.ravel()[b.ravel()]
            rows.append(a.ravel()[ok])
            cols.append(b.ravel()[ok])
            w.append(np.full(ok.sum(), math.hypot(di, dj) * self.cell))
        r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
        n = self.nx * self.ny
        return coo_matrix((ww, (r, c)), shape=(n, n)).tocsr()

    def index(self, xy):
        """Grid cell (i, j) of a point, clipped to the grid."""
        i = min(max(int((xy[0] - self.x0) / self.cell), 0), self.nx - 1)
        j = min(max(int((xy[1] - self.y0) / self.cell), 0), self.ny - 1)
        return i, j

    def centre(self, i, j):
        return (self.x0 + (i + 0.5) * self.cell, self.y0 + (j + 0.5) * self.cell)

    def nearest_free(self, i, j):
        """The free cell nearest to (i, j) (the drone may hug a wall)."""
        if self.free[i, j]:
            return i, j
        fi, fj = np.nonzero(self.free)
        k = int(np.argmin((fi - i) ** 2 + (fj - j) ** 2))
        return int(fi[k]), int(fj[k])

    def field(self, goal_xy):
        """Path-length field (m) to the goal's cell, shape (nx, ny); inf unreachable."""
        gi, gj = self.nearest_free(*self.index(goal_xy))
        key = gi * self.ny + gj
        f = self.cache.get(key)
        if f is None:
            f = dijkstra(self.graph, directed=False, indices=key).reshape(self.nx, self.ny)
            if len(self.cache) > 512:
                self.cache.clear()
            self.cache[key] = f
        return f

    def path(self, start_xy, goal_xy, max_cells=10_000):
        """Cell path from start to goal by steepest descent of the field."""
        f = self.field(goal_xy)
        i, j = self.nearest_free(*self.index(start_xy))
        out = [(i, j)]
        for _ in range(max_cells):
            best, bi, bj = f[i, j], i, j
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    a, b = i + di, j + dj
                    if 0 <= a < self.nx and 0 <= b < self.ny and f[a, b] < best:
                        best, bi, bj = f[a, b], a, b
            if (bi, bj) == (i, j):
                break
            i, j = bi, bj
            out.append((i, j))
        return out

    def waypoint(self, start_xy, goal_xy):
        """The farthest point on the shortest path that is in straight sight."""
        cells = self.path(start_xy, goal_xy, self.lookahead)
        for c in reversed(cells[1:]):
            p = self.centre(*c)
            if self.visible(start_xy, p):
                return p
        return self.centre(*cells[min(1, len(cells) - 1)])

    def visible(self, a, b):
        """True when the segment a-b stays in free cells (sampled at cell/2)."""
        n = int(math.hypot(b[0] - a[0], b[1] - a[1]) / (self.cell / 2)) + 2
        xs = np.linspace(a[0], b[0], n)
        ys = np.linspace(a[1], b[1], n)
        i = np.clip(((xs - self.x0) / self.cell).astype(int), 0, self.nx - 1)
        j = np.clip(((ys - self.y0) / self.cell).astype(int), 0, self.ny - 1)
        ok = self.free[i, j]
        ok[0] = True  # the person's own cell may touch the inflation
        return bool(ok.all())


def segment_distance_many(pts, seg):
    """Distance from many points (N, 2) to one segment (2, 2), m."""
    p, q = seg
    e = q - p
    s = np.clip(((pts - p) @ e) / max(e @ e, 1e-12), 0, 1)
    r = pts - (p + s[:, None] * e)
    return np.hypot(r[:, 0], r[:, 1])


__all__ = ["GridPlanner", "segment_distance"]
