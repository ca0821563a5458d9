"""The step loop: one variant of a scenario on its own MuJoCo car, or on another plant.

One physics step (docs/design.md §2, "One step"), in this order (`PHASES`):
  1. `control`   every control period: a Measurement to the variant's controllers, their merged
                 Command to the brakes, the damper currents, the drive torque (through
                 `vsvd_mj.driveline`) and the steering (a controller's angle replaces the
                 profile's until the next control instant; `closed_loop.apply_channels`);
  2. `steer`     the steering angle to the front steer actuators;
  3. `strut`     the MR dampers: current lag, damping (and yield force, or the equivalent
                 spring) of each strut, from the state at the start of the step. It comes before
                 `mj_step1` because that computes the damping force from `dof_damping` and
                 `mj_step2` integrates it implicitly with `dof_damping`: both must see one value;
  4. `step1`     `mj_step1`: positions and velocities current;
  5. `tires`     the compiled kernel: wheel kinematics, normal force, slip, Magic Formula,
                 forces written into `xfrc_applied` / `qfrc_applied`; then air drag and the
                 drive torque on the rear spin joints;
  6. `step2`     `mj_step2`: integrate;
  7. `record`    every output period, one row of outputs and a divergence check.
Phases 2-7 run in compiled code (`vsvd_mj.loop.advance`) between control instants; phase 1 too
when every controller of the variant has a compiled form (`vsvd_mj.closed_loop`), else it is the
controllers' ``update`` called from Python. Both paths give bit-identical runs.
Each variant owns its own `MjModel` copy, since the damper state lives in `dof_damping`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from . import cache, interrupt, registry
from .closed_loop import N_KCOL, apply_channels, apply_commands, closed_loop, measure_packed
from .control import CORNERS, N_CMD, N_MEAS, Command, ControlKernel, Measurement, VehicleInfo, no_command
from .errors import DivergenceError, VsvdInputError
from .loop import (
    BODY_FIELDS,
    CORNER_FIELDS,
    DIAG_FIELDS,
    N_ROW,
    NOT_FINITE,
    ROLL_LIMIT,
    ROLLED_OVER,
    WHEEL_UNDER_ROAD,
    advance,
    aero_gains,
    body_state,
    corner_vertical,
    new_scratch,
    record_row,
    row_columns,
    step_functions,
)
from .mjcf import TireGeometry, vehicle_xml
from .model import compile_car
from .params import G
from .road import build_road, static_patch_length
from .scenario import Scenario, Variant
from .statics import static_corners
from .strut import StrutModel, StrutState
from .tire import MagicFormula
from .wheel import OMEGA, dof_chains, new_state, tire_step

PHASES = ("control", "steer", "strut", "step1", "tires", "step2", "record")

BODY_COLUMNS = BODY_FIELDS
CORNER_QUANTITIES = CORNER_FIELDS[:9]
"""The per-corner quantities of the CSV contract (the recorder keeps a few more: see `loop`)."""
DYC_COLUMNS = DIAG_FIELDS


def csv_columns(with_dyc: bool = True) -> list[str]:
    """The CSV contract's columns (docs/design.md §4), in order."""
    cols = list(BODY_COLUMNS) + [f"{q}_{c}" for c in CORNERS for q in CORNER_QUANTITIES]
    return cols + list(DYC_COLUMNS) if with_dyc else cols


