# The paper's USV as run in its pool experiment (Section 4.2): surge force saturates at
# 0.59 N and yaw moment at 0.042 N m (0.6 N per propeller over B = 0.07 m).
name: paper_usv_pool
model:
  m11: 1.956
  m22: 2.405
  m33: 0.043
  d1: 2.436
  d2: 12.992
  d3: 0.0564
  alpha1: 1.510
  alpha2: 1.747
  alpha3: 1.592
propeller_separation_m: 0.07
hull:
  length_m: 0.45
  beam_m: 0.20
  mass_kg: 1.614
thrusters:
  max_forward_n: 0.6
  max_reverse_n: 0.6
limits:
  max_surge_force_n: 0.59
  max_yaw_moment_nm: 0.042
