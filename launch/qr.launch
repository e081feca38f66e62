<launch>
  <!-- The QR marker detector, the report's "OpenCV node": decodes the camera images of
       /my_robot/camera1/image_raw and publishes every symbol on /opencv/qr_data (the node
       uses the relative names image and qr_data; ~lockstep answers each image's stamp). -->
  <arg name="threshold" default="" doc="binarisation grey level; empty: config/qr.yaml's (the report's 50)"/>
  <arg name="stages" default="" doc="e.g. 'binary' for the report's pipeline alone; empty: config/qr.yaml's"/>

  <node pkg="progetto_esame" type="qr_detector" name="opencv" output="screen">
    <remap from="image" to="/my_robot/camera1/image_raw"/>
    <remap from="qr_data" to="/opencv/qr_data"/>
    <rosparam command="load" file="$(find progetto_esame)/config/qr.yaml"/>
    <param name="threshold" value="$(arg threshold)" if="$(eval arg('threshold') != '')"/>
    <param name="stages" value="$(arg stages)" if="$(eval arg('stages') != '')"/>
  </node>
</launch>