@dataclass
class VariantResult(Mapping):
    """One variant's time series as named numpy arrays (``result["fz_rl"]``), SI units."""

    name: str
    columns: dict[str, np.ndarray]
    complete: bool = True
    """False when the run stopped early (divergence, interrupt); the arrays then end where it stopped."""
    error: str | None = None
    reason: str | None = None
    """Why an incomplete run stopped: "diverged" or "interrupted" (`vsvd_mj.interrupt`); None if complete."""
    plant: str = "car"
    wall_time: float = 0.0
    """Wall-clock seconds of the run (not written to any output file: outputs stay bit-identical)."""
    poses: dict[str, np.ndarray] = field(default_factory=dict)
    """For 3D playback: `xpos` (n, nbody, 3), `xquat` (n, nbody, 4) world poses of every body at each
    output sample, and `body_names` (MuJoCo body order)."""
    xml: str | None = None
    """The MJCF the car variant ran (geometry for 3D playback); None for other plants."""
    static_fz: tuple[float, ...] | None = None
    """Static tire loads fl, fr, rl, rr of the car at rest, N (the ride metrics' reference); None for plants."""
    road: object | None = None
    """The `vsvd_mj.road.Road` the car ran on (None for other plants)."""

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]

    def __iter__(self):
        return iter(self.columns)

    def __len__(self):
        return len(self.columns)

    @property
    def t(self) -> np.ndarray:
        return self.columns["t"]


def load_tire(scenario: Scenario) -> MagicFormula:
    """The scenario's tire; a bad file is reported with the scenario key that named it."""
    try:
        tire = MagicFormula.from_tir(scenario.tire_file)
    except VsvdInputError as e:
        raise VsvdInputError(f"{e} (the tire file of tire.file in {scenario.source})") from None
    if not scenario.rolling_resistance:  # [resistance] rolling = false: the file's own My scale to 0
        tire = MagicFormula(coefficients={**tire.coefficients, "LMY": 0.0}, source=tire.source)
    if scenario.tire_pressure is not None:  # [tire] pressure (issue 15): an MF 6.x file's INFLPRES
        if tire.fittyp < 61:
            raise VsvdInputError(f"{scenario.tire_pressure:g} Pa given, but the tire file is MF 5.2 (FITTYP "
                                 f"{tire.fittyp}), which has no pressure terms; allowed only with an MF 6.1/6.2 "
                                 "file", source=scenario.source, key="tire.pressure")
        try:
            tire = MagicFormula(coefficients={**tire.coefficients, "INFLPRES": scenario.tire_pressure},
                                source=tire.source)
        except VsvdInputError as e:
            raise VsvdInputError(str(e).split(": ", 2)[-1], source=scenario.source, key="tire.pressure") from None
    return tire


def axle_cornering_stiffness(tire: MagicFormula, fz: np.ndarray) -> np.ndarray:
    """The tire's cornering stiffness at loads ``fz`` (N), with the file's sign, N/rad; from the
    disk cache (`vsvd_mj.cache`, keyed by the tire's coefficients and the loads) when it is there,
    so that knowing the car does not need the compiled tire model (whose first call in a process
    starts numba)."""
    fz = np.asarray(fz, dtype=float)
    key = cache.digest("cornering stiffness", 1, np.asarray(tire.params, dtype=float), fz)
    stored = cache.load("cornering-stiffness", key)
    if stored is not None and stored.get("ky") is not None and stored["ky"].shape == fz.shape:
        return stored["ky"]
    ky = np.asarray(tire.cornering_stiffness(fz), dtype=float)
    cache.store("cornering-stiffness", key, {"ky": ky})
    return ky


def vehicle_info(scenario: Scenario, tire: MagicFormula) -> VehicleInfo:
    """What the controllers may know of the car (cornering stiffness from the tire model)."""
    v = scenario.vehicle
    st = static_corners(v, scenario.strut)
    # whole-car CG (the unsprung masses sit on the axles, the nodes too)
    m_front = v.unsprung_mass_front + 2 * scenario.strut.node_mass
    m_rear = v.unsprung_mass_rear + 2 * scenario.strut.node_mass
    x_cg = (m_front * v.a - m_rear * v.b) / v.mass
    fz = st.tire
    axle_fz = np.array([(fz[0] + fz[1]) / 2, (fz[2] + fz[3]) / 2])
    ky = axle_cornering_stiffness(tire, axle_fz)
    cf, cr = 2 * abs(float(ky[0])), 2 * abs(float(ky[1]))
    r_loaded = tire.unloaded_radius - float(np.mean(fz)) / tire.vertical_stiffness
    mr = scenario.mr_damper
    return VehicleInfo(mass=v.mass, yaw_inertia=v.yaw_inertia, a=v.a - x_cg, b=v.b + x_cg,
                       track_front=v.track_front, track_rear=v.track_rear, cornering_stiffness_front=cf,
                       cornering_stiffness_rear=cr, wheel_radius=r_loaded, static_fz=tuple(float(f) for f in fz),
                       mu=min(scenario.mu), dt_control=scenario.control_dt, current_max=scenario.mr_damper.i_max,
                       gravity=G, steer_max=v.steer_max, drive_torque_max=v.drive_torque_max,
                       damper_law=(mr.a0, mr.a1, mr.a2), damper_lag=mr.tau,
                       **peak_friction_lines(tire, min(scenario.mu)))


