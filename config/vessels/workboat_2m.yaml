# A larger vessel of the project's own (not from the paper): a 2 m, 80 kg twin-thruster survey
# workboat. Coefficients chosen by scaling the paper's USV to its size (added mass of about 5 %
# in surge and 30 % in sway, yaw inertia of the hull box plus 30 %), for a top speed near 2.5 m/s
# and a peak yaw rate near 0.8 rad/s; they are plausible, not identified from a real hull.
name: workboat_2m
model:
  m11: 84.0
  m22: 103.0
  m33: 42.0
  d1: 50.0
  d2: 270.0
  d3: 90.0
  alpha1: 1.5
  alpha2: 1.7
  alpha3: 1.6
propeller_separation_m: 0.8
hull:
  length_m: 2.0
  beam_m: 0.9
  mass_kg: 80.0
thrusters:
  max_forward_n: 100.0
  max_reverse_n: 60.0
  time_constant_s: 0.1
