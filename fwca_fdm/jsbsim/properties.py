"""Catalogue of every JSBSim property name used from Python.

All property strings live here and nowhere else in the Python code, so a
renamed or misspelt property is fixed in one place.  Units follow JSBSim's
suffixes (``-ft``, ``-fps``, ``-rad``, ``-norm``); ``fwca/ap/*`` properties
belong to ``aircraft/fwca_uav/Systems/fwca_autopilot.xml`` and are SI.
"""
from __future__ import annotations

# --- initial conditions -------------------------------------------------
IC_LAT_GEOD_DEG = "ic/lat-geod-deg"
IC_LONG_GC_DEG = "ic/long-gc-deg"
IC_H_SL_FT = "ic/h-sl-ft"
IC_VT_FPS = "ic/vt-fps"
IC_PSI_TRUE_DEG = "ic/psi-true-deg"
IC_GAMMA_DEG = "ic/gamma-deg"
IC_PHI_DEG = "ic/phi-deg"

# --- simulation ---------------------------------------------------------
SIM_RANDOMSEED = "simulation/randomseed"

# --- position / attitude / velocities -----------------------------------
POS_LAT_GEOD_RAD = "position/lat-geod-rad"
POS_LONG_GC_RAD = "position/long-gc-rad"
POS_GEOD_ALT_FT = "position/geod-alt-ft"
POS_H_SL_M = "position/h-sl-meters"
ATT_PHI_RAD = "attitude/phi-rad"
ATT_THETA_RAD = "attitude/theta-rad"
ATT_PSI_RAD = "attitude/psi-rad"
VEL_V_NORTH_FPS = "velocities/v-north-fps"
VEL_V_EAST_FPS = "velocities/v-east-fps"
VEL_V_DOWN_FPS = "velocities/v-down-fps"
VEL_VT_FPS = "velocities/vt-fps"
VEL_VG_FPS = "velocities/vg-fps"
VEL_PSIDOT_RPS = "velocities/psidot-rad_sec"
VEL_P_RPS = "velocities/p-rad_sec"
VEL_Q_RPS = "velocities/q-rad_sec"
VEL_R_RPS = "velocities/r-rad_sec"
AERO_ALPHA_RAD = "aero/alpha-rad"
AERO_BETA_RAD = "aero/beta-rad"
FORCES_LOAD_FACTOR = "forces/load-factor"

# --- controls -----------------------------------------------------------
FCS_THROTTLE_CMD = "fcs/throttle-cmd-norm[0]"
FCS_ELEVATOR_CMD = "fcs/elevator-cmd-norm"
FCS_AILERON_CMD = "fcs/aileron-cmd-norm"
FCS_RUDDER_CMD = "fcs/rudder-cmd-norm"
FCS_PITCH_TRIM_CMD = "fcs/pitch-trim-cmd-norm"
FCS_THROTTLE_POS = "fcs/throttle-pos-norm[0]"
FCS_ELEVATOR_POS = "fcs/elevator-pos-norm"
FCS_AILERON_POS = "fcs/left-aileron-pos-norm"
FCS_RUDDER_POS = "fcs/rudder-pos-norm"
PROP_THRUST_LBS = "propulsion/engine[0]/thrust-lbs"
PROP_RPM = "propulsion/engine[0]/propeller-rpm"
PROP_ADVANCE_RATIO = "propulsion/engine[0]/advance-ratio"
FCS_ELEVATOR_ACTUATOR = "fcs/elevator-actuator"
FCS_THROTTLE_ACTUATOR = "fcs/throttle-actuator"

# --- fwca sensors (fwca_sensors.xml): what the autopilot sees -------------
SENSE_PHI_RAD = "fwca/sense/phi-rad"
SENSE_VT_FPS = "fwca/sense/vt-fps"
SENSE_H_SL_M = "fwca/sense/h-sl-meters"

# --- wind and turbulence ------------------------------------------------
WIND_NORTH_FPS = "atmosphere/wind-north-fps"
WIND_EAST_FPS = "atmosphere/wind-east-fps"
WIND_DOWN_FPS = "atmosphere/wind-down-fps"
TURB_TYPE = "atmosphere/turb-type"
TURB_MILSPEC_WIND20_FPS = "atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"
TURB_MILSPEC_SEVERITY = "atmosphere/turbulence/milspec/severity"
#: ``atmosphere/turb-type`` codes (JSBSim FGWinds::tType).
TURB_TYPE_NONE = 0
TURB_TYPE_MILSPEC = 3
TURB_TYPE_TUSTIN = 4

# --- fwca autopilot system (fwca_autopilot.xml) ----------------------------
AP_ENABLE = "fwca/ap/enable"
AP_PSI_DOT_CMD_RPS = "fwca/ap/psi-dot-cmd-rps"
AP_ALTITUDE_REF_M = "fwca/ap/altitude-ref-m"
AP_SPEED_REF_MPS = "fwca/ap/speed-ref-mps"
AP_TRIM_THROTTLE = "fwca/ap/trim/throttle-norm"
AP_TRIM_ELEVATOR = "fwca/ap/trim/elevator-norm"
AP_TRIM_AILERON = "fwca/ap/trim/aileron-norm"
AP_TRIM_RUDDER = "fwca/ap/trim/rudder-norm"
AP_TRIM_THETA_RAD = "fwca/ap/trim/theta-rad"
AP_PHI_CMD_RAD = "fwca/ap/phi-cmd-rad"
AP_DTHETA_CMD_RAD = "fwca/ap/dtheta-cmd-rad"

#: AutopilotGains field name -> gain property in fwca_autopilot.xml.
AP_GAIN_PROPS: dict[str, str] = {
    "phi_max_rad": "fwca/ap/gain/phi-max-rad",
    "turn_ki_rad_per_rad": "fwca/ap/gain/turn-ki",
    "turn_int_max_rad": "fwca/ap/gain/turn-int-max-rad",
    "turn_int_gate_rad": "fwca/ap/gain/turn-int-gate-rad",
    "roll_kphi_per_rad": "fwca/ap/gain/roll-kphi",
    "roll_kp_per_rps": "fwca/ap/gain/roll-kp",
    "alt_kp_rad_per_m": "fwca/ap/gain/alt-kp",
    "alt_ki_rad_per_m_s": "fwca/ap/gain/alt-ki",
    "alt_kd_rad_per_mps": "fwca/ap/gain/alt-kd",
    "theta_max_rad": "fwca/ap/gain/theta-max-rad",
    "alt_int_max_rad": "fwca/ap/gain/alt-int-max-rad",
    "pitch_kth_per_rad": "fwca/ap/gain/pitch-kth",
    "pitch_kq_per_rps": "fwca/ap/gain/pitch-kq",
    "pitch_kff_norm": "fwca/ap/gain/pitch-kff",
    "speed_kp_per_mps": "fwca/ap/gain/speed-kp",
    "speed_ki_per_m": "fwca/ap/gain/speed-ki",
    "speed_kff_norm": "fwca/ap/gain/speed-kff",
    "yaw_kbeta_per_rad": "fwca/ap/gain/yaw-kbeta",
    "yaw_kibeta_per_rad_s": "fwca/ap/gain/yaw-kibeta",
    "yaw_kr_per_rps": "fwca/ap/gain/yaw-kr",
    "yaw_kari_norm": "fwca/ap/gain/yaw-kari",
}

# --- XML fragments used when augmenting a stock model ---------------------
#: Name of the autopilot system file (without .xml), as <system file=...>.
AP_SYSTEM_FILE = "fwca_autopilot"
