<?xml version="1.0" encoding="UTF-8"?>
<routes>
    <vType id="ego" vClass="passenger" length="4.5" width="1.8" maxSpeed="50" accel="5" decel="9"
           sigma="0"/>
    <vType id="bg_car" vClass="passenger" length="4.5" width="1.8" maxSpeed="40" speedFactor="normc(0.9,0.05,0.75,1.0)">
        <param key="has.friction.device" value="true"/>
    </vType>
    <vType id="bg_truck" vClass="truck" length="12" width="2.5" maxSpeed="20" speedFactor="normc(0.85,0.05,0.75,1.0)">
        <param key="has.friction.device" value="true"/>
    </vType>
    <route id="ego_route" edges="approach curve exit"/>
</routes>
