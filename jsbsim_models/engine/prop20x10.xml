<?xml version="1.0"?>
<!-- fixedwing-swarm UAV propeller: fixed-pitch, two blades, 0.508 m (20 in) diameter.
     Written for this project: thrust and power coefficients are smooth curves chosen so the
     efficiency J*Ct/Cp peaks near 0.8 at advance ratio 0.6-0.7 (the 30 m/s cruise point)
     and the thrust reaches zero at J = 1.05 (windmilling in a steep descent). -->
<propeller name="prop20x10">
  <ixx unit="KG*M2"> 0.006 </ixx>
  <diameter unit="IN"> 20 </diameter>
  <numblades> 2 </numblades>
  <gearratio> 1.0 </gearratio>
  <constspeed> 0 </constspeed>
  <table name="C_THRUST" type="internal">
    <tableData>
      0.00   0.0900
      0.20   0.0868
      0.40   0.0772
      0.50   0.0700
      0.60   0.0612
      0.70   0.0508
      0.80   0.0388
      0.90   0.0252
      1.00   0.0100
      1.10  -0.0068
      1.40  -0.0500
    </tableData>
  </table>
  <table name="C_POWER" type="internal">
    <tableData>
      0.00   0.0450
      0.20   0.0460
      0.40   0.0460
      0.50   0.0455
      0.60   0.0450
      0.70   0.0440
      0.80   0.0420
      0.90   0.0340
      1.00   0.0200
      1.10   0.0100
      1.40  -0.0200
    </tableData>
  </table>
</propeller>
