"""Per-element physics of the vertex model with active junctions (SPEC §2, §3, §7).

Every term is a small ``@ti.func`` over explicit fields of a
:class:`~t1taichi.engine.state.DeviceState`; both step engines
(:mod:`t1taichi.engine.steppers`) call the same functions in the same order, so they give
bit-identical results on the CPU.  Sums over the elements around a vertex or a cell run in a
fixed order (gather, no floating-point atomics).

Notation: half-edge ``h`` of junction ``e = h >> 1`` runs from ``he_org[h]`` to
``he_org[h ^ 1]`` with cell ``he_face[h]`` on its left (−1 for the outside).
"""


import taichi as ti

from t1taichi.engine import merge, rng
from t1taichi.engine.state import (
    DEV,
    DEV_PARK,
    ERR_CROSS,
    ERR_ELEM,
    ERR_INVERTED,
    ERR_JUMP,
    ERR_KIND,
    ERR_LOCAL_DT,
    ERR_MYOSIN,
    ERR_NAN,
    ERR_STEP,
    HALT,
    HALT_COLLAPSE,
    HALT_ERROR,
    HALT_REDO,
    HALT_SPLIT,
    I_ACT_BOTH,
    I_LEVELS,
    I_LOCAL_HALT,
    I_T1REF,
    LEVEL,
    MARK_SHIFT,
    MAX_DEGREE,
    P_ACT_HALF,
    P_ALPHA,
    P_DECAY_M,
    P_DECAY_V,
    P_DT,
    P_DT_LOCAL,
    P_DTZ,
    P_FMAX,
    P_FPULL,
    P_K0,
    P_KE,
    P_LIM,
    P_LSPLIT,
    P_LT1,
    P_M0,
    P_MAXMOVE,
    P_MPOOL,
    P_MYOLIM,
    P_NOISE,
    P_RTAU_M,
    P_TANCORNER,
    P_TANFOLD,
    P_TAU_M,
    P_TAU_V,
    P_TSTAR,
    P_ZETA,
    PINCHED,
)


@ti.func
def flag_error(s: ti.template(), kind: ti.i32, step: ti.i64, elem: ti.i32):
    """Record a guard failure: error bit, the step whose update is bad, lowest element."""
    ti.atomic_or(s.ctrl[HALT], HALT_ERROR)
    ti.atomic_or(s.ctrl[ERR_KIND], kind)
    ti.atomic_min(s.ctrl[ERR_ELEM], elem)
    ti.atomic_min(s.ctrl64[ERR_STEP], step)


# --- cells ------------------------------------------------------------------------------------
@ti.func
def cell_geometry(s: ti.template(), c: ti.i32, step: ti.i64):
    """Area (shoelace about the first vertex), perimeter, m_act, the pressure term κ (A − A0)
    and the perimeter tension Γ (P − P0) of cell c, and its pinched corner: the narrowest
    corner below ``min_corner`` (or turned inside out by less than ``rules.FOLD_WINDOW``, or
    further at a folded vertex),
    whose shorter side's half-edge goes to ``c_pinch[c]`` and that side's far end to
    ``c_pinch_far[c]`` (−1 if none; the device copy of
    :func:`t1taichi.mesh.rules.pinched_corners`, its home and documentation).  Each vertex
    is read once: a side starts where the previous one ended."""
    n = s.c_ns[c]
    x0 = s.x[s.he_org[s.c_he[c, 0]]]
    area = 0.0
    per = 0.0
    mact = 0.0
    best = s.par[P_TANCORNER]
    tan_fold = s.par[P_TANFOLD]
    pin = -1
    far = -1
    hp = s.c_he[c, n - 1]
    e_in = x0 - s.x[s.he_org[hp]]  # the last side ends at the first vertex
    a = x0 - x0
    for j in range(n):
        h = s.c_he[c, j]
        b = s.x[s.he_org[h ^ 1]] - x0
        area += a[0] * b[1] - a[1] * b[0]
        e_out = b - a
        per += e_out.norm()
        mact += s.myo[h]
        if tan_fold > 0.0:  # the corner at h's origin, from e_out counter-clockwise to −e_in
            dot = -(e_in[0] * e_out[0] + e_in[1] * e_out[1])
            if dot > 0.0:  # below 90° or above 270° (only then the cross product: most are not)
                cross = e_in[0] * e_out[1] - e_in[1] * e_out[0]
                # narrower than min_corner, or just turned inside out (cross < 0), or
                # further at a folded vertex: narrowest first
                pinched = 0
                if cross < best * dot:
                    pinched = 1
                    if cross <= -tan_fold * dot:  # (rare: a corner between 270° and 330°)
                        pinched = merge.vertex_folded(s, s.he_org[h])
                if pinched != 0:
                    best = cross / dot
                    if e_out[0] * e_out[0] + e_out[1] * e_out[1] <= \
                            e_in[0] * e_in[0] + e_in[1] * e_in[1]:
                        pin = h
                        far = s.he_org[h ^ 1]
                    else:
                        pin = hp
                        far = s.he_org[hp]
            e_in = e_out
            hp = h
        a = b
    area *= 0.5
    s.c_area[c] = area
    s.c_perim[c] = per
    s.c_press[c] = s.c_kappa[c] * (area - s.c_A0[c])  # what every side reads, once per cell
    s.c_ptens[c] = s.c_gamma[c] * (per - s.c_P0[c])
    s.c_mact[c] = mact
    s.c_pinch[c] = pin
    s.c_pinch_far[c] = far
    if pin >= 0:
        s.ctrl[PINCHED] = 1  # (every writer writes 1: no race on the value)
    if not area > 0.0:  # also catches NaN
        flag_error(s, ERR_INVERTED if area == area else ERR_NAN, step - 1, c)


