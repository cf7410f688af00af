<?xml version="1.0" encoding="UTF-8" ?>
<!-- udp with DDS Security (DESIGN.md §9, "Secure"; the node adds the plugins and its role's files
     from --security-dir): UDPv4 only, for several hosts, or network namespaces of one host, whose
     shared memory would bypass the network. Every RTPS message is encrypted (AES-GCM-GMAC). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>flowindi_secure_udp_udp</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="flowindi_secure_udp">
      <rtps>
        <userTransports>
          <transport_id>flowindi_secure_udp_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <data_writer profile_name="flowindi_secure_udp_writer">
      <qos>
        <data_sharing>
          <kind>OFF</kind>
        </data_sharing>
      </qos>
    </data_writer>
    <data_reader profile_name="flowindi_secure_udp_reader">
      <qos>
        <data_sharing>
          <kind>OFF</kind>
        </data_sharing>
      </qos>
    </data_reader>
  </profiles>
</dds>
