"""The two step engines behind one interface (SPEC §7 order of one step).

One step, in the reference code's order:

1. cell geometry (areas, perimeters, myosin pools m_act) at the current positions — an
   inverted cell found here means the previous step's update was bad;
2. junction lengths and tensions; a due collapse halts before anything moves;
3. four-fold vertex tests; an unstable one halts before anything moves;
4. vertex forces and the guards on them (NaN, move longer than ``max_move · l_T1``, a
   junction whose ends would cross); an adaptive step (``feat.adaptive``) chooses its dt
   between the force loop and the guards that use it (:mod:`t1taichi.engine.adaptive`);
5. positions x += dt F / ζ;
6. myosin (tensions and pools of 1–2) and rest lengths (lengths at the new positions).

With ``integrator="heun"``, 5–6 are the predictor (x*, m*, l0*), followed by the corrector:
geometry, tensions and forces at the predicted state, then x = x_n + dt/2 (F(x_n) + F(x*))/ζ
and myosin and l0 by their exact steps with the step-start and predicted coefficients
averaged (:func:`t1taichi.engine.physics.correct_junction`): second order in every variable.

:func:`run_serial` starts a batch (clears the flags, backs up the state) and advances up to
n steps in one kernel whose loops are serialised (no host round trip, no kernel launch per
step: fastest for small tissues on a CPU).  :func:`step_parallel` is one step as one fused
kernel of parallel loops (large tissues, GPU); the host starts a batch with
:func:`begin_batch`, launches it repeatedly and reads the flags every few steps.  Both call
the same ``@ti.func``s in the same order and give bit-identical results on the CPU.

Serial loops also matter for a run with frequent T1s: every parallel loop wakes the CPU thread
pool, which costs ≈ 0.1–0.3 ms on a loaded machine, far more than the copy it parallelises.
"""


from dataclasses import dataclass

import taichi as ti

from t1taichi.engine import adaptive, flicker, physics, rng
from t1taichi.engine.state import (
    DEV,
    DEV_PARK,
    DEV_UNPARK,
    ERR_ELEM,
    ERR_KIND,
    ERR_STEP,
    HALT,
    I_COPIES,
    N_C,
    N_E,
    N_EV,
    N_FF,
    N_PARK,
    N_V,
    PINCHED,
    PREV_STEP,
    RING_N,
    RING_SLOTS,
    STEP,
    pack_dynamic_func,
)


@dataclass(frozen=True)
class Features:
    """Compile-time switches: a scene pays only for what it uses (``ti.static``)."""

    noise: bool = True
    active: bool = True
    visco: bool = True
    pull: bool = True
    topology: bool = True
    exact: bool = False
    heun: bool = False
    substeps: int = 1
    device_t1: bool = False  # collapses and backward splits on the device (engine.flicker)
    adaptive: bool = False   # each step chooses its dt (engine.adaptive)
    packed: bool = False     # an ensemble of copies (noise keys per copy, rng.pair_key)

    @property
    def step_keys(self) -> bool:
        """Whether each step starts by the step part of the noise keys (``rng.start_step``:
        fixed steps of one substep; the others key each draw whole)."""
        return self.noise and not self.adaptive and self.substeps == 1

    @property
    def dt_check(self) -> int:
        """What the main tension loop notes about dt (``physics.junction_tension``)."""
        if not self.adaptive:
            return 1
        return 2 if self.exact else 3


@ti.func
def clear_flags_func(s: ti.template()):
    """No halt, no error (the error element and step at their "none" maxima)."""
    s.ctrl[HALT] = 0
    s.ctrl[DEV] = 0
    s.ctrl[ERR_KIND] = 0
    s.ctrl[ERR_ELEM] = 2**31 - 1
    s.ctrl64[ERR_STEP] = ti.i64(2**62)


@ti.func
def start_batch_func(s: ti.template()):
    """Clear the flags; the step before the batch counts as made just before it (what an
    inverted cell found at the first step reports, as in any later step); dt/ζ of the
    batch's dt (an adaptive step sets it again with each dt it chooses)."""
    clear_flags_func(s)
    s.ctrl64[PREV_STEP] = s.ctrl64[STEP] - 1
    physics.set_mobility(s)


@ti.func
def backup_vertex(s: ti.template(), v: ti.i32):
    s.x_bak[v] = s.x[v]


@ti.func
def backup_junction(s: ti.template(), e: ti.i32):
    s.l0_bak[e] = s.l0[e]
    s.myo_bak[2 * e] = s.myo[2 * e]
    s.myo_bak[2 * e + 1] = s.myo[2 * e + 1]


