<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS participant profile used by `rig`, `make demo` and the tests
     (FASTDDS_DEFAULT_PROFILES_FILE) when discovery is to stay on this host, the default.

     Transport: UDPv4 on 127.0.0.1 only, discovery by unicast to 127.0.0.1 (no
     multicast), no shared memory. Given ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST,
     rmw_fastrtps replaces a profile's transports with its own shared-memory + UDP pair,
     and Fast DDS's shared-memory transport can leave a process restarted after a SIGKILL
     matched but deaf (eProsima/Fast-DDS#5053, #5469): a restarted controller matched the
     plant and received nothing, 3 runs of 3. So `rig` and the tests run this profile
     with the range SYSTEM_DEFAULT, which rmw leaves to the profile; the profile alone
     keeps the graph on this host. Participants of other settings on this host (a
     `ros2 topic echo` with LOCALHOST or the default range) still discover it.

     Discovery and heartbeats: as config/fastdds_fast_discovery.xml (the profile used
     when another range is set), which says why. Keep the two alike. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>rotor_rig_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
        <!-- Initial peers without a port are tried at the ports of participants 0-31
             of the domain: a graph's processes on one host, with room to spare. -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="rotor_rig_localhost" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>rotor_rig_udp_loopback</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <initialAnnouncements>
              <count>20</count>
              <period><nanosec>50000000</nanosec></period>
            </initialAnnouncements>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="rotor_rig_writers" is_default_profile="true">
      <times>
        <heartbeat_period><sec>0</sec><nanosec>100000000</nanosec></heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
