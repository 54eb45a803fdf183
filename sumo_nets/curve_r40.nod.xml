<?xml version="1.0" encoding="UTF-8"?>
<nodes>
    <node id="n0" x="0.0000" y="0.0000" type="priority"/>
    <node id="n1" x="100.0000" y="0.0000" type="priority"/>
    <node id="n2" x="141.1183" y="86.0430" type="priority"/>
    <node id="n3" x="-47.3338" y="319.4650" type="priority"/>
</nodes>
