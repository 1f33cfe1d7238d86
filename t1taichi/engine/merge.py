"""Whether a collapse merges its ends without folding the mesh, on the device.

The kernels test the one place where a collapse puts its merged vertex unless that folds (the
midpoint, or a pinched corner's far end): :func:`winds_once`, the device's copy of
:func:`t1taichi.mesh.rules.winds_once` (the rule's home and documentation, "Where the ends
merge"; the same arithmetic, tested equal).  A collapse that fails it goes to the host's T1
pass, which looks for another place (:func:`t1taichi.mesh.rules.merge_vertex`); such
collapses are rare, and the test is small, so the step's kernels stay small to compile.
The same count tells whether a vertex is folded (:func:`vertex_folded`, for the pinched
corners of :func:`t1taichi.engine.physics.cell_geometry`).
"""

import taichi as ti

from t1taichi.engine.state import P_TANFOLD


@ti.func
def _angle(d) -> ti.f64:
    """A pseudo-angle of direction d in [0, 4): increasing counter-clockwise from +x like the
    angle, without trigonometry (the host's ``rules._angle``)."""
    p = d[1] / (ti.abs(d[0]) + ti.abs(d[1]))
    if d[0] < 0.0:
        p = 2.0 - p
    elif d[1] < 0.0:
        p = 4.0 + p
    return p


@ti.func
def winds_once(s: ti.template(), e: ti.i32, keep: ti.i32) -> ti.i32:
    """Whether the arms of junction e's merged vertex, at ``keep``'s position (a pinched
    corner's far end) or at the midpoint (``keep`` = −1), wind once around it: counter-
    clockwise (a's arms after 2e, then b's after 2e + 1), exactly one step goes back in angle.
    Always 1 without the fold rules (``min_corner = 0``)."""
    ok = 1
    if s.par[P_TANFOLD] > 0.0:
        h = 2 * e
        a = s.he_org[h]
        b = s.he_org[h + 1]
        xm = 0.5 * (s.x[a] + s.x[b])
        if keep >= 0:
            xm = s.x[keep]
        first = 0.0
        last = 0.0
        back = 0
        n = 0
        for side in ti.static(range(2)):
            v = a
            if ti.static(side == 1):
                v = b
            deg = s.v_deg[v]
            j0 = 0
            for j in range(deg):
                if s.v_out[v, j] == h + side:
                    j0 = j
            for i in range(1, deg):
                t = _angle(s.x[s.he_org[s.v_out[v, (j0 + i) % deg] ^ 1]] - xm)
                if n == 0:
                    first = t
                elif last >= t:
                    back += 1
                last = t
                n += 1
        if last >= first:  # the step from the last arm back to the first
            back += 1
        ok = ti.cast(back == 1, ti.i32)
    return ok


@ti.func
def vertex_folded(s: ti.template(), v: ti.i32) -> ti.i32:
    """Whether vertex v's arms wind around it other than once, counted as in
    :func:`winds_once` (the device's copy of :func:`t1taichi.mesh.rules.vertex_folded`)."""
    deg = s.v_deg[v]
    first = 0.0
    last = 0.0
    back = 0
    for j in range(deg):
        t = _angle(s.x[s.he_org[s.v_out[v, j] ^ 1]] - s.x[v])
        if j == 0:
            first = t
        elif last >= t:
            back += 1
        last = t
    if last >= first:
        back += 1
    return ti.cast(back != 1, ti.i32)
