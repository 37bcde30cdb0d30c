<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant defaults for the chugo_vehicle processes (docs/nodes.md, "DDS
  discovery"). Set as FASTRTPS_DEFAULT_PROFILES_FILE by chugo_vehicle/ros_env.py unless the
  environment names a profiles file of its own.

  Only the period of the participant announcements changes (3 s by default, here 0.25 s).
  With ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST a process started next to running ones was
  often matched only at a periodic announcement: in 3 of 12 trials after 1.4-3.0 s; with
  this file at most 0.30 s (bench/dds_discovery.py, bench/results/dds_discovery.json).
  Transports and locators are left to rmw_fastrtps, so discovery stays on loopback.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="chugo_vehicle_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>250000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
