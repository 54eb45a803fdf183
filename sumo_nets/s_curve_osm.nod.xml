<?xml version="1.0" encoding="UTF-8"?>
<nodes>
    <node id="n0" x="0.0000" y="0.0000" type="priority"/>
    <node id="n1" x="200.0000" y="0.0000" type="priority"/>
    <node id="n2" x="533.1491" y="85.0040" type="priority"/>
    <node id="n3" x="653.7703" y="-4.1616" type="priority"/>
    <node id="n4" x="897.6037" y="-55.1480" type="priority"/>
    <node id="n5" x="1677.5638" y="122.7907" type="priority"/>
    <node id="side_road_end" x="713.0641" y="76.3632" type="priority"/>
</nodes>
