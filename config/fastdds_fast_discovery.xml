<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS participant profile used by `rig` (FASTDDS_DEFAULT_PROFILES_FILE) when a
     discovery range other than LOCALHOST is set, such as SUBNET to reach a rig on
     another computer; with LOCALHOST (the default) config/fastdds_localhost.xml, which
     has these settings and a loopback-only UDP transport, is used instead. The default initial announcements (5 every
     100 ms, then every 3 s) make late-joining processes wait up to ~3 s for each
     other; announcing 20 times every 50 ms brings discovery under a second.
     Writers heartbeat every 0.1 s instead of Fast DDS's 3 s: a reliable reader asks for
     a sample lost on the wire (a receive buffer overrun while its process was starved)
     only at a heartbeat, and a writer's 1000-sample history (2 s at 500 Hz, less in a
     fast lock-step run) may have dropped it by the next 3 s one: a rig monitor lost 6
     rows mid-run so, beside a test suite and two CPU hogs. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="rotor_rig_fast_discovery" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <initialAnnouncements>
              <count>20</count>
              <period><nanosec>50000000</nanosec></period>
            </initialAnnouncements>
          </discovery_config>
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
