"""The greedy clean-up's candidate edits (``edits.Editor.candidates`` for the plain energy
without splits), with ``Editor.collapse`` and ``Editor.flips`` inlined: the same edits in the
same order, fewer Python calls."""
from __future__ import annotations

__all__ = ["plain_candidates"]


def plain_candidates(editor, v: int, limit: float) -> list[tuple]:
    """``Editor.candidates`` for the plain energy without splits (the greedy pass): the same
    edits in the same order, ``collapse`` and ``flips`` inlined and an edit over
    ``limit`` dropped as soon as its gain is known."""
    m = editor.m
    q, vq, r, frozen, outer = m.q, m.vq, m.r, m.frozen, m.outer
    cands = []
    edges = set()

    def term(u, k):   # the EP change of u going to k quads (u not on the cut)
        return 0 if frozen[u] else (k != 0 and k != 4) - (len(vq[u]) != 4)

    def around(u):
        out = set()
        for j in vq[u]:
            t = q[j]
            kk = t.index(u)
            out.add(t[(kk + 1) % 4])
            out.add(t[(kk + 3) % 4])
        return out

    for i in sorted(vq[v]):
        t = q[i]
        kv = t.index(v)
        for k in (kv, (kv + 1) % 4):  # both diagonals of each quad of v
            a, b, c, d = t[k], t[(k + 1) % 4], t[(k + 2) % 4], t[(k + 3) % 4]
            if frozen[a] or frozen[c]:
                continue
            db, dd = len(vq[b]), len(vq[d])
            if db <= 2 or dd <= 2 or outer[a] or outer[c] or outer[b] or outer[d]:
                continue
            da, dc = len(vq[a]), len(vq[c])
            gain = 0.0
            gain += ((da + dc - 2) not in (0, 4)) - (da != 4)
            gain += -(dc != 4)
            gain += term(b, db - 1)
            gain += term(d, dd - 1)
            if gain > 0 or gain > limit:
                continue
            if (around(a) & around(c)) - {b, d}:
                continue
            removed = [i]
            added = []
            for j in vq[c]:
                if j == i:
                    continue
                tj = q[j]
                if a in tj or r[j] != r[i]:
                    break
                removed.append(j)
                added.append([a if x == c else x for x in tj])
            else:
                cands.append((gain, removed, added, (a, c), "ep_collapse", None))
        for k in range(4):  # every edge of each quad of v
            a, b = t[k], t[(k + 1) % 4]
            edges.add((a, b) if a < b else (b, a))
    for a, b in sorted(edges):
        if frozen[a] and frozen[b]:
            continue
        eq = []
        for i in vq[a] & vq[b]:
            t = q[i]
            k = t.index(a)
            if t[(k + 1) % 4] == b or t[(k + 3) % 4] == b:
                eq.append(i)
        if len(eq) != 2 or r[eq[0]] != r[eq[1]]:
            continue
        i1, i2 = eq
        t1 = q[i1]
        k = t1.index(a)
        if t1[(k + 1) % 4] != b:
            i1, i2 = i2, i1
            t1 = q[i1]
            k = t1.index(a)
        t2 = q[i2]
        c, d = t1[(k + 2) % 4], t1[(k + 3) % 4]
        k2 = t2.index(b)
        if t2[(k2 + 1) % 4] != a:
            continue
        e, f = t2[(k2 + 2) % 4], t2[(k2 + 3) % 4]
        da, db = len(vq[a]), len(vq[b])
        if len({a, b, c, d, e, f}) != 6 or da <= 2 or db <= 2 or outer[a] or outer[b]:
            continue
        base = 0.0
        base += term(a, da - 1)
        base += term(b, db - 1)
        for (x, y, qa, qb) in ((c, e, [c, d, a, e], [e, f, b, c]),
                               (d, f, [d, a, e, f], [f, b, c, d])):
            if outer[x] or outer[y]:
                continue
            gain = base + term(x, len(vq[x]) + 1)
            gain += term(y, len(vq[y]) + 1)
            if gain <= 0 and gain <= limit and not m.adjacent(x, y):
                cands.append((gain, [i1, i2], [qa, qb], None, "ep_flip", None))
    cands.sort(key=lambda e: e[0])  # stable: collapses before flips on ties
    return cands


