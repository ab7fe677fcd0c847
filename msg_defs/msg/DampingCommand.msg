# A block of N time-delayed feedback (active damping) commands for one mesh, one per
# sample of the MeshStateBlock stream they were computed from (delay_controller):
#   command[k] = limit(displacement_term[k] + velocity_term[k]), where
#   displacement_term[k] = displacement_gain * s(t_k - displacement_delay)
#   velocity_term[k]     = velocity_gain     * s'(t_k - velocity_delay)
# with s the (optionally high-passed) DTE and t_k = header.stamp + k * sample_period.
# Command k is meant to act from t_k + transport (the receiver's actuation delay) on;
# the latest sample, command[N-1], is what a slow actuator (a CAN frame) holds.
# Published on /gear/damping_cmd. Units are SI (REP 103).

# Values of `unit`: the physical quantity the command stands for.
uint8 UNIT_FORCE=1            # force along the line of action, N
uint8 UNIT_TORQUE=2           # torque on the actuated shaft, N*m

std_msgs/Header header        # stamp: time t_0 of command sample k = 0 (the time of the state sample it was computed for); frame_id: unused, may be empty
float64 sample_period         # time between consecutive command samples, s (> 0; equals the state stream's)
uint64 first_sample_index     # MeshStateBlock sample index that command sample k = 0 belongs to
string mesh_name              # mesh the command acts on (MeshStateBlock.mesh_name)
bool enabled                  # false: the controller is off and every command is 0; an actuator must not act
bool saturated                # true: at least one sample of the block was clipped by command_limit or rate_limit

uint8 unit                    # one of UNIT_*
float64 command_limit         # saturation limit |command| <= command_limit, in `unit`; inf = no limit
float64 rate_limit            # slew-rate limit |d command / dt| <= rate_limit, in `unit` per s; inf = no limit

float64[] command             # command per sample, in `unit` (N or N*m), after saturation and rate limit
float64[] displacement_term   # displacement feedback part of the unlimited command per sample, in `unit`
float64[] velocity_term       # velocity feedback part of the unlimited command per sample, in `unit`

float64 displacement_gain     # gain on delayed DTE, `unit` per m (N/m or N*m/m)
float64 velocity_gain         # gain on delayed DTE rate, `unit` per (m/s) (N*s/m or N*m*s/m)
float64 displacement_delay    # delay of the displacement feedback, s (>= 0, a whole number of samples)
float64 velocity_delay        # delay of the velocity feedback, s (>= 0, a whole number of samples)
