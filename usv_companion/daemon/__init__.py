"""The companion daemon: MAVLink in, Pilot at the feedback rate, thruster commands out."""
