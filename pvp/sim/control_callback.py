"""The impedance controller run inside MuJoCo's step, so a run of steps needs no Python.

At 500 Hz a Python loop around ``mj_step`` costs more than the controller's arithmetic: the
Jacobian call, the compiled law's call and the array writes took about a quarter of a
collection step. Here the same law runs as MuJoCo's control callback (``mjcb_control``), a
compiled C function, and :meth:`StepRunner.run` hands MuJoCo a whole run of steps at once.

The callback reproduces the per-step Python loop bit for bit. That loop computed the torques
before ``mj_step`` from what the MjData held then: joint positions and velocities of now, but
the TCP's pose, Jacobian and bias forces of the last forward pass (MuJoCo integrates after its
forward pass). The callback runs inside the forward pass, where those are already new, so it
keeps the last pass's copy: :func:`_keep_kinematics` primes it before a run, and each call
computes with it and then keeps the new one. A step whose forward pass runs twice (MuJoCo
wakes a sleeping body and computes again) computes torques once, at its first pass.

The callback is global to the process; a table of slots tells it which MjData is being run
and where its buffers are. Each :class:`StepRunner` holds a slot; the data's address stands in
it only while a run is under way, so forward passes made from Python leave ``ctrl`` alone.
Nothing here reads MuJoCo's structs by offset: the time comes from ``mj_getState``, every
array from the address the bindings give.
"""

from __future__ import annotations

import ctypes
import gc
import math
import threading
import weakref
from pathlib import Path

import llvmlite.binding as llvm
import mujoco
import numpy as np
from llvmlite import ir
from numba import carray, cfunc, njit, types
from numba.extending import intrinsic

from pvp.errors import ArrayError, SimulationError
from pvp.sim.controller import NULL_SPACE_REGULARISATION, CartesianImpedanceController
from pvp.sim.impedance_law import arm_torques


def _mujoco_library() -> str:
    """The MuJoCo library the bindings load (they ship it beside themselves)."""
    folder = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(folder.glob(pattern))
        if found:
            return str(found[0])
    raise SimulationError(f"no MuJoCo library beside the bindings in {folder}; reinstall mujoco")


_LIBRARY = _mujoco_library()
llvm.load_library_permanently(_LIBRARY)  # the callback calls MuJoCo by symbol: cacheable

MAX_RUNNERS = 64  # live runners in one process; freed when their robot is collected
_TABLE = np.zeros(MAX_RUNNERS, dtype=np.int64)  # each slot: a runner's pointer array, or 0
_TABLE_SYMBOL = "pvp_control_table"
_table_address = ctypes.c_int64(_TABLE.ctypes.data)
llvm.add_symbol(_TABLE_SYMBOL, ctypes.addressof(_table_address))
_slots_lock = threading.Lock()

# A runner's pointer array (int64): addresses, sizes and the run's step counter.
(P_DATA, P_SCALARS, P_KEPT_JAC, P_KEPT_XPOS, P_KEPT_XMAT, P_KEPT_BIAS, P_XPOS, P_XMAT,
 P_QPOS, P_QVEL, P_BIAS, P_CTRL, P_TARGET_POS, P_TARGET_QUAT, P_GAINS, P_PULL, P_LIMITS,
 P_TORQUE, P_PATH_POS, P_PATH_QUAT, P_NV, P_SITE, P_FIRST, P_ARM, P_GRIPPER, P_PATH_ROWS,
 P_PATH_NEXT, P_SIZE) = range(28)  # fmt: skip
# Its scalars (float64).
S_LAST_TIME, S_GRIP_TARGET, S_GRIP_CMD, S_GRIP_MAX_STEP, S_REG, S_TIME, S_SIZE = range(7)
_STATE_TIME = int(mujoco.mjtState.mjSTATE_TIME)

_jac_site = types.ExternalFunction(
    "mj_jacSite", types.void(types.int64, types.int64, types.int64, types.int64, types.int32)
)
_get_state = types.ExternalFunction(
    "mj_getState", types.void(types.int64, types.int64, types.int64, types.int32)
)


@intrinsic
def _table(typingctx):
    """The table's address, read from the symbol this module registers at import."""

    def codegen(context, builder, signature, args):
        symbol = builder.module.globals.get(_TABLE_SYMBOL)
        if symbol is None:  # one declaration per module, resolved when the code is loaded
            symbol = ir.GlobalVariable(builder.module, ir.IntType(64), _TABLE_SYMBOL)
            symbol.linkage = "external"
        return builder.load(symbol)

    return types.int64(), codegen


@intrinsic
def _ints(typingctx, address):
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.IntType(64).as_pointer())

    return types.CPointer(types.int64)(types.int64), codegen