@ti.func
def pinch_far(s: ti.template(), e: ti.i32) -> ti.i32:
    """If junction e (not shorter than l_T1) is the shorter side of a pinched corner of one
    of its cells, the end a collapse keeps (the side's far end); else −1."""
    h = 2 * e
    c0 = s.he_face[h]
    c1 = s.he_face[h + 1]
    far = -1
    if s.length[e] >= s.par[P_LT1]:
        if c0 >= 0 and s.c_pinch[ti.max(c0, 0)] == h:
            far = s.c_pinch_far[c0]
        elif c1 >= 0 and s.c_pinch[ti.max(c1, 0)] == h + 1:
            far = s.c_pinch_far[c1]
    return far


@ti.func
def outline_links(s: ti.template(), e: ti.i32):
    """The outline's sides next to junction e, for :func:`outline_far`: ``e_onext[e]`` the
    half-edge leaving e's end b (e's half-edge with the outside on its left runs a → b) with
    the outside on its left, the next side; ``e_oprev[e]`` the half-edge leaving a whose twin
    has the outside on its left, the previous side reversed.  −1 off the boundary and where an
    end touches the outside other than once (:func:`outline_far` then searches that end's
    half-edges).  The outline changes only in the host's T1 passes (device collapses are away
    from the boundary), so the step kernels compute this once per batch."""
    h = 2 * e
    if s.he_face[h] >= 0:
        h = 2 * e + 1
    nxt = -1
    prv = -1
    if s.he_face[h] < 0:
        a = s.he_org[h]
        b = s.he_org[h ^ 1]
        n_next = 0
        n_prev = 0
        for j in ti.static(range(MAX_DEGREE)):
            g = s.v_out[b, j]
            if g >= 0 and s.he_face[ti.max(g, 0)] < 0:
                n_next += 1
                nxt = g
            g = s.v_out[a, j]
            if g >= 0 and s.he_face[ti.max(g, 0) ^ 1] < 0:
                n_prev += 1
                prv = g
        if n_next != 1:
            nxt = -1
        if n_prev != 1:
            prv = -1
    s.e_onext[e] = nxt
    s.e_oprev[e] = prv


@ti.func
def _outline_corner_next(s: ti.template(), g: ti.i32, a: ti.i32, b: ti.i32, d, dd, best,
                         far: ti.i32):
    """The corner at b from the next side g back to e = a → b (``d``, length² ``dd``):
    (its tangent, a) if narrower than ``best`` and e is its shorter side, else (best, far)."""
    e_out = s.x[s.he_org[g ^ 1]] - s.x[b]
    dot = -(d[0] * e_out[0] + d[1] * e_out[1])
    if dot > 0.0:  # (the cross product only for corners below 90° or above 270°)
        cross = d[0] * e_out[1] - d[1] * e_out[0]
        if cross < best * dot and cross >= 0.0 and \
                dd < e_out[0] * e_out[0] + e_out[1] * e_out[1]:
            best = cross / dot
            far = a
    return best, far


@ti.func
def _outline_corner_prev(s: ti.template(), g: ti.i32, a: ti.i32, b: ti.i32, d, dd, best,
                         far: ti.i32):
    """The corner at a from e = a → b back to the previous side (g leaves a along it):
    (its tangent, b) if narrower than ``best`` and e is its shorter side, else (best, far)."""
    e_in = s.x[a] - s.x[s.he_org[g ^ 1]]
    dot = -(e_in[0] * d[0] + e_in[1] * d[1])
    if dot > 0.0:
        cross = e_in[0] * d[1] - e_in[1] * d[0]
        if cross < best * dot and cross >= 0.0 and \
                dd <= e_in[0] * e_in[0] + e_in[1] * e_in[1]:
            best = cross / dot
            far = b
    return best, far


