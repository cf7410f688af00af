<?xml version="1.0" encoding="UTF-8" ?>
<!-- The real-time pipeline on one host (DESIGN.md §7, §9): shared memory only, discovery too.
     With SHM and UDP both enabled (shm_udp, and Fast DDS's own default), Fast DDS 2.9 sends
     every sample to a same-host reader over both transports, and the reader drops the second
     copy: one DDS hop costs ~220 us instead of ~60 us on our 2-core machine (bench_latency
     BM_HopLatency). Every participant of the run must use this profile: Fast DDS announces
     a participant that also has UDP over UDP multicast only, so shm and shm_udp participants
     never discover each other, and nothing crosses hosts. A pipeline that serves a remote
     ground station stays on shm_udp. Data-sharing (zero copy) stays automatic for the camera
     frame. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>flowindi_shm_shm</transport_id>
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
    </transport_descriptors>

    <participant profile_name="flowindi_shm">
      <rtps>
        <userTransports>
          <transport_id>flowindi_shm_shm</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <data_writer profile_name="flowindi_shm_writer">
      <qos>
        <data_sharing>
          <kind>AUTOMATIC</kind>
        </data_sharing>
      </qos>
    </data_writer>
    <data_reader profile_name="flowindi_shm_reader">
      <qos>
        <data_sharing>
          <kind>AUTOMATIC</kind>
        </data_sharing>
      </qos>
    </data_reader>
  </profiles>
</dds>
