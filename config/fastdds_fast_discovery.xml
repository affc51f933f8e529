<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS participant profile used by `rig`, `make demo` and the tests
     (FASTDDS_DEFAULT_PROFILES_FILE). The default initial announcements (5 every
     100 ms, then every 3 s) make late-joining processes wait up to ~3 s for each
     other; announcing 20 times every 50 ms brings discovery under a second. -->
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
  </profiles>
</dds>
