<?xml version="1.0" encoding="UTF-8" ?>
<!-- nmpc_ros on two hosts joined by one link, discovery without multicast (README "Several hosts").
     The same file serves both ends: it names the link's two addresses (here those of bench/multi_host.py:
     10.77.0.1 and 10.77.0.2; put yours in the four places below). Each participant binds UDPv4 only on
     the whitelisted address its host has, and discovery is unicast to both addresses' ports of
     participant ids 0..31 (initial peers, no multicast: the unicast locator below keeps Fast DDS from
     adding its default multicast one). No shared memory: two hosts share none, and two network
     namespaces on one machine would otherwise bypass the link through /dev/shm.
     Use with FASTRTPS_DEFAULT_PROFILES_FILE=<this file> ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>link_udp</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>10.77.0.1</address>
          <address>10.77.0.2</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="nmpc_ros_link" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>link_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <!-- a host that vanishes (cable, kill -9) is dropped after 4 s (default 20 s) -->
          <discovery_config>
            <leaseDuration><sec>4</sec></leaseDuration>
            <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
          </discovery_config>
          <!-- address 0.0.0.0: this host's whitelisted address -->
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>0.0.0.0</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>10.77.0.1</address></udpv4></locator>
            <locator><udpv4><address>10.77.0.2</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
