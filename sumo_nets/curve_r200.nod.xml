<?xml version="1.0" encoding="UTF-8"?>
<nodes>
    <node id="n0" x="0.0000" y="0.0000" type="priority"/>
    <node id="n1" x="100.0000" y="0.0000" type="priority"/>
    <node id="n2" x="234.5805" y="30.8022" type="priority"/>
    <node id="n3" x="504.7146" y="161.2918" type="priority"/>
</nodes>
