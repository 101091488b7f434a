<?xml version="1.0"?>
<!--
  uav25: the fixed-wing UAV of fixedwing-swarm, written for this project.
  3.6 m span, 1.30 m^2 wing (aspect ratio 10), 25 kg, 3 kW electric motor with a 20 in
  tractor propeller. Cruise 30 m/s (CL 0.34); stall about 15.5 m/s clean (CLmax 1.33);
  a 30 deg bank at 30 m/s needs CL 0.39. Coefficients are round textbook values for a
  high-aspect-ratio UAV (linear lift slope 5.2/rad, CD0 0.030, Oswald e 0.8).
  Sign conventions: positive aileron rolls right, positive elevator (trailing edge down)
  pitches nose down, positive rudder yaws nose left (JSBSim convention).
  The inner loops (attitude hold, yaw damper) live in systems/uav25-inner-loops.xml.
-->
<fdm_config name="uav25" version="2.0" release="ALPHA">
  <fileheader>
    <author>fixedwing-swarm</author>
    <description>25 kg fixed-wing UAV for swarm formation flight</description>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 1.30 </wingarea>
    <wingspan unit="M"> 3.60 </wingspan>
    <chord unit="M"> 0.36 </chord>
    <htailarea unit="M2"> 0.22 </htailarea>
    <htailarm unit="M"> 1.30 </htailarm>
    <vtailarea unit="M2"> 0.12 </vtailarea>
    <vtailarm unit="M"> 1.30 </vtailarm>
    <location name="AERORP" unit="M"> <x> 0.60 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="EYEPOINT" unit="M"> <x> 0.20 </x> <y> 0 </y> <z> 0.05 </z> </location>
    <location name="VRP" unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2"> 8.0 </ixx>
    <iyy unit="KG*M2"> 6.0 </iyy>
    <izz unit="KG*M2"> 13.0 </izz>
    <emptywt unit="KG"> 25.0 </emptywt>
    <location name="CG" unit="M"> <x> 0.60 </x> <y> 0 </y> <z> 0 </z> </location>
  </mass_balance>

  <ground_reactions>
    <!-- Skid contacts only: the aircraft is catapult-launched and never lands in this
         project, but JSBSim requires a ground_reactions section. -->
    <contact type="STRUCTURE" name="NOSE">
      <location unit="M"> <x> 0.05 </x> <y> 0 </y> <z> -0.20 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 5000 </spring_coeff> <damping_coeff unit="N/M/SEC"> 500 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="LEFT_MAIN">
      <location unit="M"> <x> 0.70 </x> <y> -0.30 </y> <z> -0.20 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 5000 </spring_coeff> <damping_coeff unit="N/M/SEC"> 500 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_MAIN">
      <location unit="M"> <x> 0.70 </x> <y> 0.30 </y> <z> -0.20 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 5000 </spring_coeff> <damping_coeff unit="N/M/SEC"> 500 </damping_coeff>
    </contact>
  </ground_reactions>

  <propulsion>
    <engine file="em3kw">
      <thruster file="prop20x10">
        <location unit="M"> <x> 0.0 </x> <y> 0 </y> <z> 0 </z> </location>
        <orient unit="DEG"> <roll> 0 </roll> <pitch> 0 </pitch> <yaw> 0 </yaw> </orient>
        <sense> 1 </sense>
        <p_factor> 0 </p_factor>
      </thruster>
    </engine>
  </propulsion>

  <system file="uav25-inner-loops"/>

  <aerodynamics>
    <axis name="LIFT">
      <function name="aero/force/lift_alpha">
        <description>Lift from angle of attack, with a soft stall at 13 deg</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
              -0.60  -0.40
              -0.30  -0.55
              -0.20  -0.75
               0.00   0.25
               0.20   1.29
               0.227  1.33
               0.26   1.25
               0.30   1.05
               0.60   0.80
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/lift_elevator">
        <description>Lift from elevator (positive down adds lift)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-pos-rad</property>
          <value> 0.40 </value>
        </product>
      </function>
      <function name="aero/force/lift_pitch_rate">
        <description>Lift from pitch rate</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value> 6.0 </value>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <function name="aero/force/drag_basic">
        <description>Parasite drag</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <value> 0.030 </value>
        </product>
      </function>
      <function name="aero/force/drag_induced">
        <description>Induced drag, k = 1/(pi e AR) with e 0.8, AR 10</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/cl-squared</property>
          <value> 0.0398 </value>
        </product>
      </function>
      <function name="aero/force/drag_stall">
        <description>Separated-flow drag past the stall</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
              -0.60  0.60
              -0.25  0.05
              -0.20  0.00
               0.20  0.00
               0.30  0.10
               0.60  0.60
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/drag_beta">
        <description>Drag from sideslip</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/beta-rad</property>
          <property>aero/beta-rad</property>
          <value> 0.30 </value>
        </product>
      </function>
      <function name="aero/force/drag_elevator">
        <description>Drag from elevator deflection</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <abs><property>fcs/elevator-pos-rad</property></abs>
          <value> 0.02 </value>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/side_beta">
        <description>Side force from sideslip</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/beta-rad</property>
          <value> -0.40 </value>
        </product>
      </function>
      <function name="aero/force/side_rudder">
        <description>Side force from rudder</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/rudder-pos-rad</property>
          <value> 0.10 </value>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/roll_beta">
        <description>Dihedral effect</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value> -0.05 </value>
        </product>
      </function>
      <function name="aero/moment/roll_damp">
        <description>Roll damping</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value> -0.50 </value>
        </product>
      </function>
      <function name="aero/moment/roll_yaw_rate">
        <description>Roll from yaw rate</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value> 0.10 </value>
        </product>
      </function>
      <function name="aero/moment/roll_aileron">
        <description>Roll control power</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/aileron-pos-rad</property>
          <value> 0.30 </value>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/pitch_basic">
        <description>Pitch moment at zero alpha and static stability</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <sum>
            <value> 0.02 </value>
            <product>
              <value> -0.80 </value>
              <property>aero/alpha-rad</property>
            </product>
          </sum>
        </product>
      </function>
      <function name="aero/moment/pitch_damp">
        <description>Pitch damping</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value> -12.0 </value>
        </product>
      </function>
      <function name="aero/moment/pitch_alphadot">
        <description>Pitch damping from alpha rate</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>aero/alphadot-rad_sec</property>
          <value> -4.0 </value>
        </product>
      </function>
      <function name="aero/moment/pitch_elevator">
        <description>Pitch control power</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-pos-rad</property>
          <value> -1.20 </value>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/yaw_beta">
        <description>Weathercock stability</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value> 0.06 </value>
        </product>
      </function>
      <function name="aero/moment/yaw_damp">
        <description>Yaw damping</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value> -0.10 </value>
        </product>
      </function>
      <function name="aero/moment/yaw_roll_rate">
        <description>Yaw from roll rate (adverse)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value> -0.03 </value>
        </product>
      </function>
      <function name="aero/moment/yaw_rudder">
        <description>Yaw control power (positive rudder: nose left)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value> -0.06 </value>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