@ti.func
def outline_far(s: ti.template(), e: ti.i32) -> ti.i32:
    """If junction e (on the boundary, not shorter than l_T1) is the shorter side of a pinched
    corner of the patch's outline — the outside's corner at either end of e, narrowest first —
    the end a collapse keeps (e's far end from that corner); else −1.  Only corners narrower
    than ``min_corner`` count, not ones just turned inside out.  The device copy of
    :func:`t1taichi.mesh.rules.pinched_outline` (its home and documentation), in its order;
    reads the sides next to e from :func:`outline_links`."""
    h = 2 * e
    if s.he_face[h] >= 0:
        h = 2 * e + 1  # the half-edge with the outside on its left
    far = -1
    best = s.par[P_TANCORNER]
    if s.he_face[h] < 0 and best > 0.0 and s.length[e] >= s.par[P_LT1]:
        a = s.he_org[h]
        b = s.he_org[h ^ 1]
        d = s.x[b] - s.x[a]
        dd = d[0] * d[0] + d[1] * d[1]
        g = s.e_onext[e]
        if g >= 0:
            best, far = _outline_corner_next(s, g, a, b, d, dd, best, far)
        else:  # b touches the outside more than once: every next side, in row order
            for j in ti.static(range(MAX_DEGREE)):
                g = s.v_out[b, j]
                if g >= 0 and s.he_face[ti.max(g, 0)] < 0:
                    best, far = _outline_corner_next(s, g, a, b, d, dd, best, far)
        g = s.e_oprev[e]
        if g >= 0:
            best, far = _outline_corner_prev(s, g, a, b, d, dd, best, far)
        else:
            for j in ti.static(range(MAX_DEGREE)):
                g = s.v_out[a, j]
                if g >= 0 and s.he_face[ti.max(g, 0) ^ 1] < 0:
                    best, far = _outline_corner_prev(s, g, a, b, d, dd, best, far)
    return far


@ti.func
def pressure_term(s: ti.template(), c: ti.i32):
    """κ_C (A_C − A0_C), or 0 for the outside (c = −1)."""
    p = 0.0
    if c >= 0:
        p = s.c_press[c]  # (cell_geometry)
    return p


@ti.func
def perimeter_tension(s: ti.template(), c: ti.i32):
    """Γ_C (P_C − P0_C), or 0 for the outside."""
    t = 0.0
    if c >= 0:
        t = s.c_ptens[c]  # (cell_geometry)
    return t


# --- junctions --------------------------------------------------------------------------------
@ti.func
def active_tension(s: ti.template(), c0: ti.i32, c1: ti.i32, m0_: ti.f64, m1_: ti.f64):
    """Active tension of a junction between cells c0, c1 with myosin m0_, m1_ (SPEC §2).

    Reference convention: ½[β_0 (m_0 − m0) + β_1 (m_1 − m0)], and 0 unless both sides have
    β > 0.  Paper convention (eq. S12): β_0 (m_0 − m0) + β_1 (m_1 − m0), outside β = 0.
    """
    b0 = 0.0
    b1 = 0.0
    if c0 >= 0:
        b0 = s.c_beta[c0]
    if c1 >= 0:
        b1 = s.c_beta[c1]
    t = 0.0
    if s.ipar[I_ACT_BOTH] == 0 or (b0 > 0.0 and b1 > 0.0):
        m0 = s.par[P_M0]
        t = s.par[P_ACT_HALF] * (b0 * (m0_ - m0) + b1 * (m1_ - m0))
    return t


@ti.func
def unbinding(s: ti.template(), T):
    """F(T) = α + exp(−k0 (T − T*))."""
    return s.par[P_ALPHA] + ti.exp(-s.par[P_K0] * (T - s.par[P_TSTAR]))


@ti.func
def junction_ends(s: ti.template(), e: ti.i32):
    """(origin of 2e, origin of 2e+1, left cell of 2e, left cell of 2e+1) of junction e."""
    h = 2 * e
    return s.he_org[h], s.he_org[h + 1], s.he_face[h], s.he_face[h + 1]


@ti.func
def inside(s: ti.template(), a: ti.i32, b: ti.i32, c0: ti.i32, c1: ti.i32) -> ti.i32:
    """Whether a junction with ends a, b and cells c0, c1 is away from the boundary (the
    case :mod:`t1taichi.engine.flicker` collapses on the device)."""
    return c0 >= 0 and c1 >= 0 and s.v_bnd[a] == 0 and s.v_bnd[b] == 0


@ti.func
def by_touched_cell(s: ti.template(), e: ti.i32, step: ti.i64) -> ti.i32:
    """Whether a cell of junction e was changed by a device topology change in this step
    (``c_touched``): its length or tension must be computed again (the serial engine's
    pass over every junction; the parallel engine visits marked blocks only,
    :mod:`t1taichi.engine.flicker`)."""
    c0 = s.he_face[2 * e]
    c1 = s.he_face[2 * e + 1]
    return (c0 >= 0 and s.c_touched[ti.max(c0, 0)] == step) or \
        (c1 >= 0 and s.c_touched[ti.max(c1, 0)] == step)