@ti.func
def _touched_again_serial(s: ti.template(), feat: ti.template(), step: ti.i64, gstep: ti.i64):
    """Geometry, then lengths and tensions, again where this step's device collapses or
    backward splits changed them: the serial engine's passes over the (small) mesh."""
    for c in range(s.ctrl[N_C]):
        if s.c_touched[c] == step:
            physics.cell_geometry(s, c, gstep)
    for e in range(s.ctrl[N_E]):
        if physics.by_touched_cell(s, e, step):
            physics.junction_tension(s, e, step, active=feat.active, topology=False,
                                     device=False, check_dt=False)


@ti.kernel
def run_serial(s: ti.template(), feat: ti.template(), nsteps: ti.i32, ring_every: ti.i32):
    """Start a batch and advance up to ``nsteps`` ticks serially; stop early on a flag.

    ``ring_every`` > 0 (fixed steps only): after each step whose number is a multiple of it,
    the frame is written into the frame ring (:func:`ring_frame`); where it cannot be (the ring
    is full, or a device collapse changed the topology since the batch began) the batch ends
    after that step instead, so that the host takes the frame itself.

    Starting a batch clears the flags, backs up x, l0 and myosin (what :func:`restore` puts
    back) and, with T1s on, finds the outline's sides next to each boundary junction, as
    :func:`begin_batch` does for the parallel engine; ``ctrl64[STEP]`` is
    advanced by the number of ticks completed (one per step unless ``feat.adaptive``).  (No
    return value: a kernel that returns one costs ≈ 15 µs more per launch than reading
    ``ctrl`` afterwards.)
    """
    start_batch_func(s)
    s.ctrl[RING_N] = 0
    ti.loop_config(serialize=True)
    for v in range(s.ctrl[N_V]):
        backup_vertex(s, v)
    ti.loop_config(serialize=True)
    for e in range(s.ctrl[N_E]):
        backup_junction(s, e)
        if ti.static(feat.topology):
            physics.outline_links(s, e)
    done = ti.i64(0)
    step0 = s.ctrl64[STEP]
    goal = step0 + nsteps
    ti.loop_config(serialize=True)
    for _ in range(nsteps):
        step = step0 + done
        if ti.static(feat.adaptive):
            if step >= goal:
                break
            adaptive.start_step(s)
        gstep = s.ctrl64[PREV_STEP] + 1  # an inverted cell reports the last step made
        s.ctrl[PINCHED] = 0
        for c in range(s.ctrl[N_C]):
            physics.cell_geometry(s, c, gstep)
        if s.ctrl[HALT] != 0:
            break
        for e in range(s.ctrl[N_E]):
            physics.junction_tension(s, e, step, active=feat.active, topology=feat.topology,
                                     device=feat.device_t1,
                                     check_dt=feat.dt_check)
        # device collapses: passes over the (small) mesh, not flicker's block loops, which
        # compiled into this kernel made the hexagonal scene's step 2.3 % more instructions
        # without running (python -m benchmarks.instructions)
        if ti.static(feat.device_t1):
            if s.ctrl[DEV] & DEV_PARK != 0 and s.ctrl[HALT] == 0:
                for e in range(s.ctrl[N_E]):
                    if s.park_cand[e] == step:
                        flicker.park(s, e, step)
                s.ctrl[DEV] = 0
                _touched_again_serial(s, feat, step, gstep)
        if ti.static(feat.topology):
            for i in range(s.ctrl[N_FF]):
                physics.fourfold_test(s, i, step, feat.active)
        if ti.static(feat.device_t1):
            if s.ctrl[N_PARK] > 0:
                for e in range(s.ctrl[N_E]):
                    flicker.parked_test(s, e, step, feat.active)
        if s.ctrl[HALT] != 0:
            break
        if ti.static(feat.device_t1):
            if s.ctrl[DEV] & DEV_UNPARK != 0:
                for e in range(s.ctrl[N_E]):
                    flicker.unpark(s, e, step)
                s.ctrl[DEV] = 0
                _touched_again_serial(s, feat, step, gstep)
            if s.ctrl[HALT] != 0:
                break
        for v in range(s.ctrl[N_V]):
            physics.force_and_guard(s, v, step, feat.pull, feat.adaptive)
        inc = ti.i64(1)
        if ti.static(feat.adaptive):
            if ti.static(feat.topology):
                for e in range(s.ctrl[N_E]):
                    adaptive.aim_at_collapse(s, e)
            inc = adaptive.choose_step(s, step, goal)
            if adaptive.move_too_long(s):
                for v in range(s.ctrl[N_V]):
                    physics.jump_guard(s, v, step)
        for e in range(s.ctrl[N_E]):
            physics.crossing_guard(s, e, step, feat.topology)
        if s.ctrl[HALT] != 0:
            break
        if ti.static(feat.heun):
            for v in range(s.ctrl[N_V]):
                physics.predict_vertex(s, v)
        else:
            for v in range(s.ctrl[N_V]):
                physics.move_vertex(s, v)
        if ti.static(feat.step_keys):
            rng.start_step(s, step, s.ipar[I_COPIES])
        for e in range(s.ctrl[N_E]):
            physics.update_junction(s, e, step, feat)
        if ti.static(feat.heun):
            for c in range(s.ctrl[N_C]):
                physics.cell_geometry(s, c, step + 1)
            for e in range(s.ctrl[N_E]):
                physics.junction_tension(s, e, step, active=feat.active, topology=False,
                                         device=False, check_dt=False)
            for v in range(s.ctrl[N_V]):
                s.force2[v] = physics.vertex_force(s, v, feat.pull)
            for v in range(s.ctrl[N_V]):
                physics.correct_vertex(s, v)
            for e in range(s.ctrl[N_E]):
                physics.correct_junction(s, e, step, feat)
        done += inc
        s.ctrl64[PREV_STEP] = step
        if s.ctrl[HALT] != 0:  # a post-commit guard (myosin) fired during this step
            break
        if ring_every > 0:
            if (step0 + done) % ring_every == 0:
                if ring_frame(s, feat, step0 + done) == 0:
                    break
    s.ctrl64[STEP] = step0 + done


