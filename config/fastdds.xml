<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS defaults for the processes of a servo-sim run (set as FASTRTPS_DEFAULT_PROFILES_FILE by
  servo_sim.orchestration.domains unless you set your own). Only the reliable writers' heartbeat period
  changes: 3 s by default, which is how long a node that finished had to wait for the last
  acknowledgements (wait_for_all_acked) before it could exit. 50 ms ends a run seconds sooner and
  costs 20 small packets per second and writer.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="servo_sim_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
    <publisher profile_name="servo_sim_publisher" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
      </times>
    </publisher>
  </profiles>
</dds>
