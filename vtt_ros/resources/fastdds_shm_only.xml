<?xml version="1.0" encoding="UTF-8" ?>
<!--
  vtt_ros: keep DDS on this machine. One shared-memory transport, no builtin UDP transports, so a participant
  opens no UDP socket (no multicast discovery on the external interface). Point FASTRTPS_DEFAULT_PROFILES_FILE
  at this file (vtt_ros nodes do so themselves unless you already set it).
  The 64 MiB segment holds several full-size BEV images (512 x 512 x 12 B = 3 MiB each).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>vtt_shm_only</transport_id>
      <type>SHM</type>
      <segment_size>67108864</segment_size>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="vtt_shm_only_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>vtt_shm_only</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