def peak_friction_lines(tire: MagicFormula, mu: float) -> dict[str, tuple[float, float]]:
    """``peak_mu_x``/``peak_mu_y`` of `VehicleInfo` from the tire: its peak friction coefficients
    |D|/F_z on a road of adhesion ``mu``, as (value at F_z = 0, slope per N).

    The Magic Formula's peak coefficient is linear in the load, (PD1 + PD2·dfz)·λ_μ·μ with
    dfz = (F_z − F_z0')/F_z0' (an MF 6 file's pressure factor is a constant), so two loads give the
    line exactly; a third (checked) would show a file whose peak is not linear up to its F_zmax.
    """
    fz0 = float(tire.coefficients["FNOMIN"])
    out = {}
    for name, peak in (("peak_mu_x", tire.peak_mu_x), ("peak_mu_y", tire.peak_mu_y)):
        m0, m1 = (float(peak(f, mu)) for f in (0.0, fz0))
        line = (m0, (m1 - m0) / fz0)
        half = float(peak(0.5 * fz0, mu))
        if not abs(half - (line[0] + line[1] * 0.5 * fz0)) <= 1e-9 * max(abs(half), 1.0):
            raise VsvdInputError(f"the tire's peak friction is not linear in the load ({name}: {half!r} at "
                                 f"{0.5 * fz0:g} N); allowed a Magic Formula 5.2/6.x file", key="tire.file")
        out[name] = line
    return out


def make_road(scenario: Scenario, tire: MagicFormula):
    """The scenario's road, sampled; its default patch length is the tire's geometric chord at the
    mean static load, its default track width the car's mean track."""
    st = static_corners(scenario.vehicle, scenario.strut).tire
    patch = static_patch_length(tire.unloaded_radius, float(np.mean(st)) / tire.vertical_stiffness)
    width = 0.5 * (scenario.vehicle.track_front + scenario.vehicle.track_rear)
    return build_road(scenario.road, patch_length=patch, track_width=width)


def build_controllers(scenario: Scenario, variant: Variant, info: VehicleInfo) -> list:
    """Construct the variant's controllers (this validates their options: before any simulation)."""
    out = []
    for name in variant.controllers:
        factory = registry.resolve(registry.CONTROLLERS, name, source=scenario.source,
                                   key=f"variants.{variant.name}.controllers")
        out.append(_construct(factory, "controller", name, scenario, variant, info))
    return out


def build_variants(scenario: Scenario, info: VehicleInfo) -> dict:
    """Every variant's controllers (a car) or plant (otherwise), by variant name: the one place a
    scenario's options are checked before any simulation (`build_controllers`, `build_plant`)."""
    return {v.name: build_controllers(scenario, v, info) if v.plant == "car" else build_plant(scenario, v, info)
            for v in scenario.variants}


def validate_scenario(scenario: Scenario, tire=None) -> None:
    """Refuse (`VsvdInputError`, one line) a scenario whose controller or plant options are bad, before
    anything runs; ``tire``: the scenario's tire already read (default: read its file)."""
    build_variants(scenario, vehicle_info(scenario, load_tire(scenario) if tire is None else tire))


