"""The pure core: geometry, ramps, ODE fields, planner, vessel model, controller, estimator.

No I/O, no clocks, no globals. Frame: local NED (x north, y east, yaw clockwise from north,
body x forward, body y to starboard). The paper's equations hold unchanged in this frame.
"""
