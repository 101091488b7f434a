<?xml version="1.0"?>
<!-- fixedwing-swarm UAV motor: a 3 kW brushless electric motor (shaft power at full throttle).
     Written for this project. JSBSim's electric engine scales power linearly with throttle. -->
<electric_engine name="em3kw">
  <power unit="WATTS"> 3000.0 </power>
</electric_engine>