@ti.func
def short_junction_action(s: ti.template(), e: ti.i32) -> ti.i32:
    """What junction e does while shorter than l_T1: ``WAIT`` (0), ``COLLAPSE`` (1) or
    ``RESOLVE`` (2), the rule of :func:`t1taichi.mesh.rules.short_junction_action` (its
    home and documentation; tests check that the two agree)."""
    a, b, c0, c1 = junction_ends(s, e)
    action = 1
    if s.v_deg[a] == 4 or s.v_deg[b] == 4:
        action = 2
    elif (c0 >= 0 and s.c_ns[ti.max(c0, 0)] <= 3) or (c1 >= 0 and s.c_ns[ti.max(c1, 0)] <= 3):
        action = 0
    elif c0 >= 0 and c1 >= 0 and s.v_bnd[a] != 0 and s.v_bnd[b] != 0:
        action = 0
    return action


@ti.func
def junction_tension(s: ti.template(), e: ti.i32, step: ti.i64, active: ti.template(),
                     topology: ti.template(), device: ti.template(), check_dt: ti.template()):
    """Length and tension of junction e; flags a due collapse, or marks a four-fold end that
    must split first (SPEC §2, §3.1, :mod:`t1taichi.mesh.rules`).

    ``check_dt``: 1 (or True): note in ``par[P_DT_LOCAL]`` when dt exceeds the junction's
    local vertex stability limit ζ l/T (the mode in which its two ends move across it,
    docs/STABILITY.md), for junctions not shorter than l_T1 (shorter ones collapse or follow
    the T1 rules); 2: reduce that limit into ``par[P_LIM]`` for an adaptive step
    (:mod:`t1taichi.engine.adaptive`); 3: also the Euler myosin limit 2τ_m / (z (1 + F(T))) of
    both sides.

    T_e = Σ_sides Γ_s (P_s − P0_s) + k_e (l_e − l0_e) + active term.
    """
    h = 2 * e
    c0 = s.he_face[h]
    c1 = s.he_face[h + 1]
    l = (s.x[s.he_org[h + 1]] - s.x[s.he_org[h]]).norm()
    T = perimeter_tension(s, c0) + perimeter_tension(s, c1) + s.par[P_KE] * (l - s.l0[e])
    if ti.static(active):
        T += active_tension(s, c0, c1, s.myo[h], s.myo[h + 1])
    s.length[e] = l
    s.tension[e] = T
    if ti.static(check_dt == 1):
        if T > 0.0 and l >= s.par[P_LT1] and s.par[P_DT] * T > s.par[P_ZETA] * l:
            ti.atomic_min(s.par[P_DT_LOCAL], s.par[P_ZETA] * l / T)
            if s.ipar[I_LOCAL_HALT] != 0:
                flag_error(s, ERR_LOCAL_DT, step, e)
    if ti.static(check_dt >= 2):
        if T > 0.0 and l >= s.par[P_LT1]:
            ti.atomic_min(s.par[P_LIM], s.par[P_ZETA] * l / T)
        if ti.static(check_dt == 3):
            z = 1
            if c0 >= 0:
                z = s.c_ns[c0]
            if c1 >= 0:
                z = ti.max(z, s.c_ns[c1])
            ti.atomic_min(s.par[P_LIM], 2.0 * s.par[P_TAU_M] / (z * (1.0 + unbinding(s, T))))
    if ti.static(topology):  # a pinched corner's shorter side collapses too
        due = l < s.par[P_LT1]
        far = -1
        if not due and s.ctrl[PINCHED] != 0:
            far = pinch_far(s, e)
        if not due and far < 0 and (c0 < 0 or c1 < 0):
            far = outline_far(s, e)
        due = due or far >= 0
        s.e_keep[e] = far  # what the host's T1 pass keeps (engine.device)
        if due and s.e_park[e] < 0:
            action = short_junction_action(s, e)
            a = s.he_org[h]
            b = s.he_org[h + 1]
            if action == 1 and s.v_touched[a] != step and s.v_touched[b] != step:
                # collapsed on the device (engine.flicker) unless it is on the boundary or
                # its usual merge place would fold the mesh (the host finds another place)
                if ti.static(device) and inside(s, a, b, c0, c1) and \
                        merge.winds_once(s, e, far):
                    s.park_cand[e] = step
                    s.blk_cand[e >> MARK_SHIFT] = step  # (threads write the same value)
                    ti.atomic_or(s.ctrl[DEV], DEV_PARK)
                else:
                    ti.atomic_or(s.ctrl[HALT], HALT_COLLAPSE)
            elif action == 2:  # the four-fold end(s) must split (fourfold_test reads this)
                if s.v_deg[a] == 4:
                    s.v_short[a] = step
                if s.v_deg[b] == 4:
                    s.v_short[b] = step


