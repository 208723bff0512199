# The paper's experimental USV (Table II, Section 4) with the propeller limit of its
# simulation example (Section 4.1: 2.2 N per propeller, forward and reverse).
name: paper_usv
model:            # Eq. 26 coefficients, SI units (Table II)
  m11: 1.956
  m22: 2.405
  m33: 0.043
  d1: 2.436
  d2: 12.992
  d3: 0.0564
  alpha1: 1.510
  alpha2: 1.747
  alpha3: 1.592
propeller_separation_m: 0.07   # B
hull:
  length_m: 0.45
  beam_m: 0.20
  mass_kg: 1.614
thrusters:
  max_forward_n: 2.2
  max_reverse_n: 2.2
  time_constant_s: 0.0
  curve:            # normalised command -> force (N); linear here
    - [-1.0, -2.2]
    - [0.0, 0.0]
    - [1.0, 2.2]
