<?xml version="1.0" encoding="UTF-8"?>
<nodes>
    <node id="n0" x="0.0000" y="0.0000" type="priority"/>
    <node id="n1" x="100.0000" y="0.0000" type="priority"/>
    <node id="n2" x="225.2882" y="49.3168" type="priority"/>
    <node id="n3" x="444.7949" y="253.8084" type="priority"/>
</nodes>
