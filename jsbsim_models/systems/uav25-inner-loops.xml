<?xml version="1.0"?>
<!--
  uav25 inner loops, run by JSBSim at the FDM rate (in C++), commanded by the Python outer
  loops (L1 lateral guidance, TECS) at a lower rate. Written for fixedwing-swarm.

  Inputs (set by vehicle/autopilot):
    ap/attitude-hold      1: surfaces from the loops below, 0: surfaces from fcs/*-cmd-norm
    ap/roll-cmd-rad       commanded bank angle (right wing down positive)
    ap/pitch-cmd-rad      commanded pitch attitude (nose up positive)
    ap/integrator-trigger 0 integrate, 1 hold, -1 reset the attitude integrators
  Outputs: fcs/aileron-pos-rad, fcs/elevator-pos-rad, fcs/rudder-pos-rad (used by the aero).
-->
<system name="uav25-inner-loops">
  <property value="0"> ap/attitude-hold </property>
  <property value="0"> ap/roll-cmd-rad </property>
  <property value="0"> ap/pitch-cmd-rad </property>
  <property value="0"> ap/integrator-trigger </property>

  <channel name="roll">
    <summer name="ap/roll-error-rad">
      <input> ap/roll-cmd-rad </input>
      <input> -attitude/phi-rad </input>
      <clipto> <min> -0.6 </min> <max> 0.6 </max> </clipto>
    </summer>
    <pid name="ap/roll-pi">
      <input> ap/roll-error-rad </input>
      <kp> 0.40 </kp>
      <ki> 0.08 </ki>
      <kd> 0.0 </kd>
      <trigger> ap/integrator-trigger </trigger>
    </pid>
    <fcs_function name="ap/aileron-auto-rad">
      <function>
        <difference>
          <property> ap/roll-pi </property>
          <product> <value> 0.03 </value> <property> velocities/p-rad_sec </property> </product>
        </difference>
      </function>
    </fcs_function>
    <fcs_function name="ap/aileron-manual-rad">
      <description>Pilot (or trim routine) command plus trim, scaled to the surface travel</description>
      <function>
        <product>
          <value> 0.35 </value>
          <sum> <property> fcs/aileron-cmd-norm </property> <property> fcs/roll-trim-cmd-norm </property> </sum>
        </product>
      </function>
    </fcs_function>
    <switch name="ap/aileron-sel-rad">
      <default value="ap/aileron-manual-rad"/>
      <test value="ap/aileron-auto-rad"> ap/attitude-hold == 1 </test>
    </switch>
    <pure_gain name="fcs/aileron-pos-rad">
      <input> ap/aileron-sel-rad </input>
      <gain> 1.0 </gain>
      <clipto> <min> -0.35 </min> <max> 0.35 </max> </clipto>
    </pure_gain>
  </channel>

  <channel name="pitch">
    <summer name="ap/pitch-error-rad">
      <input> ap/pitch-cmd-rad </input>
      <input> -attitude/theta-rad </input>
      <clipto> <min> -0.5 </min> <max> 0.5 </max> </clipto>
    </summer>
    <pid name="ap/pitch-pi">
      <input> ap/pitch-error-rad </input>
      <kp> 0.50 </kp>
      <ki> 0.30 </ki>
      <kd> 0.0 </kd>
      <trigger> ap/integrator-trigger </trigger>
    </pid>
    <fcs_function name="ap/elevator-auto-rad">
      <description>Nose up needs negative (trailing edge up) elevator; q damping</description>
      <function>
        <sum>
          <product> <value> 0.40 </value> <property> fcs/pitch-trim-cmd-norm </property> </product>
          <product> <value> 0.10 </value> <property> velocities/q-rad_sec </property> </product>
          <product> <value> -1.0 </value> <property> ap/pitch-pi </property> </product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="ap/elevator-manual-rad">
      <description>Pilot (or trim routine) command plus trim, scaled to the surface travel</description>
      <function>
        <product>
          <value> 0.4 </value>
          <sum> <property> fcs/elevator-cmd-norm </property> <property> fcs/pitch-trim-cmd-norm </property> </sum>
        </product>
      </function>
    </fcs_function>
    <switch name="ap/elevator-sel-rad">
      <default value="ap/elevator-manual-rad"/>
      <test value="ap/elevator-auto-rad"> ap/attitude-hold == 1 </test>
    </switch>
    <pure_gain name="fcs/elevator-pos-rad">
      <input> ap/elevator-sel-rad </input>
      <gain> 1.0 </gain>
      <clipto> <min> -0.40 </min> <max> 0.40 </max> </clipto>
    </pure_gain>
  </channel>

  <channel name="yaw">
    <fcs_function name="ap/yaw-rate-error-radps">
      <description>Yaw rate above the coordinated turn rate g sin(phi) / V</description>
      <function>
        <difference>
          <property> velocities/r-rad_sec </property>
          <quotient>
            <product> <value> 32.174 </value> <sin> <property> attitude/phi-rad </property> </sin> </product>
            <max> <value> 30.0 </value> <property> velocities/vt-fps </property> </max>
          </quotient>
        </difference>
      </function>
    </fcs_function>
    <fcs_function name="ap/rudder-manual-rad">
      <description>Pilot (or trim routine) command plus trim, scaled to the surface travel</description>
      <function>
        <product>
          <value> 0.35 </value>
          <sum> <property> fcs/rudder-cmd-norm </property> <property> fcs/yaw-trim-cmd-norm </property> </sum>
        </product>
      </function>
    </fcs_function>
    <pure_gain name="ap/rudder-auto-rad">
      <input> ap/yaw-rate-error-radps </input>
      <gain> 0.5 </gain>
    </pure_gain>
    <switch name="ap/rudder-sel-rad">
      <default value="ap/rudder-manual-rad"/>
      <test value="ap/rudder-auto-rad"> ap/attitude-hold == 1 </test>
    </switch>
    <pure_gain name="fcs/rudder-pos-rad">
      <input> ap/rudder-sel-rad </input>
      <gain> 1.0 </gain>
      <clipto> <min> -0.35 </min> <max> 0.35 </max> </clipto>
    </pure_gain>
  </channel>
</system>
