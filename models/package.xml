<?xml version="1.0"?>
<package format="2">
  <name>handwalk_models</name>
  <version>0.1.0</version>
  <description>The H7-class humanoid and the scenario worlds of handwalk.</description>
  <maintainer email="dev@handwalk.invalid">handwalk developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
