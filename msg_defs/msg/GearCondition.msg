# The condition of one gear of one mesh over one window of whole revolutions of that gear
# (gear_dynamics condition_monitor; definitions in docs/condition.md). Units SI.

# Values of `level` (diagnostic_msgs/DiagnosticStatus's OK, WARN, ERROR).
uint8 LEVEL_OK=0
uint8 LEVEL_WARN=1
uint8 LEVEL_ERROR=2

std_msgs/Header header        # stamp: time of the window's first sample
string model_name             # model of the monitored stream (MeshStateBlock.model_name)
string mesh_name
string gear                   # "pinion" or "gear": whose revolutions were averaged
uint32 teeth                  # its tooth count
int64 first_revolution        # revolution k of the window's start (tooth phase 2 pi teeth k)
uint32 revolutions            # revolutions averaged
float64 window_duration       # s
float64 speed                 # mean speed of the gear over the window, rad/s
int32 speed_band              # floor(log(speed) / log(band ratio)): baselines are per band
bool baseline_ready           # false while the band's baseline is being learned (level OK)
bool model_residual           # the model-based indicators were computed (a healthy model stream was there)
uint8 level                   # one of LEVEL_*: the worst of the alarm indicators
string worst_indicator        # the alarm indicator with the highest score
int32 suspected_tooth         # 0 .. teeth-1: the tooth holding the most residual energy
float64 peak_tooth_phase      # rad: where the residual peaks in the revolution (2 pi teeth i / n)
string[] indicator_names      # fm4, na4, ... (docs/condition.md)
float64[] indicator_values    # each indicator's value
float64[] indicator_scores    # (value - baseline mean) / spread; NaN while learning
