"""The VSVD strut: the series chain's equivalent spring and damper, the MR damper laws, the
yield model, and the per-step update each strut model needs from the step loop.

Physics (Xu & Ahmadian 2013 §3, Eqs. 1-6; docs/paper.md §1): one corner is a spring k1 in series with a parallel
pair (spring k2 ∥ MR damper c). Its frequency response is one spring k' and damper c' (Eq. 4-5),
so the damper's c sets the corner's stiffness. The MR damper's c follows its current (Eq. 15).

Everything here is a pure array-in/array-out function except `StrutState`, which holds what a
car carries from step to step (effective currents, yield regimes) and does the MuJoCo writes.
The compiled kernels (`current_step`, `yield_update`, `equivalent_update`, `strut_update`) are
`numba.njit(cache=True)`: inside a compiled step loop they cost well under a microsecond for
four corners; called from Python, `StrutState.step` costs about 3-4 µs (numba's dispatch).

MR damper coefficients (all defaults of `MRDamperParams`; the paper gives none of them):

* Eq. 15, c(I) = a0 + a1·I + a2·I². a0 = 2546 N·s/m is the paper's nominal (zero-current) c.
  a1, a2 are fixed by two conditions: c(2 A) = 1e5 N·s/m (the paper's Fig. 22) and dc/dI = 0 at
  2 A, i.e. the parabola's vertex at the top of the current range. MR dampers rise near-linearly
  at low current and saturate as the magnetic circuit does (the yield stress of the fluid is a
  saturating function of the field, e.g. LORD's "50-100 kPa for 150-250 kA/m"); putting the vertex
  at I_max is the strongest saturation a quadratic can give while staying monotone on [0, 2] A.
  So a1 = 97454 N·s/(m·A), a2 = -24363.5 N·s/(m·A²); c(1 A) = 75 637 N·s/m (75 % of the change).
* Lag: first order with τ = 1/η, η = 190 s⁻¹ (Spencer, Dyke, Sain & Carlson 1997,
  "Phenomenological model for magnetorheological dampers", J. Eng. Mech. 123(3):230-238, whose
  filter u̇ = -η(u - v) models the current driver and the fluid reaching rheological equilibrium);
  τ = 5.26 ms, at the fast end of manufacturers' quoted response times (of order 10-25 ms to
  90 % force for LORD's RD-1005 dampers). Spencer's parameters are linear in the filtered u,
  so the lag acts on the damper's *field level* s(I) = (c(I) - a0)/(c(I_max) - a0) in [0, 1],
  not on the current itself: the damping (and the yield force) then reach 63 % of a step's
  change after one τ, as a measured force response does. The effective current reported is the
  steady current of that level. The step is the exact exponential
  s_new = s_cmd + (s - s_cmd)·exp(-dt/τ): stable for any dt.
* Yield force: f_y(I) = f_y0 + (f_y_max - f_y0)·s(I), the same saturating shape as c(I) (both
  grow with the fluid's field-induced yield stress), f_y0 = 100 N (off-state yield and seal
  friction: the fluid's yield stress at zero field is below 0.1 kPa against about 100 kPa at
  1 T, Gavin, Hoagg & Dobossy 2001, "Optimal design of MR dampers"), f_y_max = 2000 N at 2 A,
  the order of a passenger-car MR damper's low-speed force at full field and of a front corner's
  steady load change in the paper's turn (an assumption, not in the paper: see docs/paper.md §1).

Yield model: a regularised Bingham plastic (Stanway, Sproston & Stevens 1987, "Non-linear
modelling of an electro-rheological vibration damper", J. Electrostatics 20:167-184), written as
the bi-viscous law of Wereley, Pang & Kamath 1998 (J. Intell. Mater. Syst. Struct. 9(8):642-649):
    |v| <= v_y:  F = c_pre·v                 (pre-yield: the fluid does not flow)
    |v| >  v_y:  F = f_y·sign(v) + c(I)·v      (post-yield), v_y = f_y / (c_pre - c)
so F(v) is continuous. c_pre = 1e9 N·s/m goes into MuJoCo's `dof_damping`, which the Euler
integrator treats implicitly: unconditionally stable on the 0.5 kg node at any dt. The ±f_y part
is a constant force per step (`qfrc_applied`). A post-yield regime may only return to pre-yield
(never flip straight to the other sign): an explicit Coulomb force on a light node would
otherwise overshoot through zero velocity every step and chatter. Measured (tests/test_strut.py,
tests/test_rig.py): at dt = 1 ms, c from 1e3 to 1e5 N·s/m, imposed sinusoids through yield give
the force of a 20 µs run within 0.5 % RMS, with exactly two stick-slip transitions per half cycle.
Residual creep below yield: under a steady load change the held pair relaxes with
τ = c_pre/k2 = 22 000 s (force controlled) or c_pre/(k1 + k2) = 2 450 s (displacement
controlled); the corner's apparent stiffness falls from k1 by k1·t/c_pre = 0.036 % per second of
sustained load (0.2 % over a 6 s manoeuvre). c_pre = 1e8 is as stable but creeps ten times faster.

Strut models (`StrutModel.name`), what the step loop writes each step (ids from `model.CarIndex`):
* "chain": model.dof_damping[k2_dof] = c(I_eff).
* "chain-yield": model.dof_damping[k2_dof] = c_pre or c(I_eff) (by regime), and
  data.qfrc_applied[k2_dof] = the ±f_y force.
* "equivalent": the paper's reading, one spring k'(c, ω0) and damper c'(c, ω0) per corner on the
  same chain: model.jnt_stiffness[k2_jnt] = k', model.qpos_spring[k2_qpos] = the spring
  reference, model.dof_damping[k2_dof] = c'; k1 is made rigid once, at setup, by
  model.dof_damping[k1_dof] = c_lock (implicit, so stable; a stiff k1 spring would not be at
  1 ms); k1 keeps its preload so the static load never creeps through the lock.
  The spring reference: Eq. 4-5 describe a linear spring k' and damper c' about a FIXED static
  equilibrium (a frequency response says nothing about what happens when k' jumps). The static
  reference is ref_s = F0/k', F0 the corner's static spring force (taken at setup), so k'
  carries the static load at design ride height for any c. At a switch k_old -> k_new the
  reference is first moved so the spring force is continuous (`equivalent_update`: a step of
  force would kick the body by Δk'·deflection, ~6 kN for a 2 cm deflection between 0 and 2 A),
  and the offset from ref_s then relaxes with the pair's own time constant τ = c(I)/k2
  (`equivalent_relax`), the time the real chain's damper needs to bleed off a deflection stored
  in k2. Between switches the element converges to exactly Eq. 4-5 about the fixed equilibrium,
  and a car whose load is gone returns to its static attitude (tests/test_strut.py and
  tests/test_edge_physics.py). Without the relaxation every switch's deflection was stored for
  good (a car straight again after a turn kept -1.07 deg of roll).
The reads are data.qvel[k2_dof] (v_rel) and data.qpos[k2_qpos] (q_rel): the node relative to the
body along the body's +z. Forces on the k2 dof act on the node along +z and on the body along -z;
the strut phase sets the k2 dofs of qfrc_applied (before mj_step1) rather than adding to them;
the tires, after mj_step1, add their generalized forces to every dof of the wheels' chains, k2
included (`wheel.add_force_at`), and zero the others of those dofs themselves.

Order in the step: run the update BEFORE mj_step1 (it reads only qpos and qvel, the state).
mj_step1 computes qfrc_passive (the springs and the explicit part of the damping, -d·v) from
jnt_stiffness, qpos_spring and dof_damping; mj_step2's Euler step then makes the damping implicit
with whatever dof_damping holds by then. Writing dof_damping between the two mixes the old
explicit and the new implicit damping: at a c_pre -> c switch that multiplies the node's velocity
by about -h·c_pre/(m + h·c) ~ -1e4, and the yield model diverges within 40 ms (measured,
tests/test_rig.py::test_strut_update_must_precede_mj_step1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numba
import numpy as np

from .errors import VsvdInputError, check_range, did_you_mean
from .params import StrutParams, VehicleParams

StrutModelName = Literal["chain", "chain-yield", "equivalent"]
STRUT_MODELS: tuple[str, ...] = ("chain", "chain-yield", "equivalent")
KIND_CHAIN, KIND_CHAIN_YIELD, KIND_EQUIVALENT = 0, 1, 2
"""Integer codes of the strut models, as the compiled kernel takes them (order of STRUT_MODELS)."""

# Eq. 15 defaults (see the module docstring for the derivation).
A0 = StrutParams.c_nominal  # 2546 N s/m: the paper's nominal c, typed once in params
I_MAX = 2.0
C_MAX = 1.0e5
A2 = -(C_MAX - A0) / I_MAX**2
A1 = -2.0 * A2 * I_MAX
I_MAX_LIMIT = 10.0
"""Largest allowed i_max, A: an automotive MR damper's coil takes 0-2 A (the paper's range; LORD's
dampers 1-2 A), five times that would burn it; and a current up there would overflow i_max² (found by
the property tests at 1.3e154 A)."""
TAU = 1.0 / 190.0
F_Y0 = 100.0
F_Y_MAX = 2000.0
C_PRE = 1.0e9

# Layout of the packed parameter vector the kernel takes (`StrutModel.kernel_params`).
P_A0, P_A1, P_A2, P_IMAX, P_TAU, P_FY0, P_FYMAX, P_CPRE, P_K1, P_K2, P_OMEGA0, P_CLOCK = range(12)
N_PARAMS = 12
"""Length of the model's constants; `StrutState` appends one entry per strut after them:
p[N_PARAMS + j] = F0_j, the static force of strut j's k2 spring, N (the 'equivalent' model's
fixed equilibrium, `equivalent_relax`)."""


# --------------------------------------------------------------------------------------------
# Eq. 4-5: the chain's equivalent spring and damper
# --------------------------------------------------------------------------------------------

def _check_array(x, key: str, *, lo: float, lo_open: bool, source: str | None) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    bad = np.isnan(a) | ((a <= lo) if lo_open else (a < lo))
    if np.any(bad):
        v = a[bad].flat[0] if a.ndim else float(a)
        check_range(v, lo, None, lo_open=lo_open, key=key, source=source)
    return a


def equivalent(k1, k2, c, omega):
    """Equivalent stiffness and damping of the series chain (paper Eq. 4-5), element-wise.

    k1 (N/m) in series with k2 (N/m) ∥ c (N·s/m), driven at ω (rad/s):
        D = (k1 + k2)² + c²ω²,  k' = k1 - k1²(k1 + k2)/D,  c' = k1²·c/D.
    Broadcasts over numpy arrays; returns (k_eq, c_eq) in N/m and N·s/m. Limits: c = 0 gives
    k' = k1k2/(k1 + k2), c' = 0; c = inf (with ω > 0) gives k' = k1, c' = 0; ω = 0 is the static
    limit for any c (ω -> 0 taken first: k' = k1k2/(k1 + k2), c' = k1²c/(k1 + k2)²).
    Raises VsvdInputError for k1 <= 0, k2 < 0, c < 0, ω < 0 or NaN.
    """
    src = "strut.equivalent"
    k1 = _check_array(k1, "k1", lo=0.0, lo_open=True, source=src)
    k2 = _check_array(k2, "k2", lo=0.0, lo_open=False, source=src)
    c = _check_array(c, "c", lo=0.0, lo_open=False, source=src)
    omega = _check_array(omega, "omega", lo=0.0, lo_open=False, source=src)
    k = k1 + k2
    with np.errstate(invalid="ignore", over="ignore"):
        cw = np.where(omega == 0.0, 0.0, c * omega)  # 0·inf is the static limit, not NaN
        d = k * k + cw * cw
        k_eq = k1 - k1 * k1 * k / d
        c_eq = np.where(np.isinf(c) & (omega > 0.0), 0.0, k1 * k1 * c / d)
    if k_eq.ndim == 0:
        return float(k_eq), float(c_eq)
    return k_eq, c_eq


def dynamic_stiffness(k1, k2, c, omega, node_mass=0.0):
    """Complex dynamic stiffness F/x of the chain with a node mass m, at the fixed end, N/m.

    H = k1(k2 + iωc)/(k1 + k2 + iωc - mω²); m = 0 gives Eq. 4-5 (k' = Re H, c' = Im H/ω).
    Used to separate the node mass's share of the rig's deviation from Eq. 4-5.
    """
    k1, k2, c, omega, m = (np.asarray(a, dtype=float) for a in (k1, k2, c, omega, node_mass))
    return k1 * (k2 + 1j * omega * c) / (k1 + k2 + 1j * omega * c - m * omega * omega)


@numba.njit(cache=True)
def _equivalent_nb(k1, k2, c, omega):
    k = k1 + k2
    cw = c * omega
    d = k * k + cw * cw
    return k1 - k1 * k1 * k / d, k1 * k1 * c / d


def design_frequency(corner_mass: float, k1: float, k2: float, c: float) -> float:
    """Heave natural frequency of a mass on one VSVD corner at damping c, rad/s.

    Solves ω = sqrt(k'(c, ω)/m) by fixed-point iteration (k' rises with ω, but at the nominal
    c only by about 1 % between 0 and 2 Hz, so it converges in a few steps).
    """
    check_range(corner_mass, 0.0, None, lo_open=True, key="corner_mass", source="strut.design_frequency")
    w = math.sqrt(k1 * k2 / (k1 + k2) / corner_mass)
    for _ in range(100):
        w_new = math.sqrt(equivalent(k1, k2, c, w)[0] / corner_mass)
        if abs(w_new - w) <= 1e-13 * w:
            return w_new
        w = w_new
    return w


def body_heave_frequency(vehicle: VehicleParams | None = None, strut: StrutParams | None = None) -> float:
    """Design frequency ω0 of the 'equivalent' model: the body's heave frequency, rad/s.

    The sprung body less the four nodes, on four corners of k'(c_nominal, ω0) (the mean corner
    mass, m_body/4; the tire's series compliance is left out, as the paper's single-corner
    analysis does). Default car: 13.27 rad/s (2.11 Hz). The roll frequency about the ground
    (1.82 Hz) is close; k'(1e5 N·s/m) is 3 % lower there.
    """
    vehicle = vehicle or VehicleParams()
    strut = strut or StrutParams()
    m_body = vehicle.sprung_mass - 4 * strut.node_mass
    return design_frequency(m_body / 4, strut.k1, strut.k2, strut.c_nominal)


# --------------------------------------------------------------------------------------------
# MR damper laws (Eq. 15, lag, yield force)
# --------------------------------------------------------------------------------------------

@numba.njit(cache=True)
def mr_level(i, a1=A1, a2=A2, i_max=I_MAX):
    """Field level s(I) = (a1·I + a2·I²)/(a1·I_max + a2·I_max²) in [0, 1]; I clipped to [0, I_max]."""
    i = np.minimum(np.maximum(i, 0.0), i_max)
    return (a1 * i + a2 * i * i) / (a1 * i_max + a2 * i_max * i_max)


@numba.njit(cache=True)
def mr_current(level, a1=A1, a2=A2, i_max=I_MAX):
    """Inverse of `mr_level`: the steady current of a field level in [0, 1], A."""
    y = np.minimum(np.maximum(level, 0.0), 1.0) * (a1 * i_max + a2 * i_max * i_max)
    # Root of a2·I² + a1·I - y = 0 in the form that stays exact for a2 -> 0 and at the vertex.
    return 2.0 * y / (a1 + np.sqrt(np.maximum(a1 * a1 + 4.0 * a2 * y, 0.0)))


@numba.njit(cache=True)
def mr_damping(i, a0=A0, a1=A1, a2=A2, i_max=I_MAX):
    """Eq. 15: c(I) = a0 + a1·I + a2·I², N·s/m, with I clipped to [0, I_max] A."""
    i = np.minimum(np.maximum(i, 0.0), i_max)
    return a0 + a1 * i + a2 * i * i


@numba.njit(cache=True)
def mr_yield_force(i, a1=A1, a2=A2, i_max=I_MAX, f_y0=F_Y0, f_y_max=F_Y_MAX):
    """Yield force f_y(I) = f_y0 + (f_y_max - f_y0)·s(I), N (same saturating shape as c(I))."""
    return f_y0 + (f_y_max - f_y0) * mr_level(i, a1, a2, i_max)


@numba.njit(cache=True)
def current_step(i_eff, i_cmd, dt, tau, a1=A1, a2=A2, i_max=I_MAX):
    """One step of the MR damper's lag from commanded to effective current, A (scalar or array).

    The command is clipped to [0, I_max]. The field level s(I) follows a first-order lag of time
    constant tau (s), discretised exactly, s_new = s_cmd + (s_eff - s_cmd)·exp(-dt/tau), so any
    dt is stable and tau = 0 means no lag. Returns the current whose steady level is s_new.
    """
    return _lag_step(i_eff, i_cmd, lag_decay(dt, tau), a1, a2, i_max)


@numba.njit(cache=True)
def lag_decay(dt, tau):
    """exp(-dt/tau), the lag's decay over one step (0 for tau = 0): one exponential per step for
    all struts (`strut_update`), not one per strut."""
    return np.exp(-dt / tau) if tau > 0.0 else 0.0


@numba.njit(cache=True)
def _lag_step(i_eff, i_cmd, a, a1, a2, i_max):
    """`current_step` with its decay a = `lag_decay(dt, tau)` given."""
    i_c = np.minimum(np.maximum(i_cmd, 0.0), i_max)
    i_e = np.minimum(np.maximum(i_eff, 0.0), i_max)
    # Solved as an increment from the command, so the state lands exactly on it and keeps full
    # precision near I_max, where the level is flat (inverting s(I) there costs sqrt(eps)).
    # y = (s_new - s_cmd)·(c(I_max) - a0); the new current is i_c + δ, a2·δ² + b·δ = y.
    y = a * (i_e - i_c) * (a1 + a2 * (i_e + i_c))
    b = a1 + 2.0 * a2 * i_c
    den = b + np.sqrt(np.maximum(b * b + 4.0 * a2 * y, 0.0))
    return i_c + 2.0 * y / (den + (den == 0.0) * 1.0)


@dataclass(frozen=True, kw_only=True)
class MRDamperParams:
    """The MR damper of a VSVD strut: Eq. 15, its lag and its yield force (module docstring)."""

    a0: float = A0
    """Eq. 15 constant term: the zero-current damping, N·s/m (the paper's nominal c)."""
    a1: float = A1
    """Eq. 15 linear coefficient, N·s/(m·A); must be > 0."""
    a2: float = A2
    """Eq. 15 quadratic coefficient, N·s/(m·A²); c(I) must not fall on [0, I_max]."""
    i_max: float = I_MAX
    """Largest current, A (paper §6: 0-2 A)."""
    tau: float = TAU
    """Time constant of the first-order lag of the field level, s (1/η, Spencer et al. 1997)."""
    f_y0: float = F_Y0
    """Yield force at zero current, N."""
    f_y_max: float = F_Y_MAX
    """Yield force at I_max, N."""
    c_pre: float = C_PRE
    """Pre-yield damping of the bi-viscous yield model, N·s/m (>= 10·c(I_max))."""

    @classmethod
    def fit(cls, *, a0: float = A0, c_max: float = C_MAX, i_max: float = I_MAX, **kw) -> MRDamperParams:
        """Eq. 15 through c(0) = a0 and c(I_max) = c_max with its vertex at I_max (saturation)."""
        check_range(i_max, 0.0, I_MAX_LIMIT, lo_open=True, key="i_max", source="MR damper parameters", unit="A")
        check_range(c_max, a0, None, lo_open=True, key="c_max", source="MR damper parameters", unit="N s/m")
        a2 = -(c_max - a0) / i_max**2
        return cls(a0=a0, a1=-2.0 * a2 * i_max, a2=a2, i_max=i_max, **kw)

    def __post_init__(self):
        src = "MR damper parameters"
        check_range(self.a0, 0.0, None, lo_open=True, key="a0", source=src, unit="N s/m")
        check_range(self.a1, 0.0, None, lo_open=True, key="a1", source=src, unit="N s/(m A)")
        check_range(self.i_max, 0.0, I_MAX_LIMIT, lo_open=True, key="i_max", source=src, unit="A")
        check_range(self.a2, -self.a1 / (2 * self.i_max), None, key="a2", source=src, unit="N s/(m A^2)")
        check_range(self.tau, 0.0, None, key="tau", source=src, unit="s")
        check_range(self.f_y0, 0.0, None, key="f_y0", source=src, unit="N")
        check_range(self.f_y_max, self.f_y0, None, key="f_y_max", source=src, unit="N")
        check_range(self.c_pre, 10.0 * self.c_max, None, key="c_pre", source=src, unit="N s/m")

    @property
    def c_max(self) -> float:
        """c(I_max), N·s/m."""
        return self.a0 + self.a1 * self.i_max + self.a2 * self.i_max**2

    def check_current(self, value, *, key: str = "current", source: str | None = None) -> float:
        """A current given as input (a scenario value), A; outside [0, I_max] is a VsvdInputError."""
        return check_range(value, 0.0, self.i_max, key=key, source=source, unit="A")

    def damping(self, i):
        """c(I), N·s/m (Eq. 15; I clipped)."""
        return mr_damping(np.asarray(i, dtype=float), self.a0, self.a1, self.a2, self.i_max)

    def level(self, i):
        """Field level s(I) in [0, 1]."""
        return mr_level(np.asarray(i, dtype=float), self.a1, self.a2, self.i_max)

    def yield_force(self, i):
        """f_y(I), N."""
        return mr_yield_force(np.asarray(i, dtype=float), self.a1, self.a2, self.i_max, self.f_y0,
                              self.f_y_max)

    def current_for_damping(self, c):
        """The current that gives damping c (inverse of Eq. 15 on [a0, c_max]), A."""
        level = (np.asarray(c, dtype=float) - self.a0) / (self.c_max - self.a0)
        return mr_current(level, self.a1, self.a2, self.i_max)

    def step(self, i_eff, i_cmd, dt: float):
        """`current_step` with these coefficients."""
        return current_step(np.asarray(i_eff, dtype=float), np.asarray(i_cmd, dtype=float), float(dt),
                            self.tau, self.a1, self.a2, self.i_max)

    def as_array(self) -> np.ndarray:
        """[a0, a1, a2, i_max, tau, f_y0, f_y_max, c_pre]: the head of the kernel's parameter vector."""
        return np.array([self.a0, self.a1, self.a2, self.i_max, self.tau, self.f_y0, self.f_y_max,
                         self.c_pre])


# --------------------------------------------------------------------------------------------
# Yield model and the equivalent model's spring reference
# --------------------------------------------------------------------------------------------

@numba.njit(cache=True)
def yield_update(regime, v_rel, f_y, c_visc, c_pre, damping_out, force_out):
    """One step of the bi-viscous yield model for n struts, in place (arrays of shape (n,)).

    regime: state, 0 pre-yield (held), +1 / -1 flowing with v_rel > 0 / < 0; updated.
    v_rel: relative velocity of the pair, m/s: data.qvel[k2_dof], node relative to body along
    the body's +z (before the step). f_y: yield force, N. c_visc: post-yield damping c(I), N·s/m.
    c_pre: pre-yield damping, N·s/m (scalar, > c_visc).
    Writes damping_out (to model.dof_damping[k2_dof]: c_pre held, c_visc flowing) and force_out
    (to data.qfrc_applied[k2_dof]: -regime·f_y, opposing the flow), both before mj_step1. The damper force is
    then F = damping·v + regime·f_y, continuous at |v| = v_y = f_y/(c_pre - c_visc).
    """
    for j in range(regime.shape[0]):
        regime[j], damping_out[j], force_out[j] = _yield_one(regime[j], v_rel[j], f_y[j], c_visc[j], c_pre)


@numba.njit(cache=True)
def _yield_one(s, v, f_y, c_visc, c_pre):
    """`yield_update` of one strut: (regime, damping, force) from its regime s and velocity v."""
    v_y = f_y / (c_pre - c_visc)
    if s == 0.0:
        if v > v_y:
            s = 1.0
        elif v < -v_y:
            s = -1.0
    elif s > 0.0:
        if v < v_y:  # slowed or reversed within the step: hold first, never flip sign
            s = 0.0
    elif v > -v_y:
        s = 0.0
    if s == 0.0:
        return s, c_pre, 0.0
    return s, c_visc, -s * f_y


@numba.njit(cache=True)
def equivalent_update(k_old, ref_old, q, k_new):
    """Spring reference after a stiffness switch that keeps the spring force continuous, m.

    A MuJoCo joint spring pushes its child with -k(q - ref). Switching k_old -> k_new at
    position q, k_old(ref_old - q) = k_new(ref_new - q), so ref_new = q + k_old(ref_old - q)/k_new.
    Scalars or arrays; write the result to model.qpos_spring[k2_qpos] with k_new to
    model.jnt_stiffness[k2_jnt].
    """
    return q + k_old * (ref_old - q) / k_new


@numba.njit(cache=True)
def equivalent_relax(ref, ref_static, c, k2, dt):
    """The spring reference after dt of relaxation towards the static one, m.

    The offset a switch stored (ref - ref_static) decays with the pair's time constant τ = c/k2
    (c: the damper's c(I_eff), N·s/m; k2: the parallel spring, N/m), discretised exactly:
    ref_static + (ref - ref_static)·exp(-dt/τ). dt = 0 leaves ref unchanged.
    """
    return ref_static + (ref - ref_static) * math.exp(-dt * k2 / c)


def equivalent_gains(current, *, k1: float, k2: float, mr: MRDamperParams, omega0: float):
    """(k', c') of the 'equivalent' model per corner for a current vector, N/m and N·s/m."""
    return equivalent(k1, k2, mr.damping(current), omega0)


# --------------------------------------------------------------------------------------------
# The strut models as data, and the compiled per-step update
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class StrutModel:
    """Which strut model a car runs, and its parameters (see the module docstring for the writes).

    "chain": the series chain with the viscous MR damper; "chain-yield": the same with the yield
    force; "equivalent": one spring k'(c, ω0) and damper c'(c, ω0) per corner (paper Eq. 4-5).
    """

    name: StrutModelName = "chain"
    """One of STRUT_MODELS."""
    mr: MRDamperParams = field(default_factory=MRDamperParams)
    """The MR damper's laws."""
    omega0: float = field(default_factory=body_heave_frequency)
    """Design frequency of 'equivalent', rad/s (default: the default car's body heave, 2.11 Hz)."""
    c_lock: float = C_PRE
    """Damping that makes k1 rigid in 'equivalent', N·s/m (implicit in MuJoCo; creep c_lock/k1)."""

    def __post_init__(self):
        src = "strut model"
        if self.name not in STRUT_MODELS:
            raise VsvdInputError(f"{self.name!r} is not a strut model; allowed {', '.join(STRUT_MODELS)}"
                                 f"{did_you_mean(str(self.name), STRUT_MODELS)}", source=src, key="name")
        check_range(self.omega0, 0.0, None, lo_open=True, key="omega0", source=src, unit="rad/s")
        check_range(self.c_lock, 10.0 * self.mr.c_max, None, key="c_lock", source=src, unit="N s/m")

    @classmethod
    def for_car(cls, name: str, vehicle: VehicleParams, strut: StrutParams, *,
                mr: MRDamperParams | None = None, omega0: float | None = None) -> StrutModel:
        """The model for a given car; ω0 defaults to that car's body heave frequency."""
        mr = mr or MRDamperParams.fit(a0=strut.c_nominal)
        w0 = body_heave_frequency(vehicle, strut) if omega0 is None else omega0
        return cls(name=name, mr=mr, omega0=w0)

    @property
    def kind(self) -> int:
        """Integer code for `strut_update` (KIND_CHAIN, KIND_CHAIN_YIELD, KIND_EQUIVALENT)."""
        return STRUT_MODELS.index(self.name)

    @property
    def yield_on(self) -> bool:
        """Whether the yield force is applied (data.qfrc_applied[k2_dof] written)."""
        return self.name == "chain-yield"

    @property
    def is_equivalent(self) -> bool:
        """Whether k2's stiffness and spring reference are rewritten and k1 is locked."""
        return self.name == "equivalent"

    def kernel_params(self, strut: StrutParams) -> np.ndarray:
        """The packed float64 parameter vector of `strut_update` (indices P_*)."""
        return np.concatenate([self.mr.as_array(), [strut.k1, strut.k2, self.omega0, self.c_lock]])


S_VREL, S_QREL, S_KNOW, S_REFNOW, S_DAMPING, S_FORCE, S_STIFFNESS, S_REF = range(8)
N_SCRATCH = 8
"""Rows of the (N_SCRATCH, n) work array of `strut_update`: its inputs (v_rel, q_rel, k_now,
ref_now), then its outputs (damping, force, stiffness, ref), one column per strut."""


def new_scratch(n: int = 4) -> np.ndarray:
    """A zeroed work array for `strut_update` of n struts."""
    return np.zeros((N_SCRATCH, n))


@numba.njit(cache=True)
def strut_update(kind, p, i_eff, i_cmd, regime, s, dt):
    """The MR damper update of n struts for one physics step, in place, allocation-free.

    kind: KIND_*; p: `StrutModel.kernel_params`, and for KIND_EQUIVALENT the n static forces after
    them (p[N_PARAMS + j], `StrutState`). i_eff (A) is advanced towards the clipped
    i_cmd; regime (yield state) is updated for KIND_CHAIN_YIELD. s: the (N_SCRATCH, n) work array
    (`new_scratch`). Reads s[S_VREL] = data.qvel[k2_dof], s[S_QREL] = data.qpos[k2_qpos],
    s[S_KNOW] = model.jnt_stiffness[k2_jnt], s[S_REFNOW] = model.qpos_spring[k2_qpos]. Writes
    s[S_DAMPING] (-> model.dof_damping[k2_dof]), s[S_FORCE] (-> data.qfrc_applied[k2_dof]; zero
    unless chain-yield), s[S_STIFFNESS] and s[S_REF] (-> jnt_stiffness, qpos_spring; equal to
    k_now, ref_now unless equivalent). Run it, and do the writes, before mj_step1 (module
    docstring). One 2-d array rather than eight 1-d ones: in compiled code each array argument
    costs its reference counting, and eight row views cost more than the arithmetic of four struts.
    """
    a0, a1, a2, i_max = p[P_A0], p[P_A1], p[P_A2], p[P_IMAX]
    decay = lag_decay(dt, p[P_TAU])
    n = i_eff.shape[0]
    for j in range(n):
        i_eff[j] = _lag_step(i_eff[j], i_cmd[j], decay, a1, a2, i_max)
        c = mr_damping(i_eff[j], a0, a1, a2, i_max)
        s[S_DAMPING, j] = c
        s[S_FORCE, j] = 0.0
        s[S_STIFFNESS, j] = s[S_KNOW, j]
        s[S_REF, j] = s[S_REFNOW, j]
        if kind == KIND_CHAIN_YIELD:
            f_y = mr_yield_force(i_eff[j], a1, a2, i_max, p[P_FY0], p[P_FYMAX])
            regime[j], s[S_DAMPING, j], s[S_FORCE, j] = _yield_one(regime[j], s[S_VREL, j], f_y, c, p[P_CPRE])
        elif kind == KIND_EQUIVALENT:
            k_now = s[S_KNOW, j]
            k_eq, c_eq = _equivalent_nb(p[P_K1], p[P_K2], c, p[P_OMEGA0])
            r = s[S_REFNOW, j]
            if k_eq != k_now:
                r = equivalent_update(k_now, r, s[S_QREL, j], k_eq)  # force continuous at the switch
                s[S_STIFFNESS, j] = k_eq
            # ... then the stored offset relaxes to the fixed static equilibrium (module docstring)
            s[S_REF, j] = equivalent_relax(r, p[N_PARAMS + j] / k_eq, c, p[P_K2], dt)
            s[S_DAMPING, j] = c_eq


def strut_step(kind, p, i_eff, i_cmd, regime, v_rel, q_rel, k_now, ref_now, dt,
               damping, force, stiffness, ref):
    """`strut_update` on separate arrays of shape (n,), for calls from Python (it allocates its
    work array: the step loops call `strut_update` with their own).

    Reads v_rel, q_rel, k_now, ref_now; writes damping, force, stiffness, ref (rows S_* of
    `strut_update`); advances i_eff and regime in place.
    """
    s = new_scratch(np.shape(i_eff)[0])
    s[S_VREL], s[S_QREL], s[S_KNOW], s[S_REFNOW] = v_rel, q_rel, k_now, ref_now
    strut_update(kind, p, i_eff, i_cmd, regime, s, float(dt))
    damping[:], force[:], stiffness[:], ref[:] = s[S_DAMPING], s[S_FORCE], s[S_STIFFNESS], s[S_REF]


class StrutState:
    """The struts of one car (or one rig corner) during a run: state and the MuJoCo writes.

    Holds the effective currents and yield regimes; `setup` prepares the model once for the
    chosen strut model, `step` runs `strut_update` and writes into MuJoCo. Call `step` every physics
    step before `mj_step1` (or `mj_step`), never between `mj_step1` and `mj_step2` (module
    docstring: the damping would be half old, half new). It sets qfrc_applied[k2_dof].
    """

    def __init__(self, strut_model: StrutModel, strut: StrutParams, *, k2_jnt, k2_dof, k2_qpos, k1_dof,
                 current=0.0):
        self.strut_model = strut_model
        self.kind = strut_model.kind
        self.k2_jnt, self.k2_dof, self.k2_qpos, self.k1_dof = (
            np.atleast_1d(np.asarray(a, dtype=np.int64)) for a in (k2_jnt, k2_dof, k2_qpos, k1_dof))
        n = self.k2_dof.shape[0]
        # the model's constants, then each strut's static k2 force (filled by `setup`)
        self.p = np.concatenate([strut_model.kernel_params(strut), np.zeros(n)])
        i0 = np.broadcast_to(np.asarray(current, dtype=float), (n,))
        for i in i0:
            strut_model.mr.check_current(i)
        self.i_cmd = i0.copy()
        self.i_eff = i0.copy()
        self.regime = np.zeros(n)
        self._s = new_scratch(n)
        self._damping, self._force = self._s[S_DAMPING], self._s[S_FORCE]
        self._stiffness, self._ref = self._s[S_STIFFNESS], self._s[S_REF]

    def setup(self, model, data) -> None:
        """Write the starting state into MuJoCo (once, before the first step)."""
        if self.strut_model.is_equivalent:
            model.dof_damping[self.k1_dof] = self.strut_model.c_lock
        # the static force of each k2 spring at design ride height (q = 0), k2·springref (the
        # MJCF's preload, `mjcf.strut_chain`): the 'equivalent' model's fixed equilibrium
        self.p[N_PARAMS:] = model.jnt_stiffness[self.k2_jnt] * model.qpos_spring[self.k2_qpos]
        self.step(model, data, dt=0.0)

    def command(self, current) -> None:
        """Set the commanded currents, A (clipped to [0, I_max] in the step)."""
        self.i_cmd[:] = current

    def step(self, model, data, dt: float) -> None:
        """Advance the dampers by dt and write damping, yield force, stiffness and spring reference."""
        s = self._s
        s[S_VREL], s[S_QREL] = data.qvel[self.k2_dof], data.qpos[self.k2_qpos]
        s[S_KNOW], s[S_REFNOW] = model.jnt_stiffness[self.k2_jnt], model.qpos_spring[self.k2_qpos]
        strut_update(self.kind, self.p, self.i_eff, self.i_cmd, self.regime, s, float(dt))
        model.dof_damping[self.k2_dof] = self._damping
        data.qfrc_applied[self.k2_dof] = self._force  # zero unless chain-yield
        if self.kind == KIND_EQUIVALENT:
            model.jnt_stiffness[self.k2_jnt] = self._stiffness
            model.qpos_spring[self.k2_qpos] = self._ref

    def damping(self) -> np.ndarray:
        """The MR damper's viscous coefficient c(I_eff) per strut, N·s/m."""
        mr = self.strut_model.mr
        return mr.damping(self.i_eff)

    def current(self) -> np.ndarray:
        """Effective current per strut, A."""
        return self.i_eff.copy()

    def applied_damping(self) -> np.ndarray:
        """What was last written to dof_damping[k2_dof] (c, c_pre or c'), N·s/m."""
        return self._damping.copy()

    def yield_force(self) -> np.ndarray:
        """The yield force f_y(I_eff) per strut, N."""
        return self.strut_model.mr.yield_force(self.i_eff)
