<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile for large images: a 128 MiB shared-memory segment (the default ~0.5 MB segment overflows with
     multi-megabyte samples and best-effort images are lost), plus UDPv4 for everything else.
     Use: export FASTDDS_DEFAULT_PROFILES_FILE=<this file> FASTRTPS_DEFAULT_PROFILES_FILE=<this file> -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>shm_big</transport_id>
        <type>SHM</type>
        <segment_size>134217728</segment_size>
        <maxMessageSize>67108864</maxMessageSize>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="tmrp_big_shm" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>shm_big</transport_id>
          <transport_id>udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
