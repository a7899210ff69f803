<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for every process of the graph: quick initial announcements so that a new
     process discovers the others in well under a second instead of several. Loaded through
     FASTDDS_DEFAULT_PROFILES_FILE by bringup.ros_environment(). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="drone_ltl_fast_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period><sec>0</sec><nanosec>50000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
          <leaseDuration><sec>5</sec></leaseDuration>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
