<?xml version="1.0" encoding="UTF-8"?>
<!-- lcsim test road: one straight edge along +x (see README.md). -->
<nodes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/nodes_file.xsd">
    <node id="start" x="0.00" y="0.00" type="priority"/>
    <node id="end" x="12000.00" y="0.00" type="priority"/>
</nodes>