@ti.func
def junction_force(s: ti.template(), h: ti.i32, xo):
    """Force of the junction of half-edge h on its origin vertex, at ``xo`` (SPEC §2):
    ½ (κ_L δA_L − κ_R δA_R) (e_z × l_e) + T_e l̂_e."""
    lv = s.x[s.he_org[h ^ 1]] - xo
    e = h >> 1
    dp = pressure_term(s, s.he_face[h]) - pressure_term(s, s.he_face[h ^ 1])
    return 0.5 * dp * ti.Vector([-lv[1], lv[0]]) + (s.tension[e] / s.length[e]) * lv


# --- vertices ---------------------------------------------------------------------------------
@ti.func
def vertex_force(s: ti.template(), v: ti.i32, pull: ti.template()):
    """Total force on vertex v: gather over its outgoing half-edges plus external pull."""
    f = ti.Vector([0.0, 0.0])
    xv = s.x[v]
    for j in ti.static(range(4)):
        h = s.v_out[v, j]
        if h >= 0:
            f += junction_force(s, h, xv)
    if ti.static(pull):
        f[0] += s.v_pull[v] * s.par[P_FPULL]
    return f


@ti.func
def force_and_guard(s: ti.template(), v: ti.i32, step: ti.i64, pull: ti.template(),
                    adaptive: ti.template()):
    """Store the force on v; flag NaN or a move longer than max_move·l_T1 (pre-commit).  A
    vertex of degree 0 (parked by a device collapse) has no force.

    ``adaptive``: dt is not chosen yet; reduce |F| into ``par[P_FMAX]`` instead of testing the
    move (:func:`jump_guard` does, after the choice)."""
    f = ti.Vector([0.0, 0.0])
    if s.v_deg[v] > 0:
        f = vertex_force(s, v, pull)
    s.force[v] = f
    if ti.static(adaptive):
        d = f.norm()
        if not d == d:
            flag_error(s, ERR_NAN, step, v)
        else:
            ti.atomic_max(s.par[P_FMAX], d)
    else:
        jump_guard(s, v, step)


@ti.func
def set_mobility(s: ti.template()):
    """dt/ζ into ``par[P_DTZ]`` from this step's dt: the factor of every move (and of the
    guards that test it), divided once rather than once per vertex and junction."""
    s.par[P_DTZ] = s.par[P_DT] / s.par[P_ZETA]


@ti.func
def jump_guard(s: ti.template(), v: ti.i32, step: ti.i64):
    """Flag NaN or a move of v longer than max_move·l_T1 at this step's dt (pre-commit)."""
    d = (s.par[P_DTZ] * s.force[v]).norm()
    if not d == d:
        flag_error(s, ERR_NAN, step, v)
    elif d > s.par[P_MAXMOVE] * s.par[P_LT1]:
        flag_error(s, ERR_JUMP, step, v)


@ti.func
def crossing_guard(s: ti.template(), e: ti.i32, step: ti.i64, topology: ti.template()):
    """Flag junction e if the move about to be made (x += dt F/ζ) would turn it by 90° or
    more: its ends would cross (pre-commit, after all forces are stored).

    The move guard alone cannot exclude this: two ends moving towards each other by up to
    ``max_move · l_T1`` each carry a junction shorter than ``2 max_move l_T1`` through zero
    length, and one shorter than l_T1 that may not collapse crosses at any move longer than
    half its length.  So a junction shorter than 2 l_T1 about to cross is handled by
    :mod:`t1taichi.mesh.rules` as if it were shorter than l_T1 (it reaches zero length within
    the step), whether or not an end already changed in this step: one that may collapse
    collapses (the step halts for the host, which sees it with length 0); one at a four-fold
    vertex has that vertex split first (the step is redone with the vertex marked; it may
    split in the step of its own collapse).  Only a side of a triangle, a junction with both
    ends on the boundary, a longer junction (a step far too large) or T1s off still stop the
    run.
    """
    a = s.he_org[2 * e]
    b = s.he_org[2 * e + 1]
    lv = s.x[b] - s.x[a]
    d = s.par[P_DTZ] * (s.force[b] - s.force[a])
    if lv.dot(lv + d) <= 0.0 and s.e_park[e] < 0:
        action = 0
        if ti.static(topology):
            if s.length[e] < 2.0 * s.par[P_LT1]:  # longer ones cross only when dt is too large
                action = short_junction_action(s, e)
        if action == 1:  # reported to the host as reaching zero length within the step
            s.length[e] = 0.0
            ti.atomic_or(s.ctrl[HALT], HALT_COLLAPSE)
        elif action == 2 and s.v_short[a] != step and s.v_short[b] != step:
            if s.v_deg[a] == 4:  # the redone step splits the four-fold end first
                s.v_short[a] = step
            if s.v_deg[b] == 4:
                s.v_short[b] = step
            ti.atomic_or(s.ctrl[HALT], HALT_REDO)
        else:
            flag_error(s, ERR_CROSS, step, e)


