# A 2.5 m aluminium workboat with two electric outboards 1.1 m apart (an example of a larger
# vessel than the paper's, with coefficients of its own; not a measured boat). Dry mass 160 kg;
# m11 and m22 include added mass. About 2 m/s flat out, 0.7 rad/s turning on the spot.
name: workboat_2m5
model:            # Eq. 26 coefficients, SI units
  m11: 180.0
  m22: 260.0
  m33: 95.0
  d1: 70.0
  d2: 900.0
  d3: 160.0
  alpha1: 1.8
  alpha2: 1.6
  alpha3: 1.4
propeller_separation_m: 1.1   # B
hull:
  length_m: 2.5
  beam_m: 1.3
  mass_kg: 160.0
thrusters:
  max_forward_n: 120.0
  max_reverse_n: 60.0
  time_constant_s: 0.25
  curve:            # normalised command -> force (N): weaker in reverse, as outboards are
    - [-1.0, -60.0]
    - [-0.1, -3.0]
    - [0.0, 0.0]
    - [0.1, 4.0]
    - [0.5, 50.0]
    - [1.0, 120.0]
