"""The energy of ``edits.EditMesh`` (module docstring there): interior EPs, close EP pairs and
boundary vertices off their ideal over a set of vertices, the change an edit's new valences
make, and the same energy from per-vertex parts kept while the mesh is unchanged."""
from __future__ import annotations

__all__ = ["OUT_OF_REACH", "EnergyMixin"]

OUT_OF_REACH = 1 << 20
"""The gain of an edit that would change the valence of a vertex on the cut (never taken)."""


class EnergyMixin:
    """``EditMesh``'s energy methods (they read its ``q``, ``vq``, ``frozen``, ``outer`` and,
    with the extended energy, ``ideal``, ``bnd``, ``w_ep``, ``w_b``)."""

    def n_ep_after(self, deg: dict[int, int]) -> float:
        """Change of the energy's EP part if the degrees became ``deg`` (vertex -> new
        degree, 0: removed)."""
        d = 0.0
        outer = self.outer
        vq = self.vq
        if self.extended:
            ideal, bnd, w_b, w_ep = self.ideal, self.bnd, self.w_b, self.w_ep
            for v, k in deg.items():
                if outer[v]:
                    return OUT_OF_REACH
                ide = ideal[v]
                d += (w_b if bnd[v] else w_ep) * ((k != 0 and k != ide) - (len(vq[v]) != ide))
            return d
        frozen = self.frozen
        for v, k in deg.items():
            if outer[v]:
                return OUT_OF_REACH
            if frozen[v]:
                continue
            d += (k not in (0, 4)) - (len(vq[v]) != 4)
        return d

    def energy(self, verts) -> tuple[float, int]:
        """(the energy, sum of squared valence deviations) over ``verts`` and the edges that
        touch them."""
        if self.extended:
            return self._energy_extended(verts)
        ep = 0
        dev = 0
        edges = set()
        vq, q, frozen = self.vq, self.q, self.frozen
        for v in verts:
            qv = vq[v]
            k = len(qv)
            if k == 0 or k == 4 or frozen[v]:
                continue
            ep += 1
            dev += (k - 4) * (k - 4)
            for i in qv:
                t = q[i]
                j = t.index(v)
                for u in (t[(j + 1) % 4], t[(j + 3) % 4]):
                    ku = len(vq[u])
                    if ku != 0 and ku != 4 and not frozen[u]:
                        edges.add((u, v) if u < v else (v, u))
        return ep + len(edges), dev

    def _energy_extended(self, verts) -> tuple[float, int]:
        ep = 0
        birr = 0
        dev = 0
        edges = set()
        bnd = self.bnd
        ideal = self.ideal
        vq = self.vq
        q = self.q
        for v in verts:
            qv = vq[v]
            k = len(qv)
            ide = ideal[v]
            if k == 0 or k == ide:
                continue
            dev += (k - ide) * (k - ide)
            if bnd[v]:
                birr += 1
                continue
            ep += 1
            for i in qv:  # the edges to irregular interior neighbours (they have quads)
                t = q[i]
                j = t.index(v)
                u = t[j - 3]
                if not bnd[u] and len(vq[u]) != ideal[u]:
                    edges.add((u << 32) | v if u < v else (v << 32) | u)
                u = t[j - 1]
                if not bnd[u] and len(vq[u]) != ideal[u]:
                    edges.add((u << 32) | v if u < v else (v << 32) | u)
        return self.w_ep * ep + len(edges) + self.w_b * birr, dev

    def energy_of(self, verts, parts: dict) -> float:
        """``energy(verts)[0]`` from each vertex's part (its term, its close-pair edges),
        kept in ``parts``: valid while the mesh is as when they were computed."""
        if not self.extended:
            return self.energy(verts)[0]
        ep = 0
        birr = 0
        edges: set = set()
        for v in verts:
            part = parts.get(v)
            if part is None:
                part = parts[v] = self._part(v)
            if part.__class__ is tuple:
                ep += 1
                edges.update(part)
            elif part:
                birr += 1
        return self.w_ep * ep + len(edges) + self.w_b * birr

    def _part(self, v: int):
        """v's part of ``_energy_extended``: 0 regular, 1 a boundary vertex off its ideal,
        else (an interior EP) the tuple of the keys of its edges to irregular interior
        neighbours."""
        vq, ideal, bnd, q = self.vq, self.ideal, self.bnd, self.q
        qv = vq[v]
        k = len(qv)
        if k == 0 or k == ideal[v]:
            return 0
        if bnd[v]:
            return 1
        keys = []
        for i in qv:
            t = q[i]
            j = t.index(v)
            u = t[j - 3]
            if not bnd[u] and len(vq[u]) != ideal[u]:
                keys.append((u << 32) | v if u < v else (v << 32) | u)
            u = t[j - 1]
            if not bnd[u] and len(vq[u]) != ideal[u]:
                keys.append((u << 32) | v if u < v else (v << 32) | u)
        return tuple(keys)
