"""The kernel interface: the named layout of every packed array the compiled kernel reads or writes.

This module is the one place that defines which slot of ``fpar``, ``ipar``, ``status``, ``spar``,
the scratch ``tmp`` and the per-row arm record holds what. :mod:`lmorph.physics.simulation` fills
the arrays by these names, :mod:`lmorph.physics.kernel` reads them by these names (module-level
integers are compile-time constants in Numba), and :mod:`lmorph.physics.reference` decodes the
kernel's record and status by them. Nothing else indexes these arrays by number.

Numba's on-disk cache does not notice a change here (it keys on the kernel's own source file), so
``kernel.py`` asserts :data:`FINGERPRINT` at import: after editing this file, update the value
there (the assertion message shows it), which also invalidates the cached machine code.
"""

from __future__ import annotations

import zlib

# ---- fpar: float64 parameters of one run (NF values)
DT = 0  # the step dt, s (each substep is dt / substeps)
L1 = 1  # link lengths
L2 = 2
SHOULDER_X = 3
SHOULDER_Y = 4
A1 = 5  # link 1 inertia about the shoulder, input masses included
A2 = 6  # link 2 inertia about the elbow, input masses included
M2 = 7  # link 2 total mass
S1X = 8  # first moments of mass of the links, in each link's frame
S1Y = 9
S2X = 10
S2Y = 11
GAIN1 = 12  # proportional motor gains
GAIN2 = 13
TORQUE1 = 14  # torque limits
TORQUE2 = 15
GRAVITY_X = 16
GRAVITY_Y = 17
LO1 = 18  # joint limits, rad (±inf when none)
HI1 = 19
LO2 = 20
HI2 = 21
SENSOR_NOISE = 22  # sigma of the noise on the lengths the readout sees
MOTOR = 23  # 0 ideal velocity motor, 1 proportional motor with the gains
SAFETY = 24  # adaptive: each substep is at most SAFETY times the stability bound
REACH = 25  # the largest distance of an input from its segment's joint
INPUT_LOAD = 26  # the largest ED of a spring between an input and a free mass (0: none)
NF = 27

# ---- ipar: int64 parameters of one run (NI values)
STEPS = 0
SUBSTEPS = 1  # semi-implicit: substeps per step; adaptive: the fewest substeps per step
RECORD_EVERY = 2
HAS_ARM = 3
DYNAMIC = 4
RECORD_POSITIONS = 5
VPRE_STRIDE = 6  # row stride of the v_pre table (0: one row for every step)
LAM_STRIDE = 7  # row stride of the lam table
INTEGRATOR = 8  # SEMI_IMPLICIT or ADAPTIVE
MAX_SUBSTEPS = 9  # adaptive: the cap
NI = 10

# integrator codes (ipar[INTEGRATOR]) and the names PhysicsConfig.integrator uses for them
SEMI_IMPLICIT = 0
ADAPTIVE = 1
INTEGRATORS = {"semi-implicit": SEMI_IMPLICIT, "adaptive": ADAPTIVE}

# ---- status: float64 (NS values), written by the kernel
CODE = 0  # one of the codes below
STEP = 1  # the step in which the run stopped
SPRING = 2  # the offending spring (-1: none)
SUBSTEP = 3  # the substep within that step
VALUE = 4  # the offending length (NONFINITE, RUNAWAY) or the substeps asked for (BOUND)
NSUB = 5  # the substeps of the step in which the run stopped
SUBSTEPS_TOTAL = 6  # substeps taken over the whole run
SUBSTEPS_MAX = 7  # the most substeps any step took
SPEED = 8  # BOUND: the relative speed along the binding spring, length/s
ROWS = 9  # a stopped run: the recorded rows whose state passed the checks
NS = 10

# status codes (status[CODE])
OK = 0
NONFINITE = 1  # a spring length is NaN or infinite
RUNAWAY = 2  # a spring is longer than its largest allowed length
ARM_NONFINITE = 3  # the arm's angles or joint velocities are not finite
BOUND = 4  # adaptive: the stability bound asks for more than MAX_SUBSTEPS substeps

# ---- spar: float64 (NSPAR, springs), the spring parameters
REST = 0  # rest length
K1 = 1
K3 = 2
D1 = 3
D3 = 4
MAXLEN = 5  # the largest length before the run counts as a runaway
WA = 6  # stability bound: the spring's weight in end a's Gershgorin row (0 unless a is free)
WB = 7  # the same for end b
# the quick stability test's coefficients at the longest allowed substep H = dt/(substeps·SAFETY),
# times D, the larger weighted degree (sum of its springs' weights) of the spring's free ends:
# load e = E0 + EK·Δ² + ED·v² = ((k1 + 3·k3·Δ²)·H² + (d1 + 3·d3·v²)·2H)·D
E0 = 8  # (k1·H² + d1·2H)·D
EK = 9  # 3·k3·H²·D
ED = 10  # 3·d3·2H·D
NSPAR = 11

# ---- tmp: float64 (NTMP, springs) scratch of the spring passes
TMP_X = 0  # end differences (gather), then the force components
TMP_Y = 1
TMP_VX = 2  # velocity differences
TMP_VY = 3
TMP_V = 4  # adaptive, the exact bound: each spring's rate of change of length, length/s
NTMP = 5

# ---- isp: uint32 (2, m) and ispw: float64 (1, m), the springs between an input and a free mass
ISP_SPRING = 0  # spring index
ISP_SLOT = 1  # the input end's slot (position in the input arrays)
ISPW_SIGN = 0  # +1 if the input is end b, -1 if it is end a (the sign of its velocity in v)
NISPW = 1

# ---- the per-row arm record (rows, ARM_COLS)
EFFECTOR_X = 0
EFFECTOR_Y = 1
ANGLE1 = 2
ANGLE2 = 3
OMEGA1 = 4
OMEGA2 = 5
COMMAND1 = 6
COMMAND2 = 7
TORQUE_1 = 8  # dynamic arm: mean motor torque over the step after the row
TORQUE_2 = 9
ARM_COLS = 10
# (the substeps of the step after each row go to their own int64 record, rec_sub (rows,))


def _fingerprint() -> int:
    items = sorted((k, v) for k, v in globals().items() if k.isupper() and isinstance(v, int))
    return zlib.crc32(repr(items).encode())


FINGERPRINT = _fingerprint()
