<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13T00:24:44.106293+00:00 by Eclipse SUMO netgenerate 1.28.0
<netgenerateConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netgenerateConfiguration.xsd">

    <grid_network>
        <grid value="true"/>
        <grid.x-number value="3"/>
        <grid.y-number value="3"/>
        <grid.x-length value="110.0"/>
        <grid.y-length value="110.0"/>
    </grid_network>

    <output>
        <output-file value="bags/maps/sample_grid/net.net.xml"/>
    </output>

    <building_defaults>
        <default.lanenumber value="2"/>
        <default.speed value="11.11"/>
        <default.junctions.radius value="11.0"/>
        <default.junctions.type value="traffic_light"/>
    </building_defaults>

    <junctions>
        <no-turnarounds value="true"/>
        <junctions.internal-link-detail value="20"/>
        <junctions.limit-turn-speed value="3.0"/>
    </junctions>

    <report>
        <no-warnings value="true"/>
    </report>

    <random_number>
        <seed value="7"/>
    </random_number>

</netgenerateConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" junctionLinkDetail="20" limitTurnSpeed="3.00" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="0.00,0.00,220.00,220.00" origBoundary="0.00,0.00,220.00,220.00" projParameter="!"/>

    <edge id=":A0_0" function="internal">
        <lane id=":A0_0_0" index="0" speed="6.64" length="18.17" shape="-4.80,6.40 -4.77,5.25 -4.68,4.17 -4.52,3.14 -4.30,2.18 -4.02,1.28 -3.68,0.44 -3.28,-0.33 -2.81,-1.05 -2.29,-1.70 -1.70,-2.29 -1.05,-2.81 -0.33,-3.28 0.44,-3.68 1.28,-4.02 2.18,-4.30 3.14,-4.52 4.17,-4.68 5.25,-4.77 6.40,-4.80"/>
        <lane id=":A0_0_1" index="1" speed="5.67" length="12.98" shape="-1.60,6.40 -1.58,5.58 -1.51,4.80 -1.40,4.07 -1.25,3.39 -1.05,2.74 -0.80,2.15 -0.51,1.59 -0.18,1.08 0.20,0.62 0.62,0.20 1.08,-0.18 1.59,-0.51 2.15,-0.80 2.74,-1.05 3.39,-1.25 4.07,-1.40 4.80,-1.51 5.58,-1.58 6.40,-1.60"/>
    </edge>
    <edge id=":A0_2" function="internal">
        <lane id=":A0_2_0" index="0" speed="2.89" length="2.60" shape="6.40,4.80 6.24,4.80 6.08,4.82 5.93,4.84 5.80,4.87 5.67,4.91 5.55,4.96 5.44,5.02 5.34,5.08 5.24,5.16 5.16,5.24 5.08,5.34 5.02,5.44 4.96,5.55 4.91,5.67 4.87,5.80 4.84,5.93 4.82,6.08 4.80,6.24 4.80,6.40"/>
        <lane id=":A0_2_1" index="1" speed="4.50" length="7.79" shape="6.40,1.60 5.91,1.61 5.44,1.65 5.00,1.72 4.59,1.81 4.21,1.93 3.85,2.08 3.51,2.25 3.21,2.45 2.93,2.68 2.68,2.93 2.45,3.21 2.25,3.51 2.08,3.85 1.93,4.21 1.81,4.59 1.72,5.00 1.65,5.44 1.61,5.91 1.60,6.40"/>
    </edge>
    <edge id=":A1_0" function="internal">
        <lane id=":A1_0_0" index="0" speed="11.11" length="34.80" shape="-4.80,127.40 -4.80,92.60"/>
        <lane id=":A1_0_1" index="1" speed="11.11" length="34.80" shape="-1.60,127.40 -1.60,92.60"/>
    </edge>
    <edge id=":A1_2" function="internal">
        <lane id=":A1_2_0" index="0" speed="8.55" length="6.51" shape="-1.60,127.40 -1.55,125.45 -1.39,123.61 -1.13,121.87 -0.92,120.94"/>
    </edge>
    <edge id=":A1_9" function="internal">
        <lane id=":A1_9_0" index="0" speed="8.55" length="24.33" shape="-0.92,120.94 -0.76,120.24 -0.28,118.72 0.29,117.29 0.98,115.98 1.77,114.77 2.66,113.66 3.66,112.66 4.77,111.77 5.98,110.98 7.29,110.29 8.72,109.72 10.24,109.24 11.87,108.87 13.61,108.61 15.45,108.45 17.40,108.40"/>
    </edge>
    <edge id=":A1_3" function="internal">
        <lane id=":A1_3_0" index="0" speed="7.02" length="20.45" shape="17.40,114.80 16.11,114.83 14.89,114.94 13.74,115.11 12.65,115.36 11.64,115.67 10.70,116.06 9.83,116.51 9.02,117.03 8.29,117.63 7.63,118.29 7.03,119.02 6.51,119.83 6.06,120.70 5.67,121.64 5.36,122.65 5.11,123.74 4.94,124.89 4.83,126.11 4.80,127.40"/>
        <lane id=":A1_3_1" index="1" speed="7.82" length="25.64" shape="17.40,111.60 15.78,111.64 14.25,111.78 12.80,111.99 11.45,112.30 10.18,112.69 9.00,113.18 7.90,113.74 6.90,114.40 5.98,115.15 5.15,115.98 4.40,116.90 3.74,117.90 3.18,119.00 2.69,120.18 2.30,121.45 1.99,122.80 1.78,124.25 1.64,125.78 1.60,127.40"/>
    </edge>
    <edge id=":A1_5" function="internal">
        <lane id=":A1_5_0" index="0" speed="8.55" length="30.83" shape="17.40,111.60 15.45,111.55 13.61,111.39 11.87,111.13 10.24,110.76 8.72,110.28 7.29,109.71 5.98,109.02 4.77,108.23 3.66,107.34 2.66,106.34 1.77,105.23 0.98,104.02 0.29,102.71 -0.28,101.28 -0.76,99.76 -1.13,98.13 -1.39,96.39 -1.55,94.55 -1.60,92.60"/>
    </edge>
    <edge id=":A1_6" function="internal">
        <lane id=":A1_6_0" index="0" speed="7.02" length="20.45" shape="4.80,92.60 4.83,93.89 4.94,95.11 5.11,96.26 5.36,97.35 5.67,98.36 6.06,99.30 6.51,100.17 7.03,100.98 7.63,101.71 8.29,102.37 9.02,102.97 9.83,103.49 10.70,103.94 11.64,104.33 12.65,104.64 13.74,104.89 14.89,105.06 16.11,105.17 17.40,105.20"/>
    </edge>
    <edge id=":A1_7" function="internal">
        <lane id=":A1_7_0" index="0" speed="11.11" length="34.80" shape="4.80,92.60 4.80,127.40"/>
        <lane id=":A1_7_1" index="1" speed="11.11" length="34.80" shape="1.60,92.60 1.60,127.40"/>
    </edge>
    <edge id=":A2_0" function="internal">
        <lane id=":A2_0_0" index="0" speed="6.64" length="18.17" shape="6.40,224.80 5.25,224.77 4.17,224.68 3.14,224.52 2.18,224.30 1.28,224.02 0.44,223.68 -0.33,223.28 -1.05,222.81 -1.70,222.29 -2.29,221.70 -2.81,221.05 -3.28,220.33 -3.68,219.56 -4.02,218.72 -4.30,217.82 -4.52,216.86 -4.68,215.83 -4.77,214.75 -4.80,213.60"/>
        <lane id=":A2_0_1" index="1" speed="5.67" length="12.98" shape="6.40,221.60 5.58,221.58 4.80,221.51 4.07,221.40 3.39,221.25 2.74,221.05 2.15,220.80 1.59,220.51 1.08,220.18 0.62,219.80 0.20,219.38 -0.18,218.92 -0.51,218.41 -0.80,217.85 -1.05,217.26 -1.25,216.61 -1.40,215.93 -1.51,215.20 -1.58,214.42 -1.60,213.60"/>
    </edge>
    <edge id=":A2_2" function="internal">
        <lane id=":A2_2_0" index="0" speed="2.89" length="2.60" shape="4.80,213.60 4.80,213.76 4.82,213.92 4.84,214.07 4.87,214.20 4.91,214.33 4.96,214.45 5.02,214.56 5.08,214.66 5.16,214.76 5.24,214.84 5.34,214.92 5.44,214.98 5.55,215.04 5.67,215.09 5.80,215.13 5.93,215.16 6.08,215.18 6.24,215.20 6.40,215.20"/>
        <lane id=":A2_2_1" index="1" speed="4.50" length="7.79" shape="1.60,213.60 1.61,214.09 1.65,214.56 1.72,215.00 1.81,215.41 1.93,215.79 2.08,216.15 2.25,216.49 2.45,216.79 2.68,217.07 2.93,217.32 3.21,217.55 3.51,217.75 3.85,217.92 4.21,218.07 4.59,218.19 5.00,218.28 5.44,218.35 5.91,218.39 6.40,218.40"/>
    </edge>
    <edge id=":B0_0" function="internal">
        <lane id=":B0_0_0" index="0" speed="7.02" length="20.45" shape="105.20,17.40 105.17,16.11 105.06,14.89 104.89,13.74 104.64,12.65 104.33,11.64 103.94,10.70 103.49,9.83 102.97,9.02 102.37,8.29 101.71,7.63 100.98,7.03 100.17,6.51 99.30,6.06 98.36,5.67 97.35,5.36 96.26,5.11 95.11,4.94 93.89,4.83 92.60,4.80"/>
        <lane id=":B0_0_1" index="1" speed="7.82" length="25.64" shape="108.40,17.40 108.36,15.78 108.22,14.25 108.01,12.80 107.70,11.45 107.31,10.18 106.82,9.00 106.26,7.90 105.60,6.90 104.85,5.98 104.02,5.15 103.10,4.40 102.10,3.74 101.00,3.18 99.82,2.69 98.55,2.30 97.20,1.99 95.75,1.78 94.22,1.64 92.60,1.60"/>
    </edge>
    <edge id=":B0_2" function="internal">
        <lane id=":B0_2_0" index="0" speed="8.55" length="30.83" shape="108.40,17.40 108.45,15.45 108.61,13.61 108.87,11.87 109.24,10.24 109.72,8.72 110.29,7.29 110.98,5.98 111.77,4.77 112.66,3.66 113.66,2.66 114.77,1.77 115.98,0.98 117.29,0.29 118.72,-0.28 120.24,-0.76 121.87,-1.13 123.61,-1.39 125.45,-1.55 127.40,-1.60"/>
    </edge>
    <edge id=":B0_3" function="internal">
        <lane id=":B0_3_0" index="0" speed="7.02" length="20.45" shape="127.40,4.80 126.11,4.83 124.89,4.94 123.74,5.11 122.65,5.36 121.64,5.67 120.70,6.06 119.83,6.51 119.02,7.03 118.29,7.63 117.63,8.29 117.03,9.02 116.51,9.83 116.06,10.70 115.67,11.64 115.36,12.65 115.11,13.74 114.94,14.89 114.83,16.11 114.80,17.40"/>
    </edge>
    <edge id=":B0_4" function="internal">
        <lane id=":B0_4_0" index="0" speed="11.11" length="34.80" shape="127.40,4.80 92.60,4.80"/>
        <lane id=":B0_4_1" index="1" speed="11.11" length="34.80" shape="127.40,1.60 92.60,1.60"/>
    </edge>
    <edge id=":B0_6" function="internal">
        <lane id=":B0_6_0" index="0" speed="11.11" length="34.80" shape="92.60,-4.80 127.40,-4.80"/>
        <lane id=":B0_6_1" index="1" speed="11.11" length="34.80" shape="92.60,-1.60 127.40,-1.60"/>
    </edge>
    <edge id=":B0_8" function="internal">
        <lane id=":B0_8_0" index="0" speed="8.55" length="6.51" shape="92.60,-1.60 94.55,-1.55 96.39,-1.39 98.13,-1.13 99.06,-0.92"/>
    </edge>
    <edge id=":B0_9" function="internal">
        <lane id=":B0_9_0" index="0" speed="8.55" length="24.33" shape="99.06,-0.92 99.76,-0.76 101.28,-0.28 102.71,0.29 104.02,0.98 105.23,1.77 106.34,2.66 107.34,3.66 108.23,4.77 109.02,5.98 109.71,7.29 110.28,8.72 110.76,10.24 111.13,11.87 111.39,13.61 111.55,15.45 111.60,17.40"/>
    </edge>
    <edge id=":B1_0" function="internal">
        <lane id=":B1_0_0" index="0" speed="7.02" length="20.45" shape="105.20,127.40 105.17,126.11 105.06,124.89 104.89,123.74 104.64,122.65 104.33,121.64 103.94,120.70 103.49,119.83 102.97,119.02 102.37,118.29 101.71,117.63 100.98,117.03 100.17,116.51 99.30,116.06 98.36,115.67 97.35,115.36 96.26,115.11 95.11,114.94 93.89,114.83 92.60,114.80"/>
    </edge>
    <edge id=":B1_1" function="internal">
        <lane id=":B1_1_0" index="0" speed="11.11" length="34.80" shape="105.20,127.40 105.20,92.60"/>
        <lane id=":B1_1_1" index="1" speed="11.11" length="34.80" shape="108.40,127.40 108.40,92.60"/>
    </edge>
    <edge id=":B1_3" function="internal">
        <lane id=":B1_3_0" index="0" speed="8.55" length="6.51" shape="108.40,127.40 108.45,125.45 108.61,123.61 108.87,121.87 109.08,120.94"/>
    </edge>
    <edge id=":B1_16" function="internal">
        <lane id=":B1_16_0" index="0" speed="8.55" length="24.33" shape="109.08,120.94 109.24,120.24 109.72,118.72 110.29,117.29 110.98,115.98 111.77,114.77 112.66,113.66 113.66,112.66 114.77,111.77 115.98,110.98 117.29,110.29 118.72,109.72 120.24,109.24 121.87,108.87 123.61,108.61 125.45,108.45 127.40,108.40"/>
    </edge>
    <edge id=":B1_4" function="internal">
        <lane id=":B1_4_0" index="0" speed="7.02" length="20.45" shape="127.40,114.80 126.11,114.83 124.89,114.94 123.74,115.11 122.65,115.36 121.64,115.67 120.70,116.06 119.83,116.51 119.02,117.03 118.29,117.63 117.63,118.29 117.03,119.02 116.51,119.83 116.06,120.70 115.67,121.64 115.36,122.65 115.11,123.74 114.94,124.89 114.83,126.11 114.80,127.40"/>
    </edge>
    <edge id=":B1_5" function="internal">
        <lane id=":B1_5_0" index="0" speed="11.11" length="34.80" shape="127.40,114.80 92.60,114.80"/>
        <lane id=":B1_5_1" index="1" speed="11.11" length="34.80" shape="127.40,111.60 92.60,111.60"/>
    </edge>
    <edge id=":B1_7" function="internal">
        <lane id=":B1_7_0" index="0" speed="8.55" length="6.51" shape="127.40,111.60 125.45,111.55 123.61,111.39 121.87,111.13 120.94,110.92"/>
    </edge>
    <edge id=":B1_17" function="internal">
        <lane id=":B1_17_0" index="0" speed="8.55" length="24.33" shape="120.94,110.92 120.24,110.76 118.72,110.28 117.29,109.71 115.98,109.02 114.77,108.23 113.66,107.34 112.66,106.34 111.77,105.23 110.98,104.02 110.29,102.71 109.72,101.28 109.24,99.76 108.87,98.13 108.61,96.39 108.45,94.55 108.40,92.60"/>
    </edge>
    <edge id=":B1_8" function="internal">
        <lane id=":B1_8_0" index="0" speed="7.02" length="20.45" shape="114.80,92.60 114.83,93.89 114.94,95.11 115.11,96.26 115.36,97.35 115.67,98.36 116.06,99.30 116.51,100.17 117.03,100.98 117.63,101.71 118.29,102.37 119.02,102.97 119.83,103.49 120.70,103.94 121.64,104.33 122.65,104.64 123.74,104.89 124.89,105.06 126.11,105.17 127.40,105.20"/>
    </edge>
    <edge id=":B1_9" function="internal">
        <lane id=":B1_9_0" index="0" speed="11.11" length="34.80" shape="114.80,92.60 114.80,127.40"/>
        <lane id=":B1_9_1" index="1" speed="11.11" length="34.80" shape="111.60,92.60 111.60,127.40"/>
    </edge>
    <edge id=":B1_11" function="internal">
        <lane id=":B1_11_0" index="0" speed="8.55" length="6.51" shape="111.60,92.60 111.55,94.55 111.39,96.39 111.13,98.13 110.92,99.06"/>
    </edge>
    <edge id=":B1_18" function="internal">
        <lane id=":B1_18_0" index="0" speed="8.55" length="24.33" shape="110.92,99.06 110.76,99.76 110.28,101.28 109.71,102.71 109.02,104.02 108.23,105.23 107.34,106.34 106.34,107.34 105.23,108.23 104.02,109.02 102.71,109.71 101.28,110.28 99.76,110.76 98.13,111.13 96.39,111.39 94.55,111.55 92.60,111.60"/>
    </edge>
    <edge id=":B1_12" function="internal">
        <lane id=":B1_12_0" index="0" speed="7.02" length="20.45" shape="92.60,105.20 93.89,105.17 95.11,105.06 96.26,104.89 97.35,104.64 98.36,104.33 99.30,103.94 100.17,103.49 100.98,102.97 101.71,102.37 102.37,101.71 102.97,100.98 103.49,100.17 103.94,99.30 104.33,98.36 104.64,97.35 104.89,96.26 105.06,95.11 105.17,93.89 105.20,92.60"/>
    </edge>
    <edge id=":B1_13" function="internal">
        <lane id=":B1_13_0" index="0" speed="11.11" length="34.80" shape="92.60,105.20 127.40,105.20"/>
        <lane id=":B1_13_1" index="1" speed="11.11" length="34.80" shape="92.60,108.40 127.40,108.40"/>
    </edge>
    <edge id=":B1_15" function="internal">
        <lane id=":B1_15_0" index="0" speed="8.55" length="6.51" shape="92.60,108.40 94.55,108.45 96.39,108.61 98.13,108.87 99.06,109.08"/>
    </edge>
    <edge id=":B1_19" function="internal">
        <lane id=":B1_19_0" index="0" speed="8.55" length="24.33" shape="99.06,109.08 99.76,109.24 101.28,109.72 102.71,110.29 104.02,110.98 105.23,111.77 106.34,112.66 107.34,113.66 108.23,114.77 109.02,115.98 109.71,117.29 110.28,118.72 110.76,120.24 111.13,121.87 111.39,123.61 111.55,125.45 111.60,127.40"/>
    </edge>
    <edge id=":B2_0" function="internal">
        <lane id=":B2_0_0" index="0" speed="11.11" length="34.80" shape="127.40,224.80 92.60,224.80"/>
        <lane id=":B2_0_1" index="1" speed="11.11" length="34.80" shape="127.40,221.60 92.60,221.60"/>
    </edge>
    <edge id=":B2_2" function="internal">
        <lane id=":B2_2_0" index="0" speed="8.55" length="6.51" shape="127.40,221.60 125.45,221.55 123.61,221.39 121.87,221.13 120.94,220.92"/>
    </edge>
    <edge id=":B2_9" function="internal">
        <lane id=":B2_9_0" index="0" speed="8.55" length="24.33" shape="120.94,220.92 120.24,220.76 118.72,220.28 117.29,219.71 115.98,219.02 114.77,218.23 113.66,217.34 112.66,216.34 111.77,215.23 110.98,214.02 110.29,212.71 109.72,211.28 109.24,209.76 108.87,208.13 108.61,206.39 108.45,204.55 108.40,202.60"/>
    </edge>
    <edge id=":B2_3" function="internal">
        <lane id=":B2_3_0" index="0" speed="7.02" length="20.45" shape="114.80,202.60 114.83,203.89 114.94,205.11 115.11,206.26 115.36,207.35 115.67,208.36 116.06,209.30 116.51,210.17 117.03,210.98 117.63,211.71 118.29,212.37 119.02,212.97 119.83,213.49 120.70,213.94 121.64,214.33 122.65,214.64 123.74,214.89 124.89,215.06 126.11,215.17 127.40,215.20"/>
        <lane id=":B2_3_1" index="1" speed="7.82" length="25.64" shape="111.60,202.60 111.64,204.22 111.78,205.75 111.99,207.20 112.30,208.55 112.69,209.82 113.18,211.00 113.74,212.10 114.40,213.10 115.15,214.02 115.98,214.85 116.90,215.60 117.90,216.26 119.00,216.82 120.18,217.31 121.45,217.70 122.80,218.01 124.25,218.22 125.78,218.36 127.40,218.40"/>
    </edge>
    <edge id=":B2_5" function="internal">
        <lane id=":B2_5_0" index="0" speed="8.55" length="30.83" shape="111.60,202.60 111.55,204.55 111.39,206.39 111.13,208.13 110.76,209.76 110.28,211.28 109.71,212.71 109.02,214.02 108.23,215.23 107.34,216.34 106.34,217.34 105.23,218.23 104.02,219.02 102.71,219.71 101.28,220.28 99.76,220.76 98.13,221.13 96.39,221.39 94.55,221.55 92.60,221.60"/>
    </edge>
    <edge id=":B2_6" function="internal">
        <lane id=":B2_6_0" index="0" speed="7.02" length="20.45" shape="92.60,215.20 93.89,215.17 95.11,215.06 96.26,214.89 97.35,214.64 98.36,214.33 99.30,213.94 100.17,213.49 100.98,212.97 101.71,212.37 102.37,211.71 102.97,210.98 103.49,210.17 103.94,209.30 104.33,208.36 104.64,207.35 104.89,206.26 105.06,205.11 105.17,203.89 105.20,202.60"/>
    </edge>
    <edge id=":B2_7" function="internal">
        <lane id=":B2_7_0" index="0" speed="11.11" length="34.80" shape="92.60,215.20 127.40,215.20"/>
        <lane id=":B2_7_1" index="1" speed="11.11" length="34.80" shape="92.60,218.40 127.40,218.40"/>
    </edge>
    <edge id=":C0_0" function="internal">
        <lane id=":C0_0_0" index="0" speed="2.89" length="2.60" shape="215.20,6.40 215.20,6.24 215.18,6.08 215.16,5.93 215.13,5.80 215.09,5.67 215.04,5.55 214.98,5.44 214.92,5.34 214.84,5.24 214.76,5.16 214.66,5.08 214.56,5.02 214.45,4.96 214.33,4.91 214.20,4.87 214.07,4.84 213.92,4.82 213.76,4.80 213.60,4.80"/>
        <lane id=":C0_0_1" index="1" speed="4.50" length="7.79" shape="218.40,6.40 218.39,5.91 218.35,5.44 218.28,5.00 218.19,4.59 218.07,4.21 217.92,3.85 217.75,3.51 217.55,3.21 217.32,2.93 217.07,2.68 216.79,2.45 216.49,2.25 216.15,2.08 215.79,1.93 215.41,1.81 215.00,1.72 214.56,1.65 214.09,1.61 213.60,1.60"/>
    </edge>
    <edge id=":C0_2" function="internal">
        <lane id=":C0_2_0" index="0" speed="6.64" length="18.17" shape="213.60,-4.80 214.75,-4.77 215.83,-4.68 216.86,-4.52 217.82,-4.30 218.72,-4.02 219.56,-3.68 220.33,-3.28 221.05,-2.81 221.70,-2.29 222.29,-1.70 222.81,-1.05 223.28,-0.33 223.68,0.44 224.02,1.28 224.30,2.18 224.52,3.14 224.68,4.17 224.77,5.25 224.80,6.40"/>
        <lane id=":C0_2_1" index="1" speed="5.67" length="12.98" shape="213.60,-1.60 214.42,-1.58 215.20,-1.51 215.93,-1.40 216.61,-1.25 217.26,-1.05 217.85,-0.80 218.41,-0.51 218.92,-0.18 219.38,0.20 219.80,0.62 220.18,1.08 220.51,1.59 220.80,2.15 221.05,2.74 221.25,3.39 221.40,4.07 221.51,4.80 221.58,5.58 221.60,6.40"/>
    </edge>
    <edge id=":C1_0" function="internal">
        <lane id=":C1_0_0" index="0" speed="7.02" length="20.45" shape="215.20,127.40 215.17,126.11 215.06,124.89 214.89,123.74 214.64,122.65 214.33,121.64 213.94,120.70 213.49,119.83 212.97,119.02 212.37,118.29 211.71,117.63 210.98,117.03 210.17,116.51 209.30,116.06 208.36,115.67 207.35,115.36 206.26,115.11 205.11,114.94 203.89,114.83 202.60,114.80"/>
    </edge>
    <edge id=":C1_1" function="internal">
        <lane id=":C1_1_0" index="0" speed="11.11" length="34.80" shape="215.20,127.40 215.20,92.60"/>
        <lane id=":C1_1_1" index="1" speed="11.11" length="34.80" shape="218.40,127.40 218.40,92.60"/>
    </edge>
    <edge id=":C1_3" function="internal">
        <lane id=":C1_3_0" index="0" speed="11.11" length="34.80" shape="224.80,92.60 224.80,127.40"/>
        <lane id=":C1_3_1" index="1" speed="11.11" length="34.80" shape="221.60,92.60 221.60,127.40"/>
    </edge>
    <edge id=":C1_5" function="internal">
        <lane id=":C1_5_0" index="0" speed="8.55" length="6.51" shape="221.60,92.60 221.55,94.55 221.39,96.39 221.13,98.13 220.92,99.06"/>
    </edge>
    <edge id=":C1_9" function="internal">
        <lane id=":C1_9_0" index="0" speed="8.55" length="24.33" shape="220.92,99.06 220.76,99.76 220.28,101.28 219.71,102.71 219.02,104.02 218.23,105.23 217.34,106.34 216.34,107.34 215.23,108.23 214.02,109.02 212.71,109.71 211.28,110.28 209.76,110.76 208.13,111.13 206.39,111.39 204.55,111.55 202.60,111.60"/>
    </edge>
    <edge id=":C1_6" function="internal">
        <lane id=":C1_6_0" index="0" speed="7.02" length="20.45" shape="202.60,105.20 203.89,105.17 205.11,105.06 206.26,104.89 207.35,104.64 208.36,104.33 209.30,103.94 210.17,103.49 210.98,102.97 211.71,102.37 212.37,101.71 212.97,100.98 213.49,100.17 213.94,99.30 214.33,98.36 214.64,97.35 214.89,96.26 215.06,95.11 215.17,93.89 215.20,92.60"/>
        <lane id=":C1_6_1" index="1" speed="7.82" length="25.64" shape="202.60,108.40 204.22,108.36 205.75,108.22 207.20,108.01 208.55,107.70 209.82,107.31 211.00,106.82 212.10,106.26 213.10,105.60 214.02,104.85 214.85,104.02 215.60,103.10 216.26,102.10 216.82,101.00 217.31,99.82 217.70,98.55 218.01,97.20 218.22,95.75 218.36,94.22 218.40,92.60"/>
    </edge>
    <edge id=":C1_8" function="internal">
        <lane id=":C1_8_0" index="0" speed="8.55" length="30.83" shape="202.60,108.40 204.55,108.45 206.39,108.61 208.13,108.87 209.76,109.24 211.28,109.72 212.71,110.29 214.02,110.98 215.23,111.77 216.34,112.66 217.34,113.66 218.23,114.77 219.02,115.98 219.71,117.29 220.28,118.72 220.76,120.24 221.13,121.87 221.39,123.61 221.55,125.45 221.60,127.40"/>
    </edge>
    <edge id=":C2_0" function="internal">
        <lane id=":C2_0_0" index="0" speed="6.64" length="18.17" shape="224.80,213.60 224.77,214.75 224.68,215.83 224.52,216.86 224.30,217.82 224.02,218.72 223.68,219.56 223.28,220.33 222.81,221.05 222.29,221.70 221.70,222.29 221.05,222.81 220.33,223.28 219.56,223.68 218.72,224.02 217.82,224.30 216.86,224.52 215.83,224.68 214.75,224.77 213.60,224.80"/>
        <lane id=":C2_0_1" index="1" speed="5.67" length="12.98" shape="221.60,213.60 221.58,214.42 221.51,215.20 221.40,215.93 221.25,216.61 221.05,217.26 220.80,217.85 220.51,218.41 220.18,218.92 219.80,219.38 219.38,219.80 218.92,220.18 218.41,220.51 217.85,220.80 217.26,221.05 216.61,221.25 215.93,221.40 215.20,221.51 214.42,221.58 213.60,221.60"/>
    </edge>
    <edge id=":C2_2" function="internal">
        <lane id=":C2_2_0" index="0" speed="2.89" length="2.60" shape="213.60,215.20 213.76,215.20 213.92,215.18 214.07,215.16 214.20,215.13 214.33,215.09 214.45,215.04 214.56,214.98 214.66,214.92 214.76,214.84 214.84,214.76 214.92,214.66 214.98,214.56 215.04,214.45 215.09,214.33 215.13,214.20 215.16,214.07 215.18,213.92 215.20,213.76 215.20,213.60"/>
        <lane id=":C2_2_1" index="1" speed="4.50" length="7.79" shape="213.60,218.40 214.09,218.39 214.56,218.35 215.00,218.28 215.41,218.19 215.79,218.07 216.15,217.92 216.49,217.75 216.79,217.55 217.07,217.32 217.32,217.07 217.55,216.79 217.75,216.49 217.92,216.15 218.07,215.79 218.19,215.41 218.28,215.00 218.35,214.56 218.39,214.09 218.40,213.60"/>
    </edge>

    <edge id="A0A1" from="A0" to="A1" priority="-1">
        <lane id="A0A1_0" index="0" speed="11.11" length="86.20" shape="4.80,6.40 4.80,92.60"/>
        <lane id="A0A1_1" index="1" speed="11.11" length="86.20" shape="1.60,6.40 1.60,92.60"/>
    </edge>
    <edge id="A0B0" from="A0" to="B0" priority="-1">
        <lane id="A0B0_0" index="0" speed="11.11" length="86.20" shape="6.40,-4.80 92.60,-4.80"/>
        <lane id="A0B0_1" index="1" speed="11.11" length="86.20" shape="6.40,-1.60 92.60,-1.60"/>
    </edge>
    <edge id="A1A0" from="A1" to="A0" priority="-1">
        <lane id="A1A0_0" index="0" speed="11.11" length="86.20" shape="-4.80,92.60 -4.80,6.40"/>
        <lane id="A1A0_1" index="1" speed="11.11" length="86.20" shape="-1.60,92.60 -1.60,6.40"/>
    </edge>
    <edge id="A1A2" from="A1" to="A2" priority="-1">
        <lane id="A1A2_0" index="0" speed="11.11" length="86.20" shape="4.80,127.40 4.80,213.60"/>
        <lane id="A1A2_1" index="1" speed="11.11" length="86.20" shape="1.60,127.40 1.60,213.60"/>
    </edge>
    <edge id="A1B1" from="A1" to="B1" priority="-1">
        <lane id="A1B1_0" index="0" speed="11.11" length="75.20" shape="17.40,105.20 92.60,105.20"/>
        <lane id="A1B1_1" index="1" speed="11.11" length="75.20" shape="17.40,108.40 92.60,108.40"/>
    </edge>
    <edge id="A2A1" from="A2" to="A1" priority="-1">
        <lane id="A2A1_0" index="0" speed="11.11" length="86.20" shape="-4.80,213.60 -4.80,127.40"/>
        <lane id="A2A1_1" index="1" speed="11.11" length="86.20" shape="-1.60,213.60 -1.60,127.40"/>
    </edge>
    <edge id="A2B2" from="A2" to="B2" priority="-1">
        <lane id="A2B2_0" index="0" speed="11.11" length="86.20" shape="6.40,215.20 92.60,215.20"/>
        <lane id="A2B2_1" index="1" speed="11.11" length="86.20" shape="6.40,218.40 92.60,218.40"/>
    </edge>
    <edge id="B0A0" from="B0" to="A0" priority="-1">
        <lane id="B0A0_0" index="0" speed="11.11" length="86.20" shape="92.60,4.80 6.40,4.80"/>
        <lane id="B0A0_1" index="1" speed="11.11" length="86.20" shape="92.60,1.60 6.40,1.60"/>
    </edge>
    <edge id="B0B1" from="B0" to="B1" priority="-1">
        <lane id="B0B1_0" index="0" speed="11.11" length="75.20" shape="114.80,17.40 114.80,92.60"/>
        <lane id="B0B1_1" index="1" speed="11.11" length="75.20" shape="111.60,17.40 111.60,92.60"/>
    </edge>
    <edge id="B0C0" from="B0" to="C0" priority="-1">
        <lane id="B0C0_0" index="0" speed="11.11" length="86.20" shape="127.40,-4.80 213.60,-4.80"/>
        <lane id="B0C0_1" index="1" speed="11.11" length="86.20" shape="127.40,-1.60 213.60,-1.60"/>
    </edge>
    <edge id="B1A1" from="B1" to="A1" priority="-1">
        <lane id="B1A1_0" index="0" speed="11.11" length="75.20" shape="92.60,114.80 17.40,114.80"/>
        <lane id="B1A1_1" index="1" speed="11.11" length="75.20" shape="92.60,111.60 17.40,111.60"/>
    </edge>
    <edge id="B1B0" from="B1" to="B0" priority="-1">
        <lane id="B1B0_0" index="0" speed="11.11" length="75.20" shape="105.20,92.60 105.20,17.40"/>
        <lane id="B1B0_1" index="1" speed="11.11" length="75.20" shape="108.40,92.60 108.40,17.40"/>
    </edge>
    <edge id="B1B2" from="B1" to="B2" priority="-1">
        <lane id="B1B2_0" index="0" speed="11.11" length="75.20" shape="114.80,127.40 114.80,202.60"/>
        <lane id="B1B2_1" index="1" speed="11.11" length="75.20" shape="111.60,127.40 111.60,202.60"/>
    </edge>
    <edge id="B1C1" from="B1" to="C1" priority="-1">
        <lane id="B1C1_0" index="0" speed="11.11" length="75.20" shape="127.40,105.20 202.60,105.20"/>
        <lane id="B1C1_1" index="1" speed="11.11" length="75.20" shape="127.40,108.40 202.60,108.40"/>
    </edge>
    <edge id="B2A2" from="B2" to="A2" priority="-1">
        <lane id="B2A2_0" index="0" speed="11.11" length="86.20" shape="92.60,224.80 6.40,224.80"/>
        <lane id="B2A2_1" index="1" speed="11.11" length="86.20" shape="92.60,221.60 6.40,221.60"/>
    </edge>
    <edge id="B2B1" from="B2" to="B1" priority="-1">
        <lane id="B2B1_0" index="0" speed="11.11" length="75.20" shape="105.20,202.60 105.20,127.40"/>
        <lane id="B2B1_1" index="1" speed="11.11" length="75.20" shape="108.40,202.60 108.40,127.40"/>
    </edge>
    <edge id="B2C2" from="B2" to="C2" priority="-1">
        <lane id="B2C2_0" index="0" speed="11.11" length="86.20" shape="127.40,215.20 213.60,215.20"/>
        <lane id="B2C2_1" index="1" speed="11.11" length="86.20" shape="127.40,218.40 213.60,218.40"/>
    </edge>
    <edge id="C0B0" from="C0" to="B0" priority="-1">
        <lane id="C0B0_0" index="0" speed="11.11" length="86.20" shape="213.60,4.80 127.40,4.80"/>
        <lane id="C0B0_1" index="1" speed="11.11" length="86.20" shape="213.60,1.60 127.40,1.60"/>
    </edge>
    <edge id="C0C1" from="C0" to="C1" priority="-1">
        <lane id="C0C1_0" index="0" speed="11.11" length="86.20" shape="224.80,6.40 224.80,92.60"/>
        <lane id="C0C1_1" index="1" speed="11.11" length="86.20" shape="221.60,6.40 221.60,92.60"/>
    </edge>
    <edge id="C1B1" from="C1" to="B1" priority="-1">
        <lane id="C1B1_0" index="0" speed="11.11" length="75.20" shape="202.60,114.80 127.40,114.80"/>
        <lane id="C1B1_1" index="1" speed="11.11" length="75.20" shape="202.60,111.60 127.40,111.60"/>
    </edge>
    <edge id="C1C0" from="C1" to="C0" priority="-1">
        <lane id="C1C0_0" index="0" speed="11.11" length="86.20" shape="215.20,92.60 215.20,6.40"/>
        <lane id="C1C0_1" index="1" speed="11.11" length="86.20" shape="218.40,92.60 218.40,6.40"/>
    </edge>
    <edge id="C1C2" from="C1" to="C2" priority="-1">
        <lane id="C1C2_0" index="0" speed="11.11" length="86.20" shape="224.80,127.40 224.80,213.60"/>
        <lane id="C1C2_1" index="1" speed="11.11" length="86.20" shape="221.60,127.40 221.60,213.60"/>
    </edge>
    <edge id="C2B2" from="C2" to="B2" priority="-1">
        <lane id="C2B2_0" index="0" speed="11.11" length="86.20" shape="213.60,224.80 127.40,224.80"/>
        <lane id="C2B2_1" index="1" speed="11.11" length="86.20" shape="213.60,221.60 127.40,221.60"/>
    </edge>
    <edge id="C2C1" from="C2" to="C1" priority="-1">
        <lane id="C2C1_0" index="0" speed="11.11" length="86.20" shape="215.20,213.60 215.20,127.40"/>
        <lane id="C2C1_1" index="1" speed="11.11" length="86.20" shape="218.40,213.60 218.40,127.40"/>
    </edge>

    <tlLogic id="A0" type="static" programID="0" offset="0">
        <phase duration="90" state="GGGG"/>
    </tlLogic>
    <tlLogic id="A1" type="static" programID="0" offset="0">
        <phase duration="41" state="GGgrrrGGG"/>
        <phase duration="3"  state="yyyrrryyy"/>
        <phase duration="1"  state="rrrrrrrrr"/>
        <phase duration="41" state="rrrGGGGrr"/>
        <phase duration="3"  state="rrryyyyrr"/>
        <phase duration="1"  state="rrrrrrrrr"/>
    </tlLogic>
    <tlLogic id="A2" type="static" programID="0" offset="0">
        <phase duration="90" state="GGGG"/>
    </tlLogic>
    <tlLogic id="B0" type="static" programID="0" offset="0">
        <phase duration="41" state="rrrGGGGGg"/>
        <phase duration="3"  state="rrryyyyyy"/>
        <phase duration="1"  state="rrrrrrrrr"/>
        <phase duration="41" state="GGGGrrrrr"/>
        <phase duration="3"  state="yyyyrrrrr"/>
        <phase duration="1"  state="rrrrrrrrr"/>
    </tlLogic>
    <tlLogic id="B1" type="static" programID="0" offset="0">
        <phase duration="41" state="GGGgrrrrGGGgrrrr"/>
        <phase duration="3"  state="yyyyrrrryyyyrrrr"/>
        <phase duration="1"  state="rrrrrrrrrrrrrrrr"/>
        <phase duration="41" state="rrrrGGGgrrrrGGGg"/>
        <phase duration="3"  state="rrrryyyyrrrryyyy"/>
        <phase duration="1"  state="rrrrrrrrrrrrrrrr"/>
    </tlLogic>
    <tlLogic id="B2" type="static" programID="0" offset="0">
        <phase duration="41" state="GGgrrrGGG"/>
        <phase duration="3"  state="yyyrrryyy"/>
        <phase duration="1"  state="rrrrrrrrr"/>
        <phase duration="41" state="rrrGGGGrr"/>
        <phase duration="3"  state="rrryyyyrr"/>
        <phase duration="1"  state="rrrrrrrrr"/>
    </tlLogic>
    <tlLogic id="C0" type="static" programID="0" offset="0">
        <phase duration="90" state="GGGG"/>
    </tlLogic>
    <tlLogic id="C1" type="static" programID="0" offset="0">
        <phase duration="41" state="GGGGGgrrr"/>
        <phase duration="3"  state="yyyyyyrrr"/>
        <phase duration="1"  state="rrrrrrrrr"/>
        <phase duration="41" state="GrrrrrGGG"/>
        <phase duration="3"  state="yrrrrryyy"/>
        <phase duration="1"  state="rrrrrrrrr"/>
    </tlLogic>
    <tlLogic id="C2" type="static" programID="0" offset="0">
        <phase duration="90" state="GGGG"/>
    </tlLogic>

    <junction id="A0" type="traffic_light" x="0.00" y="0.00" incLanes="A1A0_0 A1A0_1 B0A0_0 B0A0_1" intLanes=":A0_0_0 :A0_0_1 :A0_2_0 :A0_2_1" shape="-6.40,6.40 6.40,6.40 6.40,-6.40 2.49,-6.04 -0.71,-4.98 -3.20,-3.20 -4.98,-0.71 -6.04,2.49" radius="11.00">
        <request index="0" response="0000" foes="0000" cont="0"/>
        <request index="1" response="0000" foes="0000" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>
    <junction id="A1" type="traffic_light" x="0.00" y="110.00" incLanes="A2A1_0 A2A1_1 B1A1_0 B1A1_1 A0A1_0 A0A1_1" intLanes=":A1_0_0 :A1_0_1 :A1_9_0 :A1_3_0 :A1_3_1 :A1_5_0 :A1_6_0 :A1_7_0 :A1_7_1" shape="-6.40,127.40 6.40,127.40 6.71,124.04 7.62,121.29 9.15,119.15 11.29,117.62 14.04,116.71 17.40,116.40 17.40,103.60 14.04,103.29 11.29,102.38 9.15,100.85 7.62,98.71 6.71,95.96 6.40,92.60 -6.40,92.60" radius="11.00">
        <request index="0" response="000000000" foes="000100000" cont="0"/>
        <request index="1" response="000000000" foes="000100000" cont="0"/>
        <request index="2" response="110000000" foes="110100000" cont="1"/>
        <request index="3" response="110000000" foes="110000000" cont="0"/>
        <request index="4" response="110000000" foes="110000000" cont="0"/>
        <request index="5" response="110000111" foes="110000111" cont="0"/>
        <request index="6" response="000000000" foes="000000000" cont="0"/>
        <request index="7" response="000000000" foes="000111100" cont="0"/>
        <request index="8" response="000000000" foes="000111100" cont="0"/>
    </junction>
    <junction id="A2" type="traffic_light" x="0.00" y="220.00" incLanes="B2A2_0 B2A2_1 A1A2_0 A1A2_1" intLanes=":A2_0_0 :A2_0_1 :A2_2_0 :A2_2_1" shape="6.40,226.40 6.40,213.60 -6.40,213.60 -6.04,217.51 -4.98,220.71 -3.20,223.20 -0.71,224.98 2.49,226.04" radius="11.00">
        <request index="0" response="0000" foes="0000" cont="0"/>
        <request index="1" response="0000" foes="0000" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>
    <junction id="B0" type="traffic_light" x="110.00" y="0.00" incLanes="B1B0_0 B1B0_1 C0B0_0 C0B0_1 A0B0_0 A0B0_1" intLanes=":B0_0_0 :B0_0_1 :B0_2_0 :B0_3_0 :B0_4_0 :B0_4_1 :B0_6_0 :B0_6_1 :B0_9_0" shape="103.60,17.40 116.40,17.40 116.71,14.04 117.62,11.29 119.15,9.15 121.29,7.62 124.04,6.71 127.40,6.40 127.40,-6.40 92.60,-6.40 92.60,6.40 95.96,6.71 98.71,7.62 100.85,9.15 102.38,11.29 103.29,14.04" radius="11.00">
        <request index="0" response="000110000" foes="000110000" cont="0"/>
        <request index="1" response="000110000" foes="000110000" cont="0"/>
        <request index="2" response="111110000" foes="111110000" cont="0"/>
        <request index="3" response="000000000" foes="000000000" cont="0"/>
        <request index="4" response="000000000" foes="100000111" cont="0"/>
        <request index="5" response="000000000" foes="100000111" cont="0"/>
        <request index="6" response="000000000" foes="000000100" cont="0"/>
        <request index="7" response="000000000" foes="000000100" cont="0"/>
        <request index="8" response="000110000" foes="000110100" cont="1"/>
    </junction>
    <junction id="B1" type="traffic_light" x="110.00" y="110.00" incLanes="B2B1_0 B2B1_1 C1B1_0 C1B1_1 B0B1_0 B0B1_1 A1B1_0 A1B1_1" intLanes=":B1_0_0 :B1_1_0 :B1_1_1 :B1_16_0 :B1_4_0 :B1_5_0 :B1_5_1 :B1_17_0 :B1_8_0 :B1_9_0 :B1_9_1 :B1_18_0 :B1_12_0 :B1_13_0 :B1_13_1 :B1_19_0" shape="103.60,127.40 116.40,127.40 116.71,124.04 117.62,121.29 119.15,119.15 121.29,117.62 124.04,116.71 127.40,116.40 127.40,103.60 124.04,103.29 121.29,102.38 119.15,100.85 117.62,98.71 116.71,95.96 116.40,92.60 103.60,92.60 103.29,95.96 102.38,98.71 100.85,100.85 98.71,102.38 95.96,103.29 92.60,103.60 92.60,116.40 95.96,116.71 98.71,117.62 100.85,119.15 102.38,121.29 103.29,124.04" radius="11.00">
        <request index="0"  response="0000000000000000" foes="0000000001100000" cont="0"/>
        <request index="1"  response="1000000000000000" foes="1111100011100000" cont="0"/>
        <request index="2"  response="1000000010000000" foes="1111100011100000" cont="0"/>
        <request index="3"  response="1000011010000000" foes="1110011011100000" cont="1"/>
        <request index="4"  response="0000011000000000" foes="0000011000000000" cont="0"/>
        <request index="5"  response="0000111000001111" foes="1000111000001111" cont="0"/>
        <request index="6"  response="0000111000001111" foes="1000111000001111" cont="0"/>
        <request index="7"  response="0110111000001110" foes="0110111000001110" cont="1"/>
        <request index="8"  response="0000000000000000" foes="0110000000000000" cont="0"/>
        <request index="9"  response="0000000010000000" foes="1110000011111000" cont="0"/>
        <request index="10" response="1000000010000000" foes="1110000011111000" cont="0"/>
        <request index="11" response="1000000010000110" foes="1110000011100110" cont="1"/>
        <request index="12" response="0000000000000110" foes="0000000000000110" cont="0"/>
        <request index="13" response="0000111100001110" foes="0000111110001110" cont="0"/>
        <request index="14" response="0000111100001110" foes="0000111110001110" cont="0"/>
        <request index="15" response="0000111001101110" foes="0000111001101110" cont="1"/>
    </junction>
    <junction id="B2" type="traffic_light" x="110.00" y="220.00" incLanes="C2B2_0 C2B2_1 B1B2_0 B1B2_1 A2B2_0 A2B2_1" intLanes=":B2_0_0 :B2_0_1 :B2_9_0 :B2_3_0 :B2_3_1 :B2_5_0 :B2_6_0 :B2_7_0 :B2_7_1" shape="127.40,226.40 127.40,213.60 124.04,213.29 121.29,212.38 119.15,210.85 117.62,208.71 116.71,205.96 116.40,202.60 103.60,202.60 103.29,205.96 102.38,208.71 100.85,210.85 98.71,212.38 95.96,213.29 92.60,213.60 92.60,226.40" radius="11.00">
        <request index="0" response="000000000" foes="000100000" cont="0"/>
        <request index="1" response="000000000" foes="000100000" cont="0"/>
        <request index="2" response="110000000" foes="110100000" cont="1"/>
        <request index="3" response="110000000" foes="110000000" cont="0"/>
        <request index="4" response="110000000" foes="110000000" cont="0"/>
        <request index="5" response="110000111" foes="110000111" cont="0"/>
        <request index="6" response="000000000" foes="000000000" cont="0"/>
        <request index="7" response="000000000" foes="000111100" cont="0"/>
        <request index="8" response="000000000" foes="000111100" cont="0"/>
    </junction>
    <junction id="C0" type="traffic_light" x="220.00" y="0.00" incLanes="C1C0_0 C1C0_1 B0C0_0 B0C0_1" intLanes=":C0_0_0 :C0_0_1 :C0_2_0 :C0_2_1" shape="213.60,6.40 226.40,6.40 226.04,2.49 224.98,-0.71 223.20,-3.20 220.71,-4.98 217.51,-6.04 213.60,-6.40" radius="11.00">
        <request index="0" response="0000" foes="0000" cont="0"/>
        <request index="1" response="0000" foes="0000" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>
    <junction id="C1" type="traffic_light" x="220.00" y="110.00" incLanes="C2C1_0 C2C1_1 C0C1_0 C0C1_1 B1C1_0 B1C1_1" intLanes=":C1_0_0 :C1_1_0 :C1_1_1 :C1_3_0 :C1_3_1 :C1_9_0 :C1_6_0 :C1_6_1 :C1_8_0" shape="213.60,127.40 226.40,127.40 226.40,92.60 213.60,92.60 213.29,95.96 212.38,98.71 210.85,100.85 208.71,102.38 205.96,103.29 202.60,103.60 202.60,116.40 205.96,116.71 208.71,117.62 210.85,119.15 212.38,121.29 213.29,124.04" radius="11.00">
        <request index="0" response="000000000" foes="000000000" cont="0"/>
        <request index="1" response="000000000" foes="111100000" cont="0"/>
        <request index="2" response="000000000" foes="111100000" cont="0"/>
        <request index="3" response="000000000" foes="100000000" cont="0"/>
        <request index="4" response="000000000" foes="100000000" cont="0"/>
        <request index="5" response="000000110" foes="100000110" cont="1"/>
        <request index="6" response="000000110" foes="000000110" cont="0"/>
        <request index="7" response="000000110" foes="000000110" cont="0"/>
        <request index="8" response="000111110" foes="000111110" cont="0"/>
    </junction>
    <junction id="C2" type="traffic_light" x="220.00" y="220.00" incLanes="C1C2_0 C1C2_1 B2C2_0 B2C2_1" intLanes=":C2_0_0 :C2_0_1 :C2_2_0 :C2_2_1" shape="226.40,213.60 213.60,213.60 213.60,226.40 217.51,226.04 220.71,224.98 223.20,223.20 224.98,220.71 226.04,217.51" radius="11.00">
        <request index="0" response="0000" foes="0000" cont="0"/>
        <request index="1" response="0000" foes="0000" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>

    <junction id=":A1_9_0" type="internal" x="-0.92" y="120.94" incLanes=":A1_2_0 A0A1_0 A0A1_1" intLanes=":A1_5_0 :A1_7_0 :A1_7_1"/>
    <junction id=":B0_9_0" type="internal" x="99.06" y="-0.92" incLanes=":B0_8_0 C0B0_0 C0B0_1" intLanes=":B0_2_0 :B0_4_0 :B0_4_1"/>
    <junction id=":B1_16_0" type="internal" x="109.08" y="120.94" incLanes=":B1_3_0 B0B1_0 B0B1_1" intLanes=":B1_5_0 :B1_5_1 :B1_7_0 :B1_8_0 :B1_9_0 :B1_9_1 :B1_13_0 :B1_13_1 :B1_15_0"/>
    <junction id=":B1_17_0" type="internal" x="120.94" y="110.92" incLanes=":B1_7_0 A1B1_0 A1B1_1" intLanes=":B1_1_0 :B1_1_1 :B1_3_0 :B1_9_0 :B1_9_1 :B1_11_0 :B1_12_0 :B1_13_0 :B1_13_1"/>
    <junction id=":B1_18_0" type="internal" x="110.92" y="99.06" incLanes=":B1_11_0 B2B1_0 B2B1_1" intLanes=":B1_0_0 :B1_1_0 :B1_1_1 :B1_5_0 :B1_5_1 :B1_7_0 :B1_13_0 :B1_13_1 :B1_15_0"/>
    <junction id=":B1_19_0" type="internal" x="99.06" y="109.08" incLanes=":B1_15_0 C1B1_0 C1B1_1" intLanes=":B1_1_0 :B1_1_1 :B1_3_0 :B1_4_0 :B1_5_0 :B1_5_1 :B1_9_0 :B1_9_1 :B1_11_0"/>
    <junction id=":B2_9_0" type="internal" x="120.94" y="220.92" incLanes=":B2_2_0 A2B2_0 A2B2_1" intLanes=":B2_5_0 :B2_7_0 :B2_7_1"/>
    <junction id=":C1_9_0" type="internal" x="220.92" y="99.06" incLanes=":C1_5_0 C2C1_0 C2C1_1" intLanes=":C1_1_0 :C1_1_1 :C1_8_0"/>

    <connection from="A0A1" to="A1B1" fromLane="0" toLane="0" via=":A1_6_0" tl="A1" linkIndex="6" dir="r" state="O"/>
    <connection from="A0A1" to="A1A2" fromLane="0" toLane="0" via=":A1_7_0" tl="A1" linkIndex="7" dir="s" state="O"/>
    <connection from="A0A1" to="A1A2" fromLane="1" toLane="1" via=":A1_7_1" tl="A1" linkIndex="8" dir="s" state="O"/>
    <connection from="A0B0" to="B0C0" fromLane="0" toLane="0" via=":B0_6_0" tl="B0" linkIndex="6" dir="s" state="O"/>
    <connection from="A0B0" to="B0C0" fromLane="1" toLane="1" via=":B0_6_1" tl="B0" linkIndex="7" dir="s" state="O"/>
    <connection from="A0B0" to="B0B1" fromLane="1" toLane="1" via=":B0_8_0" tl="B0" linkIndex="8" dir="l" state="o"/>
    <connection from="A1A0" to="A0B0" fromLane="0" toLane="0" via=":A0_0_0" tl="A0" linkIndex="0" dir="l" state="O"/>
    <connection from="A1A0" to="A0B0" fromLane="1" toLane="1" via=":A0_0_1" tl="A0" linkIndex="1" dir="l" state="O"/>
    <connection from="A1A2" to="A2B2" fromLane="0" toLane="0" via=":A2_2_0" tl="A2" linkIndex="2" dir="r" state="O"/>
    <connection from="A1A2" to="A2B2" fromLane="1" toLane="1" via=":A2_2_1" tl="A2" linkIndex="3" dir="r" state="O"/>
    <connection from="A1B1" to="B1B0" fromLane="0" toLane="0" via=":B1_12_0" tl="B1" linkIndex="12" dir="r" state="o"/>
    <connection from="A1B1" to="B1C1" fromLane="0" toLane="0" via=":B1_13_0" tl="B1" linkIndex="13" dir="s" state="o"/>
    <connection from="A1B1" to="B1C1" fromLane="1" toLane="1" via=":B1_13_1" tl="B1" linkIndex="14" dir="s" state="o"/>
    <connection from="A1B1" to="B1B2" fromLane="1" toLane="1" via=":B1_15_0" tl="B1" linkIndex="15" dir="l" state="o"/>
    <connection from="A2A1" to="A1A0" fromLane="0" toLane="0" via=":A1_0_0" tl="A1" linkIndex="0" dir="s" state="O"/>
    <connection from="A2A1" to="A1A0" fromLane="1" toLane="1" via=":A1_0_1" tl="A1" linkIndex="1" dir="s" state="O"/>
    <connection from="A2A1" to="A1B1" fromLane="1" toLane="1" via=":A1_2_0" tl="A1" linkIndex="2" dir="l" state="o"/>
    <connection from="A2B2" to="B2B1" fromLane="0" toLane="0" via=":B2_6_0" tl="B2" linkIndex="6" dir="r" state="O"/>
    <connection from="A2B2" to="B2C2" fromLane="0" toLane="0" via=":B2_7_0" tl="B2" linkIndex="7" dir="s" state="O"/>
    <connection from="A2B2" to="B2C2" fromLane="1" toLane="1" via=":B2_7_1" tl="B2" linkIndex="8" dir="s" state="O"/>
    <connection from="B0A0" to="A0A1" fromLane="0" toLane="0" via=":A0_2_0" tl="A0" linkIndex="2" dir="r" state="O"/>
    <connection from="B0A0" to="A0A1" fromLane="1" toLane="1" via=":A0_2_1" tl="A0" linkIndex="3" dir="r" state="O"/>
    <connection from="B0B1" to="B1C1" fromLane="0" toLane="0" via=":B1_8_0" tl="B1" linkIndex="8" dir="r" state="O"/>
    <connection from="B0B1" to="B1B2" fromLane="0" toLane="0" via=":B1_9_0" tl="B1" linkIndex="9" dir="s" state="O"/>
    <connection from="B0B1" to="B1B2" fromLane="1" toLane="1" via=":B1_9_1" tl="B1" linkIndex="10" dir="s" state="O"/>
    <connection from="B0B1" to="B1A1" fromLane="1" toLane="1" via=":B1_11_0" tl="B1" linkIndex="11" dir="l" state="o"/>
    <connection from="B0C0" to="C0C1" fromLane="0" toLane="0" via=":C0_2_0" tl="C0" linkIndex="2" dir="l" state="O"/>
    <connection from="B0C0" to="C0C1" fromLane="1" toLane="1" via=":C0_2_1" tl="C0" linkIndex="3" dir="l" state="O"/>
    <connection from="B1A1" to="A1A2" fromLane="0" toLane="0" via=":A1_3_0" tl="A1" linkIndex="3" dir="r" state="o"/>
    <connection from="B1A1" to="A1A2" fromLane="1" toLane="1" via=":A1_3_1" tl="A1" linkIndex="4" dir="r" state="o"/>
    <connection from="B1A1" to="A1A0" fromLane="1" toLane="1" via=":A1_5_0" tl="A1" linkIndex="5" dir="l" state="o"/>
    <connection from="B1B0" to="B0A0" fromLane="0" toLane="0" via=":B0_0_0" tl="B0" linkIndex="0" dir="r" state="o"/>
    <connection from="B1B0" to="B0A0" fromLane="1" toLane="1" via=":B0_0_1" tl="B0" linkIndex="1" dir="r" state="o"/>
    <connection from="B1B0" to="B0C0" fromLane="1" toLane="1" via=":B0_2_0" tl="B0" linkIndex="2" dir="l" state="o"/>
    <connection from="B1B2" to="B2C2" fromLane="0" toLane="0" via=":B2_3_0" tl="B2" linkIndex="3" dir="r" state="o"/>
    <connection from="B1B2" to="B2C2" fromLane="1" toLane="1" via=":B2_3_1" tl="B2" linkIndex="4" dir="r" state="o"/>
    <connection from="B1B2" to="B2A2" fromLane="1" toLane="1" via=":B2_5_0" tl="B2" linkIndex="5" dir="l" state="o"/>
    <connection from="B1C1" to="C1C0" fromLane="0" toLane="0" via=":C1_6_0" tl="C1" linkIndex="6" dir="r" state="o"/>
    <connection from="B1C1" to="C1C0" fromLane="1" toLane="1" via=":C1_6_1" tl="C1" linkIndex="7" dir="r" state="o"/>
    <connection from="B1C1" to="C1C2" fromLane="1" toLane="1" via=":C1_8_0" tl="C1" linkIndex="8" dir="l" state="o"/>
    <connection from="B2A2" to="A2A1" fromLane="0" toLane="0" via=":A2_0_0" tl="A2" linkIndex="0" dir="l" state="O"/>
    <connection from="B2A2" to="A2A1" fromLane="1" toLane="1" via=":A2_0_1" tl="A2" linkIndex="1" dir="l" state="O"/>
    <connection from="B2B1" to="B1A1" fromLane="0" toLane="0" via=":B1_0_0" tl="B1" linkIndex="0" dir="r" state="O"/>
    <connection from="B2B1" to="B1B0" fromLane="0" toLane="0" via=":B1_1_0" tl="B1" linkIndex="1" dir="s" state="O"/>
    <connection from="B2B1" to="B1B0" fromLane="1" toLane="1" via=":B1_1_1" tl="B1" linkIndex="2" dir="s" state="O"/>
    <connection from="B2B1" to="B1C1" fromLane="1" toLane="1" via=":B1_3_0" tl="B1" linkIndex="3" dir="l" state="o"/>
    <connection from="B2C2" to="C2C1" fromLane="0" toLane="0" via=":C2_2_0" tl="C2" linkIndex="2" dir="r" state="O"/>
    <connection from="B2C2" to="C2C1" fromLane="1" toLane="1" via=":C2_2_1" tl="C2" linkIndex="3" dir="r" state="O"/>
    <connection from="C0B0" to="B0B1" fromLane="0" toLane="0" via=":B0_3_0" tl="B0" linkIndex="3" dir="r" state="O"/>
    <connection from="C0B0" to="B0A0" fromLane="0" toLane="0" via=":B0_4_0" tl="B0" linkIndex="4" dir="s" state="O"/>
    <connection from="C0B0" to="B0A0" fromLane="1" toLane="1" via=":B0_4_1" tl="B0" linkIndex="5" dir="s" state="O"/>
    <connection from="C0C1" to="C1C2" fromLane="0" toLane="0" via=":C1_3_0" tl="C1" linkIndex="3" dir="s" state="O"/>
    <connection from="C0C1" to="C1C2" fromLane="1" toLane="1" via=":C1_3_1" tl="C1" linkIndex="4" dir="s" state="O"/>
    <connection from="C0C1" to="C1B1" fromLane="1" toLane="1" via=":C1_5_0" tl="C1" linkIndex="5" dir="l" state="o"/>
    <connection from="C1B1" to="B1B2" fromLane="0" toLane="0" via=":B1_4_0" tl="B1" linkIndex="4" dir="r" state="o"/>
    <connection from="C1B1" to="B1A1" fromLane="0" toLane="0" via=":B1_5_0" tl="B1" linkIndex="5" dir="s" state="o"/>
    <connection from="C1B1" to="B1A1" fromLane="1" toLane="1" via=":B1_5_1" tl="B1" linkIndex="6" dir="s" state="o"/>
    <connection from="C1B1" to="B1B0" fromLane="1" toLane="1" via=":B1_7_0" tl="B1" linkIndex="7" dir="l" state="o"/>
    <connection from="C1C0" to="C0B0" fromLane="0" toLane="0" via=":C0_0_0" tl="C0" linkIndex="0" dir="r" state="O"/>
    <connection from="C1C0" to="C0B0" fromLane="1" toLane="1" via=":C0_0_1" tl="C0" linkIndex="1" dir="r" state="O"/>
    <connection from="C1C2" to="C2B2" fromLane="0" toLane="0" via=":C2_0_0" tl="C2" linkIndex="0" dir="l" state="O"/>
    <connection from="C1C2" to="C2B2" fromLane="1" toLane="1" via=":C2_0_1" tl="C2" linkIndex="1" dir="l" state="O"/>
    <connection from="C2B2" to="B2A2" fromLane="0" toLane="0" via=":B2_0_0" tl="B2" linkIndex="0" dir="s" state="O"/>
    <connection from="C2B2" to="B2A2" fromLane="1" toLane="1" via=":B2_0_1" tl="B2" linkIndex="1" dir="s" state="O"/>
    <connection from="C2B2" to="B2B1" fromLane="1" toLane="1" via=":B2_2_0" tl="B2" linkIndex="2" dir="l" state="o"/>
    <connection from="C2C1" to="C1B1" fromLane="0" toLane="0" via=":C1_0_0" tl="C1" linkIndex="0" dir="r" state="O"/>
    <connection from="C2C1" to="C1C0" fromLane="0" toLane="0" via=":C1_1_0" tl="C1" linkIndex="1" dir="s" state="O"/>
    <connection from="C2C1" to="C1C0" fromLane="1" toLane="1" via=":C1_1_1" tl="C1" linkIndex="2" dir="s" state="O"/>

    <connection from=":A0_0" to="A0B0" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":A0_0" to="A0B0" fromLane="1" toLane="1" dir="l" state="M"/>
    <connection from=":A0_2" to="A0A1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":A0_2" to="A0A1" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":A1_0" to="A1A0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":A1_0" to="A1A0" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":A1_2" to="A1B1" fromLane="0" toLane="1" via=":A1_9_0" dir="l" state="m"/>
    <connection from=":A1_9" to="A1B1" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":A1_3" to="A1A2" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":A1_3" to="A1A2" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":A1_5" to="A1A0" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":A1_6" to="A1B1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":A1_7" to="A1A2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":A1_7" to="A1A2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":A2_0" to="A2A1" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":A2_0" to="A2A1" fromLane="1" toLane="1" dir="l" state="M"/>
    <connection from=":A2_2" to="A2B2" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":A2_2" to="A2B2" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":B0_0" to="B0A0" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":B0_0" to="B0A0" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":B0_2" to="B0C0" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":B0_3" to="B0B1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":B0_4" to="B0A0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":B0_4" to="B0A0" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":B0_6" to="B0C0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":B0_6" to="B0C0" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":B0_8" to="B0B1" fromLane="0" toLane="1" via=":B0_9_0" dir="l" state="m"/>
    <connection from=":B0_9" to="B0B1" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":B1_0" to="B1A1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":B1_1" to="B1B0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":B1_1" to="B1B0" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":B1_3" to="B1C1" fromLane="0" toLane="1" via=":B1_16_0" dir="l" state="m"/>
    <connection from=":B1_16" to="B1C1" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":B1_4" to="B1B2" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":B1_5" to="B1A1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":B1_5" to="B1A1" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":B1_7" to="B1B0" fromLane="0" toLane="1" via=":B1_17_0" dir="l" state="m"/>
    <connection from=":B1_17" to="B1B0" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":B1_8" to="B1C1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":B1_9" to="B1B2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":B1_9" to="B1B2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":B1_11" to="B1A1" fromLane="0" toLane="1" via=":B1_18_0" dir="l" state="m"/>
    <connection from=":B1_18" to="B1A1" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":B1_12" to="B1B0" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":B1_13" to="B1C1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":B1_13" to="B1C1" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":B1_15" to="B1B2" fromLane="0" toLane="1" via=":B1_19_0" dir="l" state="m"/>
    <connection from=":B1_19" to="B1B2" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":B2_0" to="B2A2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":B2_0" to="B2A2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":B2_2" to="B2B1" fromLane="0" toLane="1" via=":B2_9_0" dir="l" state="m"/>
    <connection from=":B2_9" to="B2B1" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":B2_3" to="B2C2" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":B2_3" to="B2C2" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":B2_5" to="B2A2" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":B2_6" to="B2B1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":B2_7" to="B2C2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":B2_7" to="B2C2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":C0_0" to="C0B0" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C0_0" to="C0B0" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":C0_2" to="C0C1" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":C0_2" to="C0C1" fromLane="1" toLane="1" dir="l" state="M"/>
    <connection from=":C1_0" to="C1B1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C1_1" to="C1C0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C1_1" to="C1C0" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":C1_3" to="C1C2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C1_3" to="C1C2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":C1_5" to="C1B1" fromLane="0" toLane="1" via=":C1_9_0" dir="l" state="m"/>
    <connection from=":C1_9" to="C1B1" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":C1_6" to="C1C0" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C1_6" to="C1C0" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":C1_8" to="C1C2" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":C2_0" to="C2B2" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":C2_0" to="C2B2" fromLane="1" toLane="1" dir="l" state="M"/>
    <connection from=":C2_2" to="C2C1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C2_2" to="C2C1" fromLane="1" toLane="1" dir="r" state="M"/>

</net>
