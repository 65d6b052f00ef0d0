<?xml version="1.0"?>
<!-- Vendored: only msg/TFMessage.msg of tf2_msgs (ros2/geometry2, jazzy), which the Python
     wheels do not ship; msg/TFMessage.json is its type description, hashed by
     rosidl_generator_type_description.calculate_type_hash. -->
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.4</version>
</package>