@intrinsic
def _floats(typingctx, address):
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.DoubleType().as_pointer())

    return types.CPointer(types.float64)(types.int64), codegen


@njit(cache=True)
def _vector(address, n):
    return carray(_floats(address), n)


@njit(cache=True)
def _pointers_for(d):
    """The pointer array of the runner whose run is stepping ``d``, or an empty one."""
    table = carray(_ints(_table()), MAX_RUNNERS)
    for slot in range(MAX_RUNNERS):
        if table[slot] != 0:
            p = carray(_ints(table[slot]), P_SIZE)
            if p[P_DATA] == d:
                return p
    return carray(_ints(_table()), 0)


@njit(cache=True)
def _keep(m, d, p):
    """Copy the pose, Jacobian and bias forces the MjData holds now into the kept buffers."""
    nv, arm = p[P_NV], p[P_ARM]
    jac = p[P_KEPT_JAC]
    _jac_site(m, d, jac, jac + 3 * nv * 8, np.int32(p[P_SITE]))
    _vector(p[P_KEPT_XPOS], 3)[:] = _vector(p[P_XPOS], 3)
    _vector(p[P_KEPT_XMAT], 9)[:] = _vector(p[P_XMAT], 9)
    _vector(p[P_KEPT_BIAS], arm)[:] = _vector(p[P_BIAS], arm)


@njit(cache=True)
def _torques(p, s):
    """This step's target if a path runs, the law on the kept kinematics and the present joint
    state into ``ctrl`` and the controller's ``last_torque``, and the gripper's slew."""
    arm, nv = p[P_ARM], p[P_NV]
    row = p[P_PATH_NEXT]
    if row < p[P_PATH_ROWS]:  # a motion's target for this step, as its Python loop set it
        _vector(p[P_TARGET_POS], 3)[:] = _vector(p[P_PATH_POS] + 24 * row, 3)
        _vector(p[P_TARGET_QUAT], 4)[:] = _vector(p[P_PATH_QUAT] + 32 * row, 4)
        p[P_PATH_NEXT] = row + 1
    torque = _vector(p[P_TORQUE], arm)
    arm_torques(
        carray(_floats(p[P_KEPT_JAC]), (6, nv)), p[P_FIRST], _vector(p[P_KEPT_XPOS], 3),
        _vector(p[P_KEPT_XMAT], 9), _vector(p[P_TARGET_POS], 3), _vector(p[P_TARGET_QUAT], 4),
        _vector(p[P_QPOS], arm), _vector(p[P_QVEL], arm), _vector(p[P_KEPT_BIAS], arm),
        carray(_floats(p[P_GAINS]), (6, 12)), _vector(p[P_PULL], 2 + arm), s[S_REG],
        _vector(p[P_LIMITS], arm), torque,
    )  # fmt: skip
    ctrl = _vector(p[P_CTRL], p[P_GRIPPER] + 1)
    ctrl[:arm] = torque
    delta = s[S_GRIP_TARGET] - s[S_GRIP_CMD]
    if delta != 0.0:
        s[S_GRIP_CMD] += min(max(delta, -s[S_GRIP_MAX_STEP]), s[S_GRIP_MAX_STEP])
        ctrl[p[P_GRIPPER]] = s[S_GRIP_CMD]


@cfunc(types.void(types.int64, types.int64), cache=True)
def _control(m, d):
    p = _pointers_for(d)
    if len(p) == 0:
        return
    s = _vector(p[P_SCALARS], S_SIZE)
    _get_state(m, d, p[P_SCALARS] + 8 * S_TIME, np.int32(_STATE_TIME))
    if s[S_TIME] != s[S_LAST_TIME]:  # this step's first forward pass
        s[S_LAST_TIME] = s[S_TIME]
        _torques(p, s)
    _keep(m, d, p)


@cfunc(types.void(types.int64, types.int64), cache=True)
def _keep_kinematics(m, d):
    p = _pointers_for(d)
    if len(p) != 0:
        _keep(m, d, p)


_library = ctypes.CDLL(_LIBRARY)
_mjcb_control = ctypes.c_void_p.in_dll(_library, "mjcb_control")
_prime = _keep_kinematics.ctypes


def _install() -> None:
    if _mjcb_control.value != _control.address:
        _mjcb_control.value = _control.address


