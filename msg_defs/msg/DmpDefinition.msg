# The discrete DMP an executor integrates (Ijspeert et al. 2013 form; paper eq. 21).
# One DMP per degree of freedom, all sharing one canonical system and one set of basis functions.
#
# Field order: every float64[] starts 4 bytes past an 8-byte boundary (msg_defs/README.md, "Byte layout").

float64 duration         # movement duration [s]
float64 dt               # integration time step [s]; the roll-out has round(duration / dt) + 1 steps
float64 alpha_z          # spring constant of the transformation system
float64 beta_z           # damping constant (critical damping: alpha_z / 4)
float64 alpha_x          # decay rate of the canonical system
float64 tau              # time constant [s]

uint32 n_dofs            # number of degrees of freedom (joints)
float64[] start          # y0 per DOF [rad or task units], length n_dofs
uint32 n_bases           # basis functions per DOF
float64[] goal           # g per DOF, length n_dofs
bool amplitude_scaling   # false: s = 1 for every DOF
float64[] fit_amplitude  # g_fit - y0_fit of the demonstration theta was fitted to, length n_dofs; sets
                         # the forcing term's amplitude factor s = (g - y0) / fit_amplitude (NaN: s = 1)