def extended_candidates(editor, v: int, limit: float, memo: dict | None = None
                        ) -> list[tuple]:
    """``Editor.candidates`` for the extended energy with splits (the learned pass): the same
    edits in the same order, ``collapse``, ``flips``, ``splits`` and ``n_ep_after`` inlined
    (every energy term is a small integer times a weight, so the sums are exact in any
    order). ``memo``: the flips of each edge found so far, for calls with the same ``limit``
    on the same mesh."""
    m = editor.m
    if memo is None:
        memo = {}
    q, vq, r, frozen, outer = m.q, m.vq, m.r, m.frozen, m.outer
    ideal, bnd, w_b, w_ep = m.ideal, m.bnd, m.w_b, m.w_ep
    cands = []
    edges = set()

    def flips(a, b):  # Editor.flips(a, b), those over ``limit`` left out
        if frozen[a] and frozen[b]:
            return ()
        eq = []
        for i in vq[a] & vq[b]:
            t = q[i]
            k = t.index(a)
            if t[k - 3] == b or t[k - 1] == b:
                eq.append(i)
        if len(eq) != 2 or r[eq[0]] != r[eq[1]]:
            return ()
        i1, i2 = eq
        t1 = q[i1]
        k = t1.index(a)
        if t1[k - 3] != b:
            i1, i2 = i2, i1
            t1 = q[i1]
            k = t1.index(a)
        t2 = q[i2]
        c, d = t1[k - 2], t1[k - 1]
        k2 = t2.index(b)
        if t2[k2 - 3] != a:
            return ()
        e, f = t2[k2 - 2], t2[k2 - 1]
        da, db = len(vq[a]), len(vq[b])
        if da <= 2 or db <= 2 or outer[a] or outer[b] or len({a, b, c, d, e, f}) != 6:
            return ()
        ia, ib = ideal[a], ideal[b]
        base = ((w_b if bnd[a] else w_ep) * ((da - 1 != ia) - (da != ia))
                + (w_b if bnd[b] else w_ep) * ((db - 1 != ib) - (db != ib)))
        out = []
        if not (outer[c] or outer[e]):  # to c-e
            dx, dy, ix, iy = len(vq[c]), len(vq[e]), ideal[c], ideal[e]
            gain = (base + (w_b if bnd[c] else w_ep) * ((dx + 1 != ix) - (dx != ix))
                    + (w_b if bnd[e] else w_ep) * ((dy + 1 != iy) - (dy != iy)))
            if gain <= 0 and gain <= limit and not m.adjacent(c, e):
                out.append((gain, [i1, i2], [[c, d, a, e], [e, f, b, c]], None, "ep_flip",
                            None))
        if not (outer[d] or outer[f]):  # to d-f
            dx, dy, ix, iy = len(vq[d]), len(vq[f]), ideal[d], ideal[f]
            gain = (base + (w_b if bnd[d] else w_ep) * ((dx + 1 != ix) - (dx != ix))
                    + (w_b if bnd[f] else w_ep) * ((dy + 1 != iy) - (dy != iy)))
            if gain <= 0 and gain <= limit and not m.adjacent(d, f):
                out.append((gain, [i1, i2], [[d, a, e, f], [f, b, c, d]], None, "ep_flip",
                            None))
        return out

    def around(u):
        out = set()
        for j in vq[u]:
            t = q[j]
            kk = t.index(u)
            out.add(t[kk - 3])
            out.add(t[kk - 1])
        return out

    for i in sorted(vq[v]):
        t = q[i]
        kv = t.index(v)
        for k in (kv, (kv + 1) % 4):  # both diagonals of each quad of v
            a, b, c, d = t[k], t[k - 3], t[k - 2], t[k - 1]
            if frozen[a] or frozen[c]:
                continue
            db, dd = len(vq[b]), len(vq[d])
            if db <= 2 or dd <= 2 or outer[a] or outer[c] or outer[b] or outer[d]:
                continue
            da, dc = len(vq[a]), len(vq[c])
            # the energy terms of a (to da + dc - 2 quads), c (removed), b and d (one less)
            ia, ib, ic, id_ = ideal[a], ideal[b], ideal[c], ideal[d]
            ka = da + dc - 2
            gain = ((w_b if bnd[a] else w_ep) * ((ka != 0 and ka != ia) - (da != ia))
                    - (w_b if bnd[c] else w_ep) * (dc != ic)
                    + (w_b if bnd[b] else w_ep) * ((db - 1 != ib) - (db != ib))
                    + (w_b if bnd[d] else w_ep) * ((dd - 1 != id_) - (dd != id_)))
            if gain > 0 or gain > limit:
                continue
            if (around(a) & around(c)) - {b, d}:
                continue
            removed = [i]
            added = []
            for j in vq[c]:
                if j == i:
                    continue
                tj = q[j]
                if a in tj or r[j] != r[i]:
                    break
                removed.append(j)
                added.append([a if x == c else x for x in tj])
            else:
                cands.append((gain, removed, added, (a, c), "ep_collapse", None))
        for k in range(4):  # every edge of each quad of v, as a << 32 | b (a < b)
            a, b = t[k], t[k - 3]
            edges.add((a << 32) | b if a < b else (b << 32) | a)
    for key in sorted(edges):  # the order of the (a, b) pairs
        got = memo.get(key)
        if got is None:
            got = memo[key] = flips(key >> 32, key & 0xFFFFFFFF)
        cands.extend(got)
    if not frozen[v]:  # splits
        fan = m.fan(v)
        if fan is not None:
            us, qs = fan
            n = len(us)
            iv = ideal[v]
            dv = len(vq[v])
            tv = w_b if bnd[v] else w_ep
            for i in range(n):
                for s in range(2, n - 1):
                    if s > n - s or (2 * s == n and i >= n // 2):
                        continue  # each cut once: the side of w is the smaller one
                    j = (i + s) % n
                    ui, uj = us[i], us[j]
                    if outer[v] or outer[ui] or outer[uj] or not vq[ui].isdisjoint(vq[uj]):
                        continue
                    di, dj, ii, ij = len(vq[ui]), len(vq[uj]), ideal[ui], ideal[uj]
                    gain = (tv * ((n - s + 1 != iv) - (dv != iv))
                            + (w_b if bnd[ui] else w_ep) * ((di + 1 != ii) - (di != ii))
                            + (w_b if bnd[uj] else w_ep) * ((dj + 1 != ij) - (dj != ij))
                            + w_ep * (s + 1 != 4))
                    if gain > 0 or gain > limit:
                        continue
                    side = [qs[(i + k) % n] for k in range(s)]
                    fan_side = tuple(us[(i + k) % n] for k in range(s + 1))
                    cands.append((gain, side, None, None, "ep_split", (v, ui, uj, fan_side)))
    cands.sort(key=lambda e: e[0])  # stable: collapses before flips on ties
    return cands
