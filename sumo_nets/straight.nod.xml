<?xml version="1.0" encoding="UTF-8"?>
<nodes>
    <node id="n0" x="0.0000" y="0.0000" type="priority"/>
    <node id="n1" x="3250.0000" y="0.0000" type="priority"/>
    <node id="n2" x="6500.0000" y="0.0000" type="priority"/>
</nodes>
