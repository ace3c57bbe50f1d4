<?xml version="1.0" encoding="UTF-8"?>
<additional>
    <vTypeDistribution id="bg">
        <vType id="bg_car" vClass="passenger" length="4.6" width="1.8" minGap="2.5" accel="2.6" decel="4.0"
               emergencyDecel="8.0" maxSpeed="30" speedFactor="normc(1.0,0.1,0.7,1.3)" carFollowModel="IDM"
               laneChangeModel="SL2015" lcSublane="1.0" maxSpeedLat="1.0" probability="0.85"/>
        <vType id="bg_truck" vClass="truck" length="8.0" width="2.4" height="3.2" minGap="3.0" accel="1.3"
               decel="3.5" emergencyDecel="7.0" maxSpeed="25" carFollowModel="IDM" laneChangeModel="SL2015"
               maxSpeedLat="0.8" probability="0.10"/>
        <vType id="bg_bus" vClass="bus" length="12.0" width="2.5" height="3.0" minGap="3.0" accel="1.2"
               decel="3.5" emergencyDecel="7.0" maxSpeed="20" carFollowModel="IDM" laneChangeModel="SL2015"
               maxSpeedLat="0.8" probability="0.05"/>
    </vTypeDistribution>
</additional>
