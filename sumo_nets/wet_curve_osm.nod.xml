<?xml version="1.0" encoding="UTF-8"?>
<nodes>
    <node id="n0" x="0.0000" y="0.0000" type="priority"/>
    <node id="n1" x="280.0000" y="0.0000" type="priority"/>
    <node id="n2" x="321.6440" y="141.9320" type="priority"/>
    <node id="n3" x="-688.1212" y="790.2948" type="priority"/>
</nodes>