@ti.func
def move_vertex(s: ti.template(), v: ti.i32):
    """Forward Euler: x += dt F / ζ."""
    s.x[v] += s.par[P_DTZ] * s.force[v]


@ti.func
def predict_vertex(s: ti.template(), v: ti.i32):
    """Predictor–corrector, first half: keep x_n, move to x* = x_n + dt F(x_n)/ζ."""
    s.x_old[v] = s.x[v]
    s.x[v] += s.par[P_DTZ] * s.force[v]


@ti.func
def correct_vertex(s: ti.template(), v: ti.i32):
    """Predictor–corrector (Heun), second half: x = x_n + dt/2 (F(x_n) + F(x*))/ζ."""
    s.x[v] = s.x_old[v] + (0.5 * s.par[P_DT] / s.par[P_ZETA]) * (s.force[v] + s.force2[v])


# --- myosin and rest length -------------------------------------------------------------------
@ti.func
def myosin_rate(s: ti.template(), h: ti.i32, F):
    """τ_m dm/dt without noise: (M − m_act^C) − z_C m F(T), given F = F(T) (SPEC §2)."""
    c = s.he_face[h]
    return (s.par[P_MPOOL] - s.c_mact[c]) - s.c_ns[c] * s.myo[h] * F


#: Exponents below ``2**POW_BITS`` (the number of sides of nearly every cell: 3–7) take the
#: unrolled, branch-free part of :func:`int_power`; larger ones go on in its loop (one
#: round up to 15 sides).  Every unrolled bit costs each side of each junction a select and
#: two multiplications, whether set or not.
POW_BITS = 3


@ti.func
def int_power(q, n: ti.i32):
    """q**n for an integer n ≥ 0, by repeated squaring (a few multiplications, no exp/log):
    the low ``POW_BITS`` bits unrolled (a factor 1.0 where a bit is clear, which changes
    nothing), the rest by a loop; the same products in the same order either way."""
    r = 1.0
    b = q
    for i in ti.static(range(POW_BITS)):
        r *= ti.select(n & (1 << i) != 0, b, 1.0)
        b *= b
    k = n >> POW_BITS
    while k > 0:
        if k & 1:
            r *= b
        b *= b
        k >>= 1
    return r


@ti.func
def update_junction(s: ti.template(), e: ti.i32, step: ti.i64, feat: ti.template()):
    """Myosin of both sides (tension and pools from before the step) and rest length (lengths
    at the new positions) of junction e (``feat``: :class:`~t1taichi.engine.steppers.Features`).

    ``feat.exact`` selects the exponential integrator: myosin as an exact Ornstein–Uhlenbeck
    step with frozen tension and pool, l0 as an exact relaxation towards the new length.  With
    ``feat.heun`` this is the predictor, which also keeps what :func:`correct_junction` needs.
    An adaptive step draws its noise from the dyadic tree (:func:`t1taichi.engine.rng.tree_pair`).
    A junction parked by a device collapse keeps its values (what the four-fold vertex stores).
    """
    if s.e_park[e] < 0:
        _update_junction(s, e, step, feat.noise, feat.visco, feat.exact, feat.substeps,
                         feat.heun, feat.adaptive, feat.packed)


@ti.func
def _update_junction(s: ti.template(), e: ti.i32, step: ti.i64, noise: ti.template(),
                     visco: ti.template(), exact: ti.template(), substeps: ti.template(),
                     heun: ti.template(), adaptive: ti.template(), packed: ti.template()):
    dt = s.par[P_DT]
    tau_m = s.par[P_TAU_M]
    F = unbinding(s, s.tension[e])  # one exp per junction, shared by both sides
    # exact step: each side decays by exp(−(1 + z F) dt/τ_m) = exp(−dt/τ_m) q^z, with
    # q = exp(−F dt/τ_m) shared by both sides and z the side's cell's number of sides
    q = 1.0
    if ti.static(exact):
        q = exp_neg(F * dt * s.par[P_RTAU_M])
    n0 = 0.0
    n1 = 0.0
    if ti.static(noise and adaptive):
        n0, n1 = rng.tree_pair(s, e, step, s.ipar[I_LEVELS], s.ctrl[LEVEL], packed)
    elif ti.static(noise):
        n0, n1 = rng.noise_pair(s, e, step, substeps, packed)
    if ti.static(heun):
        s.unb0[e] = F
        s.l0_old[e] = s.l0[e]
    amp = ti.sqrt(s.par[P_NOISE] * dt) / tau_m
    for side in ti.static(range(2)):
        h = 2 * e + side
        c = s.he_face[h]
        if c >= 0:
            n = n0
            if ti.static(side == 1):
                n = n1
            m = s.myo[h]
            if ti.static(exact):
                # τ_m dm = (a − λ m) dt + √f dW, a = M − m_act + m (own term excluded from
                # the frozen pool), λ = 1 + z F(T): exact OU step.
                a = s.par[P_MPOOL] - s.c_mact[c] + m
                if ti.static(heun):
                    s.myo_old[h] = m
                    s.pool0[h] = a
                    s.xi[h] = n
                m = ou_step(s, m, a, s.c_ns[c], F, q, n, noise)
            else:
                m = m + (dt / tau_m) * myosin_rate(s, h, F)
                if ti.static(noise):
                    m += amp * n
            s.myo[h] = m
            myosin_guard(s, m, step, e)
    if ti.static(visco):
        l = (s.x[s.he_org[2 * e + 1]] - s.x[s.he_org[2 * e]]).norm()
        if ti.static(exact):
            s.l0[e] = l + (s.l0[e] - l) * s.par[P_DECAY_V]
        else:
            s.l0[e] += (dt / s.par[P_TAU_V]) * (l - s.l0[e])


