<?xml version="1.0" encoding="UTF-8"?>
<edges>
    <edge id="road_a" from="n0" to="n1" priority="2" numLanes="1" speed="22.22" width="3.5" spreadType="center" shape="0.0000,0.0000 3250.0000,0.0000"/>
    <edge id="road_b" from="n1" to="n2" priority="2" numLanes="1" speed="22.22" width="3.5" spreadType="center" shape="3250.0000,0.0000 6500.0000,0.0000"/>
</edges>
