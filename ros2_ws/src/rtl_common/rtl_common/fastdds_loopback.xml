<?xml version="1.0" encoding="UTF-8"?>
<!--
  Loopback-only Fast DDS profile of the rtl stack (Fast DDS 2.14, loaded through
  FASTRTPS_DEFAULT_PROFILES_FILE by rtl_common.dds). Discovery and data stay on 127.0.0.1
  (UDPv4, whitelisted) and shared memory; the builtin transports, which would multicast on
  every interface, are disabled. Announcements are frequent so discovery takes < 0.2 s.
  UDP socket buffers are 4 MiB (the kernel clamps them to net.core.[rw]mem_max) and reliable
  writers send a heartbeat every 0.1 s (Fast DDS's default 3 s let a dropped sample fall out of a
  100-deep history before the reader asked for it again). rtl_common.dds holds the same numbers.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>rtl_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>rtl_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="rtl_loopback_participant" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports>
        <transport_id>rtl_udp_loopback</transport_id>
        <transport_id>rtl_shm</transport_id>
      </userTransports>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period>
              <sec>0</sec>
              <nanosec>100000000</nanosec>
            </period>
          </initialAnnouncements>
        </discovery_config>
        <metatrafficUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </initialPeersList>
      </builtin>
      <defaultUnicastLocatorList>
        <locator>
          <udpv4>
            <address>127.0.0.1</address>
          </udpv4>
        </locator>
      </defaultUnicastLocatorList>
    </rtps>
  </participant>
  <data_writer profile_name="rtl_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
