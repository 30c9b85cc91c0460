<?xml version="1.0" encoding="UTF-8"?>
<!-- Two 3.6 m lanes centred on the node line: lane 0 (right) at y = -1.8, lane 1 (left) at y = +1.8.
     speed = 36.11 m/s (130 km/h), the limit the background traffic's speedFactor refers to. -->
<edges xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/edges_file.xsd">
    <edge id="highway" from="start" to="end" priority="1" numLanes="2" width="3.60" speed="36.11" spreadType="center"/>
</edges>
