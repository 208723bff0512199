"""Ranges used by several sections, with the reason for each bound."""

#: positions in the local NED frame (m): 100 km, far beyond a small vessel's mission, and still
#: inside the int32 degE7 fields of GLOBAL_POSITION_INT / AIS_VESSEL from any home below 80°
FAR_M = "[-1e5, 1e5]"
#: velocities of targets, obstacles and currents (m/s)
SPEED_MPS = "[-20, 20]"
#: times within a run (s): one day
DURATION_S = "[0, 86400]"
#: headings and orientations (deg)
HEADING_DEG = "[-360, 360]"
#: telemetry and sensor rates (Hz); 0 switches a stream off
RATE_HZ = "[0, 1000]"