@ti.func
def ring_frame(s: ti.template(), feat: ti.template(), step: ti.i64) -> ti.i32:
    """Write the frame of ``step`` (x, l0, myosin and the tensions at this state, the
    layout of :meth:`~t1taichi.engine.state.DeviceState.read_ring`) into the next slot of the
    frame ring; 0 when it cannot: the ring is full, or the device holds topology changes the
    host has not seen (parked junctions or events), which the host must settle first.

    The geometry and tensions are evaluated as :func:`refresh_func` does (flags put back); the
    next step evaluates them again, so the run is the same bit for bit.
    """
    n = s.ctrl[RING_N]
    nv = s.ctrl[N_V]
    ne = s.ctrl[N_E]
    stride = 2 * nv + 4 * ne
    ok = 0
    if n < RING_SLOTS and (n + 1) * stride <= s.ring.shape[0] and s.ctrl[N_EV] == 0 \
            and s.ctrl[N_PARK] == 0:
        ok = 1
        flags, err_step = saved_flags(s)
        for c in range(s.ctrl[N_C]):
            physics.cell_geometry(s, c, step)
        base = n * stride
        for e in range(ne):
            physics.junction_tension(s, e, step, active=feat.active, topology=False,
                                     device=False, check_dt=False)
            s.ring[base + 2 * nv + e] = s.l0[e]
            s.ring[base + 2 * nv + ne + 2 * e] = s.myo[2 * e]
            s.ring[base + 2 * nv + ne + 2 * e + 1] = s.myo[2 * e + 1]
            s.ring[base + 2 * nv + 3 * ne + e] = s.tension[e]
        for v in range(nv):
            for j in ti.static(range(2)):
                s.ring[base + 2 * v + j] = s.x[v][j]
        s.ring_step[n] = step
        s.ctrl[RING_N] = n + 1
        restore_flags(s, flags, err_step)
    return ok


@ti.func
def saved_flags(s: ti.template()):
    """The halt, error and pinched-corner flags and the error step, which a reader's
    evaluation of the state puts back afterwards (:func:`restore_flags`)."""
    return ti.Vector([s.ctrl[HALT], s.ctrl[DEV], s.ctrl[ERR_KIND], s.ctrl[ERR_ELEM],
                      s.ctrl[PINCHED]]), s.ctrl64[ERR_STEP]


@ti.func
def restore_flags(s: ti.template(), flags, err_step):
    s.ctrl[HALT] = flags[0]
    s.ctrl[DEV] = flags[1]
    s.ctrl[ERR_KIND] = flags[2]
    s.ctrl[ERR_ELEM] = flags[3]
    s.ctrl[PINCHED] = flags[4]
    s.ctrl64[ERR_STEP] = err_step