def _construct(factory, kind: str, name: str, scenario: Scenario, variant: Variant, info: VehicleInfo):
    """``factory(info, **options)`` with the variant's options for ``name``; a bad option becomes one
    VsvdInputError keyed ``variants.<variant>.options.<name>`` in the scenario's file."""
    key = f"variants.{variant.name}.options.{name}"
    try:
        return factory(info, **variant.options.get(name, {}))
    except TypeError as e:
        raise VsvdInputError(f"bad options for {kind} {name!r}: {e}", source=scenario.source, key=key) from None
    except VsvdInputError as e:
        raise VsvdInputError(str(e), source=scenario.source, key=key) from None


CHUNK_PERIODS = 100
"""Control periods per compiled chunk (0.5 s at 200 Hz): between chunks Python checks for
divergence and can be interrupted."""
CHUNK_STEPS = 2000
"""Physics steps per compiled chunk without controllers: ~15 ms of wall time at 7 µs a step (~50 ms on
a loaded machine), so an interrupt (`vsvd_mj.interrupt`) is seen well within 0.1 s; a chunk's call
costs tens of µs (no measurable difference over a 60 s run); bit-identical to one chunk."""


@dataclass(eq=False)
class _Run:
    """The buffers and position of one run of a `CarRun`."""

    t0: float
    dt: float
    n_steps: int
    n_ctrl: int
    n_out: int
    delta: np.ndarray
    brake: np.ndarray
    diag: np.ndarray
    status: np.ndarray
    rows: np.ndarray
    xpos_rec: np.ndarray
    xquat_rec: np.ndarray
    head: tuple
    tail: tuple
    meas_args: tuple
    cmds: np.ndarray
    drive: np.ndarray
    """Drive torque per wheel, N m (`driveline`), held between control instants."""
    chan: np.ndarray
    """The merged steering and drive channels of the latest commands (`closed_loop.apply_commands`)."""
    limits: np.ndarray
    """steer_max (rad), drive_torque_max (N m), drive_power_max (W) of the vehicle."""
    i: int = 0
    error: str | None = None
    reason: str | None = None
    warned: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    table: np.ndarray | None = None
    keep: tuple = ()


