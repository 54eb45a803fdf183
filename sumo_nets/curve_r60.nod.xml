<?xml version="1.0" encoding="UTF-8"?>
<nodes>
    <node id="n0" x="0.0000" y="0.0000" type="priority"/>
    <node id="n1" x="100.0000" y="0.0000" type="priority"/>
    <node id="n2" x="187.2068" y="81.2415" type="priority"/>
    <node id="n3" x="208.4279" y="380.4900" type="priority"/>
</nodes>
