<?xml version="1.0" encoding="UTF-8" ?>
<!--
  For ROS 2 nodes on Fast DDS (rmw_fastrtps_cpp, the default rmw) that talk to
  `collabtask ros2` (Cyclone DDS): export FASTDDS_DEFAULT_PROFILES_FILE=<this file>.
  Fast DDS 3 announces type objects that Cyclone DDS rejects for messages with
  fixed-size arrays (sensor_msgs/NavSatFix's position_covariance), so those
  topics never match; with type propagation off, topics match by type name as
  ROS 2 intends.  Messages without fixed arrays (PoseStamped, String, the
  collabtask_msgs and rmf_task_msgs types) match either way.  See docs/ros2.md.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="collabtask_interop" is_default_profile="true">
      <rtps>
        <propertiesPolicy>
          <properties>
            <property><name>fastdds.type_propagation</name><value>disabled</value></property>
          </properties>
        </propertiesPolicy>
      </rtps>
    </participant>
  </profiles>
</dds>
