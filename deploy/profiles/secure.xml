<?xml version="1.0" encoding="UTF-8" ?>
<!-- shm_udp with DDS Security (DESIGN.md §9, "Secure"; the node adds the plugins and its role's
     files from --security-dir): shared memory between processes of one host, UDP for the rest.
     The SHM transport carries the same protected RTPS messages as UDP, encrypted with
     AES-GCM-GMAC, so it stays. Data-sharing (zero copy) does not: a reader would take the
     sample straight from the writer's memory, past the crypto plugin, so Fast DDS 2.9 turns it
     off for protected topics, and it is off here for every topic. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>flowindi_secure_shm</transport_id>
        <type>SHM</type>
        <!-- room for several 307 kB frames in flight -->
        <segment_size>8388608</segment_size>
        <!-- Messages a reader's port holds before the transport drops them (Fast DDS: 512). A
             lockstep simulation runs several times faster than real time and does not wait for
             the recorder; with 512, a recorder starved of CPU for a fraction of a second lost
             hundreds of samples, reliable ones too (the writers keep only their latest), in 4
             of 4 loaded runs of gs_landing_integration_test. With 4096: none lost in 4 of 4. -->
        <port_queue_capacity>4096</port_queue_capacity>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>flowindi_secure_udp</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="flowindi_secure">
      <rtps>
        <userTransports>
          <transport_id>flowindi_secure_shm</transport_id>
          <transport_id>flowindi_secure_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <data_writer profile_name="flowindi_secure_writer">
      <qos>
        <data_sharing>
          <kind>OFF</kind>
        </data_sharing>
      </qos>
    </data_writer>
    <data_reader profile_name="flowindi_secure_reader">
      <qos>
        <data_sharing>
          <kind>OFF</kind>
        </data_sharing>
      </qos>
    </data_reader>
  </profiles>
</dds>
