<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of a local run (ncs_testbed.ros.environment): UDP on the loopback interface
  only, no shared memory, no data sharing.

  Shared memory is what this profile exists to avoid: Fast DDS maps one segment per participant
  and one per port in /dev/shm, and a participant killed by SIGKILL leaves them there. Under
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, rmw_fastrtps (Jazzy) replaces the transports of any
  profile with its own shared-memory + UDP pair, and FASTDDS_BUILTIN_TRANSPORTS no longer
  applies, so a run selects SYSTEM_DEFAULT (rmw then leaves discovery and transports to this
  profile) and the profile confines discovery to localhost as LOCALHOST would: no multicast,
  unicast announcements to 127.0.0.1.
-->
<dds>
  <profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>loopback_udp</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <!-- Participant ids probed on 127.0.0.1: the loop's nodes, observers and test
             sessions of one domain (rmw_fastrtps uses 32 for LOCALHOST too). -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="ncs_testbed_localhost" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>loopback_udp</transport_id>
        </userTransports>
        <builtin>
          <!-- A participant that starts after another has sent its initial announcements
               learns of it only from its next periodic one (3 s by default): with the nodes
               of a lockstep run starting over a second or two, that left runs waiting up to
               3 s for discovery. Every 0.3 s bounds the wait; a participant announcement is
               one small datagram to each probed port of 127.0.0.1. -->
          <discovery_config>
            <leaseAnnouncement>
              <nanosec>300000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
          <!-- A unicast metatraffic locator and no multicast one: announcements go only to
               the initial peers. -->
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
      </rtps>
    </participant>

    <data_writer profile_name="ncs_testbed_writer" is_default_profile="true">
      <qos>
        <data_sharing>
          <kind>OFF</kind>
        </data_sharing>
      </qos>
      <!-- A reliable writer learns that its last samples arrived only from the acknowledgement
           of a heartbeat; with an asynchronous writer the one after the last sample can be the
           periodic one (3 s by default), so that waiting for the acknowledgement of the end of
           a run (the time owner's last /clock) took up to 1.4 s. Every 0.1 s bounds it, and
           the repair of a lost sample, at a few small datagrams a second per writer. -->
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
    <!-- The time owner's /clock (a profile named after a topic applies to its writers). The
         run ends when the recorder has acknowledged the last /clock, which the writer learns
         only from the acknowledgement of a heartbeat: with the default profile's 0.1 s that
         took 20-100 ms of every run, every 0.01 s it takes 7-16 ms. /clock carries at most
         100 messages a wall second, so its heartbeats cost nothing the loop would notice. -->
    <data_writer profile_name="/clock">
      <qos>
        <data_sharing>
          <kind>OFF</kind>
        </data_sharing>
      </qos>
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>10000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
    <data_reader profile_name="ncs_testbed_reader" is_default_profile="true">
      <qos>
        <data_sharing>
          <kind>OFF</kind>
        </data_sharing>
      </qos>
    </data_reader>
  </profiles>
</dds>
