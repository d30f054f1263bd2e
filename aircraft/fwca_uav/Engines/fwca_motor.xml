<?xml version="1.0"?>
<!-- Thrust source for fwca_uav.  JSBSim's electric engine hands
     power_watts * throttle (converted to ft*lbf/s) to its thruster; a direct
     thruster turns that number straight into thrust in lbf.  So "power" here
     is a thrust scale: max thrust [lbf] = 0.7376 * watts, i.e. 12.2 W -> 9.0 lbf
     = 40 N.  Chosen over a propeller model because prop + electric motor did
     not trim with this wheel (see README). -->
<electric_engine name="fwca_motor">
  <power unit="WATTS">12.2</power>
</electric_engine>
