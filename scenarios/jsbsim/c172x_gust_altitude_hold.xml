<?xml version="1.0"?>
<!--
  flexflight: the jsbsim package's c172x, its own altitude and heading hold (c172ap.xml) engaged, through a vertical
  1-cos gust that the script's event switches on (JSBSim's atmosphere/cosine-gust). With flexible wings:
    flexflight run -(-)jsbsim-script scenarios/jsbsim/c172x_gust_altitude_hold.xml \
        -(-)overlay aircraft/overlays/c172x_flex.toml -(-)out h.csv
  (docs/flight.md, "Your own JSBSim aircraft"). Plain JSBSim runs it as it is.
-->
<runscript name="c172x altitude hold through a vertical 1-cos gust">
  <use aircraft="c172x" initialize="reset01"/>
  <run start="0.0" end="40" dt="0.0083333">

    <event name="Set points">
      <condition> simulation/sim-time-sec ge 0.0 </condition>
      <set name="ap/altitude_setpoint" value="4000.0"/>
      <set name="ap/heading_setpoint" value="200"/>
    </event>

    <event name="Start engine">
      <condition> simulation/sim-time-sec ge 0.01 </condition>
      <set name="fcs/throttle-cmd-norm" action="FG_RAMP" value="0.70" tc="0.05"/>
      <set name="fcs/mixture-cmd-norm" action="FG_RAMP" value="1.0" tc="0.05"/>
      <set name="propulsion/magneto_cmd" value="3"/>
      <set name="propulsion/starter_cmd" value="1"/>
    </event>

    <event name="Trim">
      <condition> simulation/sim-time-sec gt 1.0 </condition>
      <set name="simulation/do_simple_trim" value="1"/>
    </event>

    <event name="Hold heading and altitude">
      <condition> simulation/sim-time-sec ge 2.0 </condition>
      <set name="ap/heading_hold" value="1"/>
      <set name="ap/altitude_hold" value="1"/>
    </event>

    <!-- upward, 25 ft/s (7.6 m/s) peak, 1 s rise and 1 s fall: about 100 m of gust at 100 kt -->
    <event name="Vertical 1-cos gust">
      <condition> simulation/sim-time-sec ge 10.0 </condition>
      <set name="atmosphere/cosine-gust/startup-duration-sec" value="1.0"/>
      <set name="atmosphere/cosine-gust/steady-duration-sec" value="0.0"/>
      <set name="atmosphere/cosine-gust/end-duration-sec" value="1.0"/>
      <set name="atmosphere/cosine-gust/magnitude-ft_sec" value="25"/>
      <set name="atmosphere/cosine-gust/frame" value="3"/>
      <set name="atmosphere/cosine-gust/X-velocity-ft_sec" value="0"/>
      <set name="atmosphere/cosine-gust/Y-velocity-ft_sec" value="0"/>
      <set name="atmosphere/cosine-gust/Z-velocity-ft_sec" value="-1"/>
      <set name="atmosphere/cosine-gust/start" value="1"/>
    </event>
  </run>
</runscript>
