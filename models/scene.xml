<mujoco model="twr scene">
  <include file="twr.xml"/>

  <statistic center="0 0 0.3" extent="1.0"/>

  <include file="stage.xml"/>
</mujoco>
