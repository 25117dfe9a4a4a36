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


def extended_candidates(editor, v: int, limit: float) -> list[tuple]:
    """``Editor.candidates`` for the extended energy with splits (the learned pass): the same
    edits in the same order, ``collapse``, ``flips`` and ``n_ep_after`` inlined."""
    m = editor.m
    q, vq, r, frozen, outer = m.q, m.vq, m.r, m.frozen, m.outer
    ideal, bnd, w_b, w_ep = m.ideal, m.bnd, m.w_b, m.w_ep
    cands = []
    edges = set()

    def term(u, k):   # the energy change of u going to k quads (u not on the cut)
        ide = ideal[u]
        return (w_b if bnd[u] else w_ep) * ((k != 0 and k != ide) - (len(vq[u]) != ide))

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
            gain = 0.0
            gain += term(a, len(vq[a]) + len(vq[c]) - 2)
            gain += term(c, 0)
            gain += term(b, db - 1)
            gain += term(d, dd - 1)
            if gain > 0:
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
                if gain <= limit:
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
    cands.extend(e for e in editor.splits(v) if e[0] <= limit)
    cands.sort(key=lambda e: e[0])  # stable: collapses before flips on ties
    return cands
