<?xml version="1.0"?>
<!-- Lets Drake's Parser resolve package://diablo_drake_models/... to this folder. -->
<package format="2">
  <name>diablo_drake_models</name>
  <version>0.1.0</version>
  <description>
    Model files of the DIABLO wheeled bipedal robot for Drake (diablo_drake).
  </description>
  <maintainer email="diablo-drake@example.com">diablo-drake</maintainer>
  <license>BSD-3-Clause</license>
</package>
