"""Named physical and model constants, each with its source.

"spec" is `shared/spec/model.md`; "paper" is Khrulev 2023, *Advanced UAV* 3(1) 10-24.
All values SI.
"""

import math

#: Standard gravity, m/s^2 (CGPM 1901; the paper writes g).
GRAVITY = 9.80665

#: Specific gas constant of air, J/(kg K) (paper §3.1.3, spec §9).
GAS_CONSTANT = 287.3

#: Adiabatic index of air, - (paper eq. 26, spec §9).
ADIABATIC_INDEX = 1.4

#: Dynamic viscosity of air, Pa s (spec §5).
AIR_VISCOSITY = 1.81e-5

#: Local resistance xi' of the gap entry, - (paper eq. 32, spec §5).
XI_PRIME = 0.5

#: Labyrinth coefficient fits a0 = 0.87 (1 - exp(-0.047 s_bar)), b0 = 0.60 (1 - exp(-0.0347 s_bar)) (paper §3.1.3).
LABYRINTH_A0 = (0.87, 0.047)
LABYRINTH_B0 = (0.60, 0.0347)

#: Reynolds number below which the gap friction factor is laminar 64/Re (spec §5).
TURBULENT_REYNOLDS = 4000.0

#: Critical (choking) pressure ratio p/p0 = ((k+1)/2)^(k/(k-1)) = 1.893 for k = 1.4 (spec §5).
CRITICAL_PRESSURE_RATIO = ((ADIABATIC_INDEX + 1.0) / 2.0) ** (ADIABATIC_INDEX / (ADIABATIC_INDEX - 1.0))

#: Static propeller thrust coefficient C_T0, - (paper §3.1.2 after eq. 16, spec §6).
THRUST_COEFFICIENT_STATIC = 0.1

#: Propeller power coefficient C_n, - (paper after eq. 19, spec §6).
POWER_COEFFICIENT = 0.045

#: Advance ratio of zero thrust J0, - (spec §6: the paper's factor 75 in eq. 21 is 60 / J0).
ZERO_THRUST_ADVANCE_RATIO = 0.8

#: Velocity scale of the smoothed friction sign tanh(v / eps), m/s (spec §6 erratum of eq. 7).
FRICTION_SIGN_VELOCITY = 0.01

#: Reference UAV of the paper: 3.8 m^2 wing at 50 kg; area scales with mass when not given (spec §9).
REFERENCE_WING_AREA = 3.8
REFERENCE_UAV_MASS = 50.0

#: Settling criterion: |v| below this, m/s (spec §8).
SETTLE_SPEED = 0.05
#: Settling criterion: |a| below this, m/s^2 (spec §8).
SETTLE_ACCEL = 0.5
#: Settling criterion: both held for this long, s (spec §8).
SETTLE_WINDOW = 0.1

#: Largest lambda*h taken per RK4 substep on the stiff friction mode; RK4's real-axis stability
#: limit is 2.785, this keeps a margin (spec §11: substeps allowed).
RK4_STIFFNESS_LIMIT = 2.5

HALF_PI = 0.5 * math.pi
