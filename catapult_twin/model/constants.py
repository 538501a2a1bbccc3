"""Named physical and model constants, each with its source.

"docs/model.md" is the project's model reference; "paper" is Khrulev 2023, *Advanced UAV* 3(1) 10-24.
All values SI.
"""

import math

#: Standard gravity, m/s^2 (CGPM 1901; the paper writes g).
GRAVITY = 9.80665

#: Specific gas constant of air, J/(kg K) (paper §3.1.3, docs/model.md §2).
GAS_CONSTANT = 287.3

#: Adiabatic index of air, - (paper eq. 26, docs/model.md §2).
ADIABATIC_INDEX = 1.4

#: Dynamic viscosity of air, Pa s (docs/model.md §5).
AIR_VISCOSITY = 1.81e-5

#: Local resistance xi' of the gap entry, - (paper eq. 32, docs/model.md §5).
XI_PRIME = 0.5

#: Labyrinth coefficient fits a0 = 0.87 (1 - exp(-0.047 s_bar)), b0 = 0.60 (1 - exp(-0.0347 s_bar)) (paper §3.1.3).
LABYRINTH_A0 = (0.87, 0.047)
LABYRINTH_B0 = (0.60, 0.0347)

#: Reynolds number below which the gap friction factor is laminar 64/Re (docs/model.md §5).
TURBULENT_REYNOLDS = 4000.0

#: Critical (choking) pressure ratio p/p0 = ((k+1)/2)^(k/(k-1)) = 1.893 for k = 1.4 (docs/model.md §5).
CRITICAL_PRESSURE_RATIO = ((ADIABATIC_INDEX + 1.0) / 2.0) ** (ADIABATIC_INDEX / (ADIABATIC_INDEX - 1.0))

#: Static propeller thrust coefficient C_T0, - (paper §3.1.2 after eq. 16, docs/model.md §6).
THRUST_COEFFICIENT_STATIC = 0.1

#: Propeller power coefficient C_n, - (paper after eq. 19, docs/model.md §6).
POWER_COEFFICIENT = 0.045

#: Advance ratio of zero thrust J0, - (docs/model.md eq. 6.4: the paper's factor 75 in eq. 21 is 60 / J0).
ZERO_THRUST_ADVANCE_RATIO = 0.8

#: Velocity scale of the smoothed friction sign tanh(v / eps), m/s (docs/model.md eq. 7.5: the paper's eq. 7 has no sign on friction).
FRICTION_SIGN_VELOCITY = 0.01

#: Reference UAV of the paper: 3.8 m^2 wing at 50 kg; area scales with mass when not given (docs/model.md §2).
REFERENCE_WING_AREA = 3.8
REFERENCE_UAV_MASS = 50.0

#: Settling criterion: |v| below this, m/s (docs/model.md §9).
SETTLE_SPEED = 0.05
#: Settling criterion: |a| below this, m/s^2 (docs/model.md §9).
SETTLE_ACCEL = 0.5
#: Settling criterion: both held for this long, s (docs/model.md §9).
SETTLE_WINDOW = 0.1

#: Largest lambda*h taken per RK4 substep on the stiff friction mode; RK4's real-axis stability
#: limit is 2.785, this keeps a margin (docs/model.md §12: substeps allowed).
RK4_STIFFNESS_LIMIT = 2.5

HALF_PI = 0.5 * math.pi
