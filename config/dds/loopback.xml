<?xml version="1.0" encoding="UTF-8" ?>
<!-- nmpc_ros's default DDS set-up: loopback only. Fast DDS 2.14 (the ROS wheels') reads this file through
     FASTRTPS_DEFAULT_PROFILES_FILE; `make` and `nmpc-ros` set it (see README "Security").
     Every participant gets UDPv4 on 127.0.0.1 and shared memory, and no builtin transport: no socket
     is bound to 0.0.0.0 or to another interface's address, and discovery is unicast to 127.0.0.1 (no
     multicast). Its locators are UDP on 127.0.0.1 only (defaultUnicastLocatorList), so the nodes' data
     goes by UDP on loopback: by shared memory it was not faster (README "Security"). Shared memory stays
     loaded for peers on Fast DDS's defaults, which announce shared-memory locators.
     ROS_AUTOMATIC_DISCOVERY_RANGE must not be LOCALHOST with this file: the rmw then adds a UDP transport
     of its own on every interface; SYSTEM_DEFAULT leaves the transports to this file. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>loopback_udp</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <!-- discovery probes the unicast ports of participant ids 0..31 on 127.0.0.1 -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="nmpc_ros_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>loopback_udp</transport_id>
          <transport_id>shm</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <!-- a participant that vanishes without saying goodbye (kill -9) is dropped after 4 s (default 20 s) -->
          <discovery_config>
            <leaseDuration><sec>4</sec></leaseDuration>
            <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
  </profiles>
</dds>
