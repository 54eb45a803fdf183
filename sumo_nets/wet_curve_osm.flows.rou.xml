<?xml version="1.0" encoding="UTF-8"?>
<routes>
    <flow id="bg_cars" type="bg_car" route="ego_route" begin="0" end="86400" vehsPerHour="600.0" departLane="best" departSpeed="max"/>
    <flow id="bg_trucks" type="bg_truck" route="ego_route" begin="0" end="86400" vehsPerHour="120.0" departLane="best" departSpeed="max"/>
</routes>
