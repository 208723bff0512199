"""Identification of the vessel model (paper Eq. 26) from logs of the user's own boat.

- `excitation`: the manoeuvre program the daemon flies open-loop inside a geofence;
- `plan`: design of a program for a vessel and a fence, written as a mission file;
- `readers`: the daemon's tlog and decision log, the SITL's truth file, as a `FlightLog`;
- `smoothing`, `fit`: body velocities from noisy poses and the fit of the coefficients,
  with confidence intervals and identifiability checks;
- `report`: the fitted vessel file, a markdown report and (matplotlib, imported lazily) plots.

See docs/identify.md.
"""
