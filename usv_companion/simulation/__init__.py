"""The simulated world, shared by the offline `simulate` and the MAVLink SITL (`sitl/`).

Layering: core <- simulation <- sitl. This package builds on the core (the model equations and
geometry) and on the scenario description; nothing in it imports `sitl`.

- `plant`: the vessel's truth, Eq. 26 integrated by RK4 with propeller lag and current;
- `truth`: the exact hull-versus-ellipse test and the ground-truth recorder;
- `offline`: the Pilot against the plant in one process (`usv-companion simulate`).
"""
