"""Channels: passages from the upstream to the downstream edge of the area (travel frame).

Hull channels: A* (networkx) from an entry gate through the gate graph, whose nodes are passable gates,
linked when they bound the same triangle, weighted by the distance between gate midpoints;
every exit gate feeds a virtual sink at the downstream edge. The heuristic
(distance left to the downstream edge along x) is admissible. Channels are searched one entry
at a time, widest entry first, and each takes its gates out of the graph, so channels never
share a gate, hence never a triangle, and sub-formations in different channels cannot meet
inside the hull. Strip channels: the bands between the obstacles and the area's side walls
(or the whole area when it holds no obstacle); lanes in a strip may sit anywhere across it.
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from companion.planning.obstacles.capacity import gate_capacity
from companion.planning.obstacles.gates import BoolArray, GateSet
from companion.planning.obstacles.model import Scene
from companion.planning.types import FloatArray

_SINK = "sink"


@dataclass(frozen=True, slots=True)
class Channel:
    """A passage: centreline (k x 2, travel frame, x_min .. x_max), narrowest gate, capacity.

    For a strip, `band_m` is its free lateral extent (lo, hi) and the centreline may shift
    laterally inside it; for a hull channel `band_m` is None.
    """

    kind: str  # "hull", "strip_low", "strip_high", "open"
    centreline: FloatArray
    narrowest_m: float
    capacity: int
    gates: tuple[int, ...] = ()
    band_m: tuple[float, float] | None = None

    @property
    def entry_y_m(self) -> float:
        return float(self.centreline[0, 1])


def _graph(gates: GateSet, usable: BoolArray, scene: Scene) -> nx.Graph:
    mid = gates.midpoints
    g: nx.Graph = nx.Graph()
    for tri in gates.triangles:
        ok = [k for k in tri if usable[k]]
        for i, a in enumerate(ok):
            for b in ok[i + 1 :]:
                g.add_edge(a, b, weight=float(np.hypot(*(mid[a] - mid[b]))))
    for k in np.flatnonzero(usable & gates.exit):
        g.add_edge(int(k), _SINK, weight=float(scene.x_max_m - mid[k, 0]))
    return g


def hull_channels(
    gates: GateSet, scene: Scene, spacing_m: float, safety_m: float, omega: float
) -> list[Channel]:
    """Gate-disjoint A* channels through the obstacle hull, widest entry first."""
    if len(gates) == 0:
        return []
    caps = gate_capacity(gates.free_length_m, spacing_m, safety_m, omega)
    usable = caps > 0
    g = _graph(gates, usable, scene)
    if _SINK not in g:
        return []
    mid = gates.midpoints
    x_of = {int(k): float(mid[k, 0]) for k in range(len(gates))}

    def heuristic(node: object, _target: object) -> float:
        return 0.0 if node == _SINK else scene.x_max_m - x_of[node]  # type: ignore[index]

    out: list[Channel] = []
    for entry in sorted(np.flatnonzero(usable & gates.entry), key=lambda k: -caps[k]):
        k0 = int(entry)
        if k0 not in g:
            continue
        try:
            path = nx.astar_path(g, k0, _SINK, heuristic=heuristic, weight="weight")
        except nx.NetworkXNoPath:
            continue
        used = [int(n) for n in path if n != _SINK]
        pts = mid[used]
        line = np.vstack([[scene.x_min_m, pts[0, 1]], pts, [scene.x_max_m, pts[-1, 1]]])
        narrow = float(gates.free_length_m[used].min())
        out.append(Channel("hull", line, narrow, int(caps[used].min()), tuple(used)))
        g.remove_nodes_from(used)
    return out


def strip_channels(scene: Scene, spacing_m: float, safety_m: float, omega: float) -> list[Channel]:
    """The bands beside the obstacles, between them and the area's side walls."""
    circ = scene.relevant
    if len(circ) == 0:
        bands = [("open", scene.y_min_m, scene.y_max_m)]
    else:
        bands = [
            ("strip_low", scene.y_min_m, float((circ[:, 1] - circ[:, 2]).min())),
            ("strip_high", float((circ[:, 1] + circ[:, 2]).max()), scene.y_max_m),
        ]
    out = []
    for kind, lo, hi in bands:
        width = hi - lo
        cap = int(gate_capacity(np.array([width]), spacing_m, safety_m, omega)[0]) if width > 0 else 0
        if cap <= 0:
            continue
        y = (lo + hi) / 2.0
        line = np.array([[scene.x_min_m, y], [scene.x_max_m, y]])
        out.append(Channel(kind, line, width, cap, (), (lo, hi)))
    return out