@ti.func
def myosin_guard(s: ti.template(), m, step: ti.i64, e: ti.i32):
    """Flag junction e if a new myosin value m is beyond the myosin guard (or NaN)."""
    if not (ti.abs(m) < s.par[P_MYOLIM]):  # also catches NaN
        flag_error(s, ERR_MYOSIN, step, e)


@ti.func
def ou_step(s: ti.template(), m, a, z: ti.i32, F, q, n, noise: ti.template()):
    """Exact Ornstein–Uhlenbeck step of one side's myosin m over dt with the pool a and the
    unbinding F frozen, q = exp(−F dt/τ_m): τ_m dm = (a − λ m) dt + √f dW, λ = 1 + z F,
    with the standard normal n."""
    r = 1.0 / (1.0 + z * F)  # 1/λ, shared by m_∞ and the variance
    decay = s.par[P_DECAY_M] * int_power(q, z)
    m_inf = a * r
    m = m_inf + (m - m_inf) * decay
    if ti.static(noise):
        var = (0.5 * s.par[P_NOISE] * s.par[P_RTAU_M]) * (1.0 - decay * decay) * r
        m += ti.sqrt(var) * n
    return m


#: Below this argument :func:`exp_neg` sums its Taylor series instead of calling ``exp``.
EXP_SERIES_MAX = 1.0 / 64.0


@ti.func
def exp_neg(x):
    """exp(−x) for x ≥ 0.  Below ``EXP_SERIES_MAX`` (F dt/τ_m of every junction but a slack
    one) the Taylor series to x⁶, whose remainder x⁷/7! < 1e-16 is below f64 rounding:
    cheaper than the library's exp, which the rest calls."""
    r = 0.0
    if x < EXP_SERIES_MAX:
        r = 1.0 - x * (1.0 - x * (0.5 - x * (1.0 / 6.0 - x * (1.0 / 24.0 - x * (
            1.0 / 120.0 - x * (1.0 / 720.0))))))
    else:
        r = ti.exp(-x)
    return r


@ti.func
def correct_junction(s: ti.template(), e: ti.i32, step: ti.i64, feat: ti.template()):
    """Predictor–corrector, second half, for the myosin and rest length of junction e: the
    exact steps of :func:`update_junction` again from the step start, with each frozen
    coefficient replaced by the mean of its values at the step start and at the predicted
    state (the trapezoid rule: F(T), each side's pool a, the length l0 relaxes to), and the
    same noise variates.  Second order where the rates are smooth, and as stable as the
    exact step where the myosin relaxation is stiff."""
    if s.e_park[e] < 0:
        F = 0.5 * (s.unb0[e] + unbinding(s, s.tension[e]))
        q = exp_neg(F * s.par[P_DT] * s.par[P_RTAU_M])
        for side in ti.static(range(2)):
            h = 2 * e + side
            c = s.he_face[h]
            if c >= 0:
                a = 0.5 * (s.pool0[h] + s.par[P_MPOOL] - s.c_mact[c] + s.myo[h])
                m = ou_step(s, s.myo_old[h], a, s.c_ns[c], F, q, s.xi[h], feat.noise)
                s.myo[h] = m
                myosin_guard(s, m, step, e)
        if ti.static(feat.visco):
            a = s.he_org[2 * e]
            b = s.he_org[2 * e + 1]
            l = 0.5 * ((s.x[b] - s.x[a]).norm() + (s.x_old[b] - s.x_old[a]).norm())
            s.l0[e] = l + (s.l0_old[e] - l) * s.par[P_DECAY_V]