class StepRunner:
    """Runs ``mj_step`` over many steps with a controller's law in MuJoCo's callback.

    It reads the controller's own buffers (gains, target, posture, torque limits), so
    :class:`~pvp.sim.controller.CartesianImpedanceController`'s setters keep working; the
    gripper's set point is passed in and handed back per run.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        controller: CartesianImpedanceController,
        gripper: int,
    ) -> None:
        self.model, self.data = model, data
        law = controller.law_buffers(data)
        arm, nv = len(law.torque), model.nv
        if gripper != arm:
            raise SimulationError("the gripper's actuator must follow the arm's seven")
        self._scalars = np.zeros(S_SIZE)
        self._scalars[S_REG] = NULL_SPACE_REGULARISATION
        self._kept_jac = np.zeros((6, nv))
        self._kept = np.zeros(3 + 9 + arm)
        self._path: tuple[np.ndarray, np.ndarray] | None = None
        p = np.zeros(P_SIZE, dtype=np.int64)
        buffers = {
            P_SCALARS: self._scalars, P_KEPT_JAC: self._kept_jac, P_KEPT_XPOS: self._kept[:3],
            P_KEPT_XMAT: self._kept[3:12], P_KEPT_BIAS: self._kept[12:], P_XPOS: law.xpos,
            P_XMAT: law.xmat, P_QPOS: law.qpos, P_QVEL: law.qvel, P_BIAS: law.bias,
            P_CTRL: data.ctrl, P_TARGET_POS: law.target_pos, P_TARGET_QUAT: law.target_quat,
            P_GAINS: law.gains, P_PULL: law.pull_gains, P_LIMITS: law.limits,
            P_TORQUE: law.torque,
        }  # fmt: skip
        for field, array in buffers.items():
            if not array.flags.c_contiguous or array.dtype != np.float64:
                raise SimulationError("the controller's buffers must be contiguous float64")
            p[field] = array.ctypes.data
        p[P_NV], p[P_SITE], p[P_FIRST], p[P_ARM] = nv, law.site_id, law.first_dof, arm
        p[P_GRIPPER] = gripper
        self._buffers = buffers  # the addresses above stay valid while these live
        self._pointers = p
        self._addresses = (model._address, data._address)
        self.slot = _claim(p)  # the index of this runner's pointers in the callback's table
        weakref.finalize(self, _release, self.slot, p)  # p lives until its slot is empty
        _install()

    def follow(self, positions: np.ndarray, quats: np.ndarray) -> None:
        """Give the next ``len(positions)`` steps their targets, a row each, until
        :meth:`stop_following`: positions (S, 3), unit quaternions (S, 4), w first."""
        positions = np.ascontiguousarray(positions, dtype=float)
        quats = np.ascontiguousarray(quats, dtype=float)
        if positions.ndim != 2 or positions.shape[1] != 3 or quats.shape != (len(positions), 4):
            raise ArrayError(
                f"a path needs positions (S, 3) and quaternions (S, 4); got {positions.shape} "
                f"and {quats.shape}"
            )
        self._path = (positions, quats)  # the callback reads them by address
        p = self._pointers
        p[P_PATH_POS], p[P_PATH_QUAT] = positions.ctypes.data, quats.ctypes.data
        p[P_PATH_ROWS], p[P_PATH_NEXT] = len(positions), 0

    def stop_following(self) -> None:
        """Later steps keep the target where the path left it."""
        p = self._pointers
        p[P_PATH_ROWS] = p[P_PATH_NEXT] = 0
        self._path = None

    @property
    def gripper_cmd(self) -> float:
        """The gripper's set point where the last run left it (also after a run that raised)."""
        return float(self._scalars[S_GRIP_CMD])

    def run(self, steps: int, gripper_target: float, gripper_cmd: float, max_step: float) -> None:
        """Step ``steps`` times, the gripper's set point slewing from ``gripper_cmd`` toward
        ``gripper_target`` by at most ``max_step`` a step."""
        p, s = self._pointers, self._scalars
        s[S_LAST_TIME] = math.nan
        s[S_GRIP_TARGET], s[S_GRIP_CMD], s[S_GRIP_MAX_STEP] = gripper_target, gripper_cmd, max_step
        p[P_DATA] = self._addresses[1]
        try:
            _install()
            _prime(*self._addresses)
            mujoco.mj_step(self.model, self.data, steps)
        finally:
            p[P_DATA] = 0


def _claim(pointers: np.ndarray) -> int:
    for attempt in range(2):
        with _slots_lock:
            free = np.flatnonzero(_TABLE == 0)
            if len(free):
                slot = int(free[0])
                _TABLE[slot] = pointers.ctypes.data
                return slot
        if attempt == 0:
            gc.collect()  # robots no longer referenced give their slots back
    raise SimulationError(f"more than {MAX_RUNNERS} simulated robots alive at once; drop some")


def _release(slot: int, pointers: np.ndarray) -> None:
    with _slots_lock:
        _TABLE[slot] = 0