class CarRun:
    """The MuJoCo car running one variant. Build, then `run()` once (or `start()` and `step()`)."""

    def __init__(self, scenario: Scenario, variant: Variant, tire: MagicFormula | None = None,
                 info: VehicleInfo | None = None, controllers: list | None = None):
        self.scenario = scenario
        self.variant = variant
        self.tire = tire or load_tire(scenario)
        self.info = info or vehicle_info(scenario, self.tire)
        self.controllers = build_controllers(scenario, variant, self.info) if controllers is None else controllers
        geom = TireGeometry(radius=self.tire.unloaded_radius, width=self.tire.width,
                            vertical_stiffness=self.tire.vertical_stiffness)
        self.xml = vehicle_xml(scenario.vehicle, scenario.strut, geom, timestep=scenario.dt)
        try:
            self.model, self.idx = compile_car(self.xml)
        except ValueError as e:  # a parameter combination the checks missed: say so in one line, not a traceback
            raise VsvdInputError(f"MuJoCo refuses the car built from these parameters: {' '.join(str(e).split())}",
                                 source=scenario.source, key="vehicle/strut") from None
        self.data = mujoco.MjData(self.model)
        self.strut_model = StrutModel.for_car(variant.strut_model or scenario.strut_model, scenario.vehicle,
                                              scenario.strut, mr=scenario.mr_damper)
        idx = self.idx
        self.strut = StrutState(self.strut_model, scenario.strut, k2_jnt=idx.k2_jnt, k2_dof=idx.k2_dof,
                                k2_qpos=idx.k2_qpos, k1_dof=idx.k1_dof, current=variant.current)
        self.slip, self.tire_out = new_state()  # the tire kernel's state and its latest outputs
        self.road = make_road(scenario, self.tire)
        self._mass = float(np.sum(self.model.body_mass))
        self._chains = self._tire_chains()  # the model's structure: once per car, like idx
        self._init_state()

    def _init_state(self):
        m, d, idx, sc = self.model, self.data, self.idx, self.scenario
        mujoco.mj_resetData(m, d)
        d.qvel[idx.free_dof] = sc.speed
        fz = static_corners(sc.vehicle, sc.strut).tire
        re = self.tire.rolling_radius(fz, np.full(4, sc.speed / self.tire.unloaded_radius))
        d.qvel[idx.spin_dof] = sc.speed / np.asarray(re)
        mujoco.mj_forward(m, d)
        self.strut.setup(m, d)

    # -- one run ---------------------------------------------------------------------------------
    def run(self, compiled: bool | None = None) -> VariantResult:
        """Run the variant to the scenario's end (or to a divergence) and return its time series.

        ``compiled``: None (default) runs the closed loop in compiled code when every controller
        offers a compiled form (`vsvd_mj.closed_loop`), else calls their ``update``; False always
        calls ``update``; True requires the compiled path. Both give bit-identical results.
        """
        release = interrupt.hold()  # from here a signal only sets the flag: the loop stops with its rows
        try:
            kernels = self.kernels() if compiled is not False else None
            if compiled and kernels is None:
                raise ValueError(f"variant {self.variant.name!r}: not every controller has a compiled form")
            self.start()
            r = self._r
            if not self.controllers:
                # no controller: the compiled loop with none, in chunks of CHUNK_STEPS (the same steps
                # as advance alone; it spares a process loading advance's compiled code beside closed_loop's)
                while self._going():
                    self._advance_compiled([], CHUNK_STEPS)
            elif kernels is not None:
                while self._going():
                    self._advance_compiled(kernels, CHUNK_PERIODS * r.n_ctrl)
            else:
                while self._going():
                    m = self.measurement()
                    self.step([c.update(m) for c in self.controllers])
        finally:
            release()
        return self.result()

    def _going(self) -> bool:
        """`running`, after stopping the run (marked "interrupted") if a signal is pending."""
        r = self._r
        if self.running and interrupt.pending():
            r.error = f"variant {self.variant.name!r} interrupted at t = {r.i * r.dt:.4f} s"
            r.reason = interrupt.REASON
        return self.running

    def kernels(self) -> list[ControlKernel] | None:
        """The controllers' compiled forms, or None unless every controller has one."""
        if not self.controllers:
            return None
        out = []
        for c in self.controllers:
            make = getattr(c, "compiled", None)
            k = make() if callable(make) else None
            if not isinstance(k, ControlKernel):
                return None
            out.append(k)
        return out

    def start(self) -> None:
        """Set the run up at t = 0 (the initial row recorded); then `step` or `run`'s loop advance it.

        For driving the car from outside (one control period per `step`) rather than by `run`."""
        m, d, idx, sc = self.model, self.data, self.idx, self.scenario
        dt = sc.dt
        n_steps = round(sc.duration / dt)
        n_out = sc.steps(sc.output_dt)
        n_rows = n_steps // n_out + 1
        delta = np.asarray(sc.steering(np.arange(n_steps + 1) * dt), dtype=float)
        tire = self.tire
        slip, out = self.slip, self.tire_out
        brake = np.zeros(4)
        drive = np.zeros(4)
        v = sc.vehicle
        tire_args = (tire.params, tire.unloaded_radius, tire.vertical_stiffness, tire.vertical_damping, tire.vxlow,
                     dt, np.asarray(sc.mu, dtype=float), d.xpos, d.xmat, d.xipos, d.cvel, d.subtree_com,
                     m.body_rootid.astype(np.int64), idx.wheel_body, idx.hub_body, idx.spin_dof,
                     m.body_inertia[idx.wheel_body, 1] + m.dof_armature[idx.spin_dof], brake,
                     sc.brake_mode == "torque", d.xfrc_applied, d.qfrc_applied, slip, out, *self.road.kernel_arrays(),
                     d.cdof, *self._chains)
        aero_args = (aero_gains(sc.vehicle, sc.aero), idx.chassis)
        st = self.strut
        strut_args = (st.kind, st.p, st.i_eff, st.i_cmd, st.regime, d.qvel, d.qpos, m.jnt_stiffness, m.qpos_spring,
                      m.dof_damping, idx.k2_jnt, idx.k2_dof, idx.k2_qpos, new_scratch())
        rows = np.full((n_rows, N_ROW), np.nan)
        xpos_rec = np.zeros((n_rows, m.nbody, 3))
        xquat_rec = np.zeros((n_rows, m.nbody, 4))
        diag = np.full(2, np.nan)
        status = np.zeros(2, dtype=np.int64)
        mass = self._mass
        rec_args = (n_out, rows, xpos_rec, xquat_rec, d.xquat, mass, idx.chassis, idx.free_qpos, idx.free_dof,
                    idx.k1_qpos, diag, status)
        f1, f2 = step_functions()
        # the initial state's row: a zero-length tire update gives its forces without moving state
        tire_step(*tire_args[:5], 0.0, *tire_args[6:])
        record_row(rows[0], 0.0, delta[0], d.qpos, d.qvel, mass, d.xmat, idx.chassis, idx.free_qpos, idx.free_dof,
                   out, brake, st.i_eff, st.p, idx.k2_qpos, idx.k1_qpos, diag)
        xpos_rec[0], xquat_rec[0] = d.xpos, d.xquat
        self._r = _Run(t0=time.perf_counter(), dt=dt, n_steps=n_steps, n_ctrl=sc.steps(sc.control_dt), n_out=n_out,
                       delta=delta, brake=brake, diag=diag, status=status, rows=rows, xpos_rec=xpos_rec,
                       xquat_rec=xquat_rec, head=(f1, f2, m._address, d._address),
                       tail=(delta, d.ctrl, idx.steer_act, *tire_args, *aero_args, *strut_args, *rec_args, drive),
                       meas_args=(d.qpos, d.qvel, out, mass, d.xmat, idx.chassis, idx.free_qpos, idx.free_dof, st.p,
                                  # np.zeros(11): the 11th carries the unwrapped heading (measure_packed)
                                  st.i_eff, np.zeros(11), self._vertical_args()),
                       cmds=np.zeros((len(self.controllers), N_CMD)), drive=drive, chan=np.zeros(4),
                       limits=np.array([v.steer_max, v.drive_torque_max, v.drive_power_max]))
        self._warnings = []

    def _tire_chains(self) -> tuple[np.ndarray, np.ndarray]:
        """The wheels' dof chains and the dofs of qfrc_applied the tire kernel owns (`wheel.dof_chains`):
        all the chains' but the struts' k2 dofs, which the strut phase sets before mj_step1."""
        chain, dofs = dof_chains(self.model, self.idx.wheel_body)
        return chain, dofs[~np.isin(dofs, self.idx.k2_dof)]

    @property
    def running(self) -> bool:
        """Started, not at the end, not stopped by a divergence."""
        r = getattr(self, "_r", None)
        return r is not None and r.error is None and r.i < r.n_steps

    @property
    def error(self) -> str | None:
        """Why the run stopped early (a divergence), or None."""
        r = getattr(self, "_r", None)
        return None if r is None else r.error

    @property
    def time(self) -> float:
        """Simulated time of the running car, s."""
        return self._r.i * self._r.dt

    def measurement(self) -> Measurement:
        """What the controllers see now (a fresh Measurement of read-only views, no copies)."""
        r = self._r
        packed = np.empty(N_MEAS)
        measure_packed(packed, r.i * r.dt, r.delta[r.i], *r.meas_args)
        return Measurement.from_packed(packed)

    def step(self, commands: Sequence[Command | None]) -> bool:
        """Apply one control period's commands (merged as `control.merge` says; None: no opinion)
        and advance to the next control instant. Returns whether the run goes on."""
        r = self._r
        cmds = r.cmds if len(commands) == r.cmds.shape[0] else np.zeros((len(commands), N_CMD))
        for k, c in enumerate(commands):
            if c is None:
                cmds[k] = no_command()
            else:
                c.pack(cmds[k])
        return self.step_packed(cmds)

    def step_packed(self, cmds: np.ndarray) -> bool:
        """`step` with the commands already packed (one row of layout `control.C_*` per
        controller, no Command objects: the Gymnasium environment's path)."""
        r = self._r
        apply_commands(cmds, r.brake, self.strut.i_cmd, self.strut_model.mr.i_max, r.diag, r.chan)
        apply_channels(r.chan, r.delta, r.i, min(r.n_ctrl, r.n_steps - r.i), r.drive, self.tire_out[:, OMEGA],
                       r.limits)
        self._advance(r.n_ctrl)
        return self.running

    def _with_warnings(self, advance, *args) -> int:
        # MuJoCo's warnings (the first sign of a diverging state) are collected for the error
        # message instead of being printed and appended to MUJOCO_LOG.TXT in the working folder
        previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(self._on_warning)
        try:
            return advance(*args)
        finally:
            mujoco.set_mju_user_warning(previous)

    def _on_warning(self, msg: str) -> None:
        self._warnings.append(msg)
        self._r.warned[0] = 1

    def _advance(self, n: int) -> None:
        r = self._r
        n = min(n, r.n_steps - r.i)
        r.i += self._with_warnings(advance, *r.head, r.i, n, *r.tail)
        r.error = self._diverged(r.i * r.dt, r.status)
        r.reason = "diverged" if r.error else None
        r.warned[0] = 0

    def _advance_compiled(self, kernels: list[ControlKernel], n: int) -> None:
        r = self._r
        if r.table is None:
            meas = np.empty(N_MEAS)
            rows = [(k.address, meas.ctypes.data, k.state.ctypes.data, k.state.size, k.params.ctypes.data,
                     k.params.size, r.cmds[j].ctypes.data) for j, k in enumerate(kernels)]
            r.table = np.array(rows, dtype=np.int64).reshape(len(rows), N_KCOL)
            r.keep = (meas, kernels)
        n = min(n, r.n_steps - r.i)
        meas = r.keep[0]
        n_ctrl = r.n_ctrl if kernels else max(n, 1)
        r.i += self._with_warnings(closed_loop, r.i, n, n_ctrl, r.dt, r.table, meas, r.cmds, no_command(), r.brake,
                                   self.strut.i_cmd, self.strut_model.mr.i_max, r.diag, r.warned, r.chan, r.limits,
                                   r.drive, *r.meas_args,
                                   *r.head, r.tail)
        r.error = self._diverged(r.i * r.dt, r.status)
        r.reason = "diverged" if r.error else None
        r.warned[0] = 0

    def result(self) -> VariantResult:
        """The time series up to now (the whole run once `running` is False)."""
        r, m = self._r, self.model
        n_done = r.i // r.n_out + 1
        cols = {k: r.rows[:n_done, j].copy() for j, k in enumerate(row_columns())}
        cols["yaw"] = np.unwrap(cols["yaw"])
        poses = {"xpos": r.xpos_rec[:n_done], "xquat": r.xquat_rec[:n_done],
                 "body_names": [m.body(b).name for b in range(m.nbody)]}
        return VariantResult(name=self.variant.name, columns=cols, complete=r.error is None and r.i >= r.n_steps,
                             error=r.error, reason=r.reason, plant="car", wall_time=time.perf_counter() - r.t0,
                             poses=poses, xml=self.xml, static_fz=self.info.static_fz, road=self.road)

    def body_state(self) -> np.ndarray:
        """(x, y, z, roll, pitch, yaw, vx, vy, yaw_rate, ay) of the sprung body now (ISO 8855, heading frame)."""
        d, idx = self.data, self.idx
        b = np.zeros(10)
        body_state(d.qpos, d.qvel, self.tire_out, self._mass, d.xmat, idx.chassis, idx.free_qpos, idx.free_dof, b)
        return b

    def measure(self, t, delta, out) -> Measurement:
        """The controllers' view of the car now, at time ``t`` and steer angle ``delta`` (``out``: the
        tire kernel's outputs, normally ``self.tire_out``)."""
        d, idx, st = self.data, self.idx, self.strut
        packed = np.empty(N_MEAS)
        measure_packed(packed, float(t), float(delta), d.qpos, d.qvel, out, self._mass, d.xmat, idx.chassis,
                       idx.free_qpos, idx.free_dof, st.p, st.i_eff, np.zeros(10), self._vertical_args())
        return Measurement.from_packed(packed)

    def corner_vertical(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per corner: the body's vertical velocity on the strut axis, the wheel centre's, and the
        damper's stroke rate (compression positive), m/s (`loop.corner_vertical`; the
        `Measurement` fields body_vz, wheel_vz, damper_velocity)."""
        d, idx = self.data, self.idx
        xpos, wheel_body, k2_dof, k1_dof, out = self._vertical_args()
        corner_vertical(d.qvel, d.xmat, xpos, idx.chassis, idx.free_dof, wheel_body, k2_dof, k1_dof, out)
        return out[0].copy(), out[1].copy(), out[2].copy()

    def _vertical_args(self) -> tuple:
        """What `loop.corner_vertical` needs beyond the free joint: (xpos, wheel bodies, k2 and k1
        dofs, a (3, 4) scratch), the `vert` argument of `closed_loop.measure_packed`."""
        idx = self.idx
        return (self.data.xpos, idx.wheel_body, idx.k2_dof, idx.k1_dof, np.zeros((3, 4)))

    def _diverged(self, t, status) -> str | None:
        """The message of a failed check (compiled status or a MuJoCo warning), or None."""
        name = self.variant.name
        err = None
        if status[0] == NOT_FINITE:
            d = self.data
            bad = "qpos" if not np.all(np.isfinite(d.qpos)) else "qvel" if not np.all(np.isfinite(d.qvel)) else \
                "tire forces"
            err = DivergenceError("NaN or Inf in the state", t=t, variant=name, quantity=bad)
        elif status[0] == ROLLED_OVER:
            err = DivergenceError(f"the body rolled over ({np.degrees(status[1] / 1e6):.0f} deg, limit "
                                  f"{np.degrees(ROLL_LIMIT):.0f} deg): the model has no body-ground contact",
                                  t=t, variant=name, quantity="roll")
        elif status[0] == WHEEL_UNDER_ROAD:
            k = int(status[1])
            err = DivergenceError(f"wheel centre {self.data.xpos[self.idx.wheel_body[k], 2]:.3f} m: more than its "
                                  f"radius ({self.tire.unloaded_radius:.3f} m) below the road", t=t, variant=name,
                                  quantity=f"wheel_{CORNERS[k]}")
        else:
            for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
                      mujoco.mjtWarning.mjWARN_BADQPOS):
                if self.data.warning[int(w)].number > 0:
                    err = DivergenceError("MuJoCo reported an unstable simulation", t=t, variant=name,
                                          quantity=w.name)
                    break
        if err is None:
            return None
        first = f" (MuJoCo: {self._warnings[0].strip()})" if self._warnings else ""
        return str(err) + first


def build_plant(scenario: Scenario, variant: Variant, info: VehicleInfo):
    """Construct a variant's non-MuJoCo plant (this validates its options: before any simulation)."""
    factory = registry.resolve(registry.PLANTS, variant.plant, source=scenario.source,
                               key=f"variants.{variant.name}.plant")
    return _construct(factory, "plant", variant.plant, scenario, variant, info)


def run_plant(scenario: Scenario, variant: Variant, info: VehicleInfo, plant=None) -> VariantResult:
    """A non-MuJoCo plant (e.g. the linear reference) on the scenario's steering, at the output rate."""
    t0 = time.perf_counter()
    plant = build_plant(scenario, variant, info) if plant is None else plant
    n = round(scenario.duration / scenario.control_dt)
    t = np.arange(n + 1) * scenario.control_dt
    series = plant.run(t, np.asarray(scenario.steering(t), float), scenario.speed)
    keep = slice(None, None, scenario.steps(scenario.output_dt) // scenario.steps(scenario.control_dt) or 1)
    cols = {k: np.asarray(v, float)[keep] for k, v in series.items()}
    return VariantResult(name=variant.name, columns=cols, plant=variant.plant, wall_time=time.perf_counter() - t0)