# --- four-fold vertices (SPEC §3.2) ----------------------------------------------------------
@ti.func
def split_decision(s: ti.template(), v: ti.i32, cell0: ti.i32, cell1: ti.i32, myo0, myo1,
                   l0_lost, forced: ti.i32, active: ti.template()):
    """Test both pairings of four-fold vertex v, made by collapsing the junction between
    ``cell0`` and ``cell1`` (myosin ``myo0``, ``myo1`` on their sides, rest length
    ``l0_lost``); returns (pairing or −1, direction, growth).

    For pairing k, arms (k, k+1) of the vertex (CCW) go to new vertex A and arms (k+2, k+3)
    to B; the new junction separates cells ``he_face[arm k+1]`` and ``he_face[arm k+3]``.
    F = F_A − F_B (junction forces of each side's arms), t = tension of the virtual new
    junction at zero length (perimeter terms of the cells it separates, Maxwell term with the
    l0 it would get, active term with the myosin it would get); growth g = |F| − 2t.  The split
    along F̂ is allowed only if F̂ points towards A's arms and away from B's.  When ``forced``
    (a junction shorter than l_T1 ends at the vertex: :mod:`t1taichi.mesh.rules` RESOLVE) and
    neither pairing grows, the pairing with the larger g splits anyway, along F̂ where allowed,
    otherwise along the bisector of the two groups of arms.
    """
    xv = s.x[v]
    best_g = 0.0
    best_k = -1
    best_dir = ti.Vector([0.0, 0.0])
    forced_g = -ti.math.inf
    forced_k = -1
    forced_dir = ti.Vector([0.0, 0.0])
    for k in ti.static(range(2)):
        fa = ti.Vector([0.0, 0.0])
        fb = ti.Vector([0.0, 0.0])
        ua = ti.Vector([0.0, 0.0])
        ub = ti.Vector([0.0, 0.0])
        for j in ti.static(range(4)):
            h = s.v_out[v, (k + j) % 4]
            fj = junction_force(s, h, xv)
            uj = (s.x[s.he_org[h ^ 1]] - xv) / s.length[h >> 1]
            if ti.static(j < 2):
                fa += fj
                ua += uj
            else:
                fb += fj
                ub += uj
        F = fa - fb
        cp = s.he_face[s.v_out[v, (k + 1) % 4]]
        cq = s.he_face[s.v_out[v, (k + 3) % 4]]
        backward = (cp == cell0 and cq == cell1) or (cp == cell1 and cq == cell0)
        l0_new = s.par[P_LSPLIT]
        m_p = s.par[P_M0]
        m_q = s.par[P_M0]
        if backward:
            l0_new = l0_lost
            if cp == cell0:
                m_p = myo0
                m_q = myo1
            else:
                m_p = myo1
                m_q = myo0
        if s.ipar[I_T1REF] != 0:  # the reference code's virtual junction
            l0_new = 0.0
            m_p = 0.0
            m_q = 0.0
            if backward:
                m_p = 0.5 * (myo0 + myo1)
                m_q = m_p
        t = perimeter_tension(s, cp) + perimeter_tension(s, cq) - s.par[P_KE] * l0_new
        if ti.static(active):
            t += active_tension(s, cp, cq, m_p, m_q)
        fn = F.norm()
        g = fn - 2.0 * t
        d = ti.Vector([0.0, 0.0])
        along_f = False
        if fn > 0.0:
            d = F / fn
            along_f = d.dot(ua) > 0.0 and d.dot(ub) < 0.0
        if g > best_g and along_f:
            best_g = g
            best_k = k
            best_dir = d
        if g > forced_g:
            w = ua - ub  # without a usable F̂: A's arms on one side, B's on the other
            if not along_f and w.norm() > 0.0:
                d = w / w.norm()
            if along_f or w.norm() > 0.0:
                forced_g = g
                forced_k = k
                forced_dir = d
    if best_k < 0 and forced != 0 and forced_k >= 0:
        best_k = forced_k
        best_dir = forced_dir
        best_g = forced_g
    return best_k, best_dir, best_g


@ti.func
def fourfold_test(s: ti.template(), i: ti.i32, step: ti.i64, active: ti.template()):
    """Test four-fold vertex record i (:func:`split_decision`) and store the decision; an
    unstable one halts the step for the host's split."""
    s.ff_pair[i] = -1
    s.ff_growth[i] = 0.0
    v = s.ff_v[i]
    # SPEC §3: a vertex changes once per step; the reference code splits in its collapse's
    # step, and so does a vertex that must split first (a short junction at it: RESOLVE)
    if s.ff_born[i] != step or s.ipar[I_T1REF] != 0 or s.v_short[v] == step:
        k, d, g = split_decision(s, v, s.ff_cells[i, 0], s.ff_cells[i, 1], s.ff_myo[i, 0],
                                 s.ff_myo[i, 1], s.ff_l0[i],
                                 ti.cast(s.v_short[v] == step, ti.i32), active)
        if k >= 0:
            s.ff_pair[i] = k
            s.ff_dir[i] = d
            s.ff_growth[i] = g
            ti.atomic_or(s.ctrl[HALT], HALT_SPLIT)