@ti.func
def _upto(n: ti.i32, gate: ti.i32) -> ti.i32:
    """n while the step goes on (``gate`` 0), else 0: a halted step's loops visit nothing."""
    return ti.select(gate == 0, n, 0)


@ti.func
def _touched_again(s: ti.template(), feat: ti.template(), step: ti.i64, gstep: ti.i64,
                   gate: ti.i32):
    """Geometry, then lengths and tensions, again where this step's device collapses or
    backward splits changed them (three parallel loops over marked blocks; none when
    ``gate`` is closed)."""
    for b in range(_upto(flicker.n_blocks(s.ctrl[N_C]), gate)):
        flicker.touched_geometry_block(s, b, step, gstep)
    for b in range(_upto(flicker.n_blocks(s.ctrl[N_C]), gate)):
        flicker.touched_tension_block(s, b, step, feat.active)
    for b in range(_upto(flicker.n_blocks(s.ctrl[N_E]), gate)):
        flicker.parked_tension_block(s, b, step, feat.active)


@ti.kernel
def step_parallel(s: ti.template(), feat: ti.template(), goal: ti.i64):
    """One step as fused parallel loops (none once the step counter reached ``goal``, which
    only an adaptive step reads: its length must not pass it).

    Only a kernel's outermost loops run in parallel, so the halt test is each loop's length:
    it reads a snapshot of the flags taken between the loops (``gate``), never flags that
    threads of the same loop may be raising, so which elements run — and so the result —
    does not depend on thread timing, and a halted step (or one of the steps launched after a
    halt, before the host looks) visits nothing.  Gates follow the serial engine's breaks
    exactly.  The device's collapses and backward splits visit the marked blocks only
    (:mod:`t1taichi.engine.flicker`).
    """
    step = s.ctrl64[STEP]
    over = 0
    if ti.static(feat.adaptive):
        if step >= goal:
            over = 1
        else:
            adaptive.start_step(s)
    gstep = s.ctrl64[PREV_STEP] + 1  # an inverted cell reports the last step made
    gate = s.ctrl[HALT] | over
    s.ctrl[PINCHED] = 0
    for c in range(_upto(s.ctrl[N_C], gate)):
        physics.cell_geometry(s, c, gstep)
    gate = s.ctrl[HALT] | over
    for e in range(_upto(s.ctrl[N_E], gate)):
        physics.junction_tension(s, e, step, active=feat.active, topology=feat.topology,
                                 device=feat.device_t1, check_dt=feat.dt_check)
    if ti.static(feat.device_t1):  # device collapses, in junction order (engine.flicker)
        park_gate = 1  # closed, unless a candidate waits and the step goes on
        if s.ctrl[DEV] & DEV_PARK != 0 and (s.ctrl[HALT] | over) == 0:
            park_gate = 0
        ti.loop_config(serialize=True)
        for b in range(_upto(flicker.n_blocks(s.ctrl[N_E]), park_gate)):
            flicker.park_block(s, b, step)
        s.ctrl[DEV] = 0
        _touched_again(s, feat, step, gstep, park_gate)
    if ti.static(feat.topology):
        for i in range(_upto(s.ctrl[N_FF], gate)):
            physics.fourfold_test(s, i, step, feat.active)
    if ti.static(feat.device_t1):
        test_gate = gate  # closed when nothing is parked
        if s.ctrl[N_PARK] == 0:
            test_gate = 1
        for b in range(_upto(flicker.n_blocks(s.ctrl[N_E]), test_gate)):
            flicker.parked_test_block(s, b, step, feat.active)
    gate = s.ctrl[HALT] | over
    if ti.static(feat.device_t1):  # device backward splits, in junction order
        unpark_gate = 1  # closed, unless a backward split is due and the step goes on
        if gate == 0 and s.ctrl[DEV] & DEV_UNPARK != 0:
            unpark_gate = 0
        ti.loop_config(serialize=True)
        for b in range(_upto(flicker.n_blocks(s.ctrl[N_E]), unpark_gate)):
            flicker.unpark_block(s, b, step)
        s.ctrl[DEV] = 0
        _touched_again(s, feat, step, gstep, unpark_gate)
        gate = s.ctrl[HALT] | over
    for v in range(_upto(s.ctrl[N_V], gate)):
        physics.force_and_guard(s, v, step, feat.pull, feat.adaptive)
    inc = ti.i64(1)
    if ti.static(feat.adaptive):
        if ti.static(feat.topology):
            for e in range(_upto(s.ctrl[N_E], gate)):  # reads the forces of the loop above
                adaptive.aim_at_collapse(s, e)
        jump = 0
        if gate == 0:
            inc = adaptive.choose_step(s, step, goal)
            jump = adaptive.move_too_long(s)
        for v in range(ti.select(jump != 0, s.ctrl[N_V], 0)):
            physics.jump_guard(s, v, step)
    for e in range(_upto(s.ctrl[N_E], gate)):  # reads the forces of the loop above
        physics.crossing_guard(s, e, step, feat.topology)
    gate = s.ctrl[HALT] | over
    if ti.static(feat.heun):
        for v in range(_upto(s.ctrl[N_V], gate)):
            physics.predict_vertex(s, v)
    else:
        for v in range(_upto(s.ctrl[N_V], gate)):
            physics.move_vertex(s, v)
    if ti.static(feat.step_keys):
        rng.start_step(s, step, s.ipar[I_COPIES])
    for e in range(_upto(s.ctrl[N_E], gate)):
        physics.update_junction(s, e, step, feat)
    if ti.static(feat.heun):
        for c in range(_upto(s.ctrl[N_C], gate)):
            physics.cell_geometry(s, c, step + 1)
        for e in range(_upto(s.ctrl[N_E], gate)):
            physics.junction_tension(s, e, step, active=feat.active, topology=False,
                                     device=False, check_dt=False)
        for v in range(_upto(s.ctrl[N_V], gate)):
            s.force2[v] = physics.vertex_force(s, v, feat.pull)
        for v in range(_upto(s.ctrl[N_V], gate)):
            physics.correct_vertex(s, v)
        for e in range(_upto(s.ctrl[N_E], gate)):
            physics.correct_junction(s, e, step, feat)
    if gate == 0:  # the step was committed (a post-commit guard may have fired during it)
        s.ctrl64[STEP] = step + inc
        s.ctrl64[PREV_STEP] = step


