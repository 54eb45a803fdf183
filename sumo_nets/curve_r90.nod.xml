<?xml version="1.0" encoding="UTF-8"?>
<nodes>
    <node id="n0" x="0.0000" y="0.0000" type="priority"/>
    <node id="n1" x="100.0000" y="0.0000" type="priority"/>
    <node id="n2" x="214.5688" y="62.5892" type="priority"/>
    <node id="n3" x="376.6595" y="315.0305" type="priority"/>
</nodes>
