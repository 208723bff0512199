<?xml version="1.0"?>
<!-- usv-companion MAVLink dialect: the standard common set plus the messages this project
     needs and no standard message carries. Message ids 44000-44999 (used by no dialect in
     mavlink's all.xml). Regenerate the Python module with
     `python -m usv_companion.mavlink.generate` (a test checks it matches byte for byte). -->
<mavlink>
  <include>common.xml</include>
  <version>3</version>
  <dialect>0</dialect>
  <enums>
    <enum name="USV_ELLIPSE_FLAGS" bitmask="true">
      <description>Validity and lifecycle flags of a USV_ELLIPSE_OBSTACLE report.</description>
      <entry value="1" name="USV_ELLIPSE_FLAGS_VELOCITY_VALID">
        <description>vn and ve are valid.</description>
      </entry>
      <entry value="2" name="USV_ELLIPSE_FLAGS_TURN_RATE_VALID">
        <description>turn_rate is valid.</description>
      </entry>
      <entry value="4" name="USV_ELLIPSE_FLAGS_STATIC">
        <description>The obstacle is known not to move (velocity and turn rate are zero by definition).</description>
      </entry>
      <entry value="8" name="USV_ELLIPSE_FLAGS_REMOVED">
        <description>The obstacle with this id no longer exists; the receiver drops it.</description>
      </entry>
      <entry value="16" name="USV_ELLIPSE_FLAGS_SIMULATED">
        <description>The report comes from a simulator's ground truth, not from a sensor.</description>
      </entry>
    </enum>
    <enum name="USV_THRUST_FLAGS" bitmask="true">
      <description>Flags of a USV_EXACT_THRUST command.</description>
      <entry value="1" name="USV_THRUST_FLAGS_STOP">
        <description>Stop both propellers now; port_n and starboard_n are ignored.</description>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="44000" name="USV_ELLIPSE_OBSTACLE">
      <description>An obstacle enclosed by an ellipse in local NED: centre, semi-axes, orientation of the semi-major axis, the centre's velocity and the turn rate of the ellipse. One message per obstacle; ids are stable across reports.</description>
      <field type="uint64_t" name="time_usec" units="us">Timestamp of the observation (time since system boot of the sender's vehicle clock).</field>
      <field type="uint16_t" name="id">Obstacle id, unique and stable.</field>
      <field type="uint8_t" name="frame" enum="MAV_FRAME">Frame of north/east/vn/ve: MAV_FRAME_LOCAL_NED (1).</field>
      <field type="uint8_t" name="flags" enum="USV_ELLIPSE_FLAGS" display="bitmask">Validity and lifecycle flags.</field>
      <field type="float" name="north" units="m">Centre, north (local NED x).</field>
      <field type="float" name="east" units="m">Centre, east (local NED y).</field>
      <field type="float" name="semi_major" units="m">Semi-major axis a (a &gt;= b &gt; 0).</field>
      <field type="float" name="semi_minor" units="m">Semi-minor axis b.</field>
      <field type="float" name="orientation" units="rad">Angle of the semi-major axis from north toward east.</field>
      <field type="float" name="vn" units="m/s">Velocity of the centre, north.</field>
      <field type="float" name="ve" units="m/s">Velocity of the centre, east.</field>
      <field type="float" name="turn_rate" units="rad/s">Rate of change of orientation (positive from north toward east).</field>
    </message>
    <message id="44001" name="USV_EXACT_THRUST">
      <description>Propeller force demand in newtons for a two-propeller vessel (positive pushes the boat forward). The simulator's exact actuator path: it bypasses the RC mixer and holds for RC_OVERRIDE_TIME seconds like an RC override.</description>
      <field type="uint64_t" name="time_usec" units="us">Sender's timestamp (informational).</field>
      <field type="uint8_t" name="target_system">System ID of the vehicle.</field>
      <field type="uint8_t" name="target_component">Component ID of the vehicle (0 for any).</field>
      <field type="uint8_t" name="flags" enum="USV_THRUST_FLAGS" display="bitmask">Command flags.</field>
      <field type="float" name="port_n" units="N">Port propeller force demand.</field>
      <field type="float" name="starboard_n" units="N">Starboard propeller force demand.</field>
    </message>
  </messages>
</mavlink>