@ti.kernel
def refresh(s: ti.template(), feat: ti.template()):
    """Geometry, tensions and forces at the current state, without moving anything or
    changing the halt and error flags."""
    refresh_func(s, feat)


@ti.kernel
def refresh_and_pack(s: ti.template(), feat: ti.template(), out: ti.types.ndarray(),
                     nv: ti.i32, ne: ti.i32, nk: ti.i32):
    """:func:`refresh`, then the dynamic state into ``out`` (``DeviceState.read_dynamic``'s
    layout): what a snapshot needs from the device, in one launch."""
    refresh_func(s, feat)
    pack_dynamic_func(s, out, nv, ne, nk)


@ti.func
def refresh_func(s: ti.template(), feat: ti.template()):
    """A reader's evaluation: the flags its guards and tests set are put back after it."""
    step = s.ctrl64[STEP]
    flags, err_step = saved_flags(s)
    ti.loop_config(serialize=s.serial_copies)
    for c in range(s.ctrl[N_C]):
        physics.cell_geometry(s, c, step + 1)
    ti.loop_config(serialize=s.serial_copies)
    for e in range(s.ctrl[N_E]):
        physics.junction_tension(s, e, step, active=feat.active, topology=False,
                                 device=False, check_dt=False)
    ti.loop_config(serialize=s.serial_copies)
    for v in range(s.ctrl[N_V]):
        s.force[v] = physics.vertex_force(s, v, feat.pull)
    restore_flags(s, flags, err_step)


@ti.kernel
def clear_flags(s: ti.template()):
    """Clear the halt and error flags (one launch rather than four field writes)."""
    clear_flags_func(s)


@ti.kernel
def begin_batch(s: ti.template()):
    """Clear the flags, copy the dynamic state (x, l0, myosin) to the backup fields and find
    the outline's sides next to each boundary junction (``physics.outline_links``)."""
    start_batch_func(s)
    for v in range(s.ctrl[N_V]):
        backup_vertex(s, v)
    for e in range(s.ctrl[N_E]):
        backup_junction(s, e)
        physics.outline_links(s, e)


@ti.kernel
def restore(s: ti.template()):
    """Copy the backup fields back to the dynamic state."""
    for v in range(s.ctrl[N_V]):
        s.x[v] = s.x_bak[v]
    for e in range(s.ctrl[N_E]):
        s.l0[e] = s.l0_bak[e]
        s.myo[2 * e] = s.myo_bak[2 * e]
        s.myo[2 * e + 1] = s.myo_bak[2 * e + 1]
