<?xml version="1.0"?>
<!-- propsonar dialect: common.xml plus the two messages the acoustic wall-distance sensor needs that
     common.xml cannot say. Configuration uses the PARAM protocol and COMMAND_LONG (see src/params.rs),
     not custom messages. Message ids 53100-53101 collide with nothing in common.xml, ardupilotmega.xml
     or all.xml of the mavlink crate (tests/message_ids.rs proves it). common.xml, standard.xml and
     minimal.xml next to this file are verbatim copies from the mavlink crate (licence: COPYING). -->
<mavlink>
  <include>common.xml</include>
  <enums>
    <enum name="PROPSONAR_METHOD">
      <description>Delay estimator running on the sensor.</description>
      <entry value="0" name="PROPSONAR_METHOD_BEAM">
        <description>Beamforming method (paper, Algorithm 1).</description>
      </entry>
      <entry value="1" name="PROPSONAR_METHOD_CHANNEL">
        <description>Channel baseline: per-mic autocorrelation spectra compared between the mics.</description>
      </entry>
    </enum>
    <enum name="PROPSONAR_EXTRACTION">
      <description>Rule that turns the delay series into a distance.</description>
      <entry value="0" name="PROPSONAR_EXTRACTION_PAPER">
        <description>The paper's rule: top three delay bins, the one nearest the previous estimate.</description>
      </entry>
      <entry value="1" name="PROPSONAR_EXTRACTION_TRACKED">
        <description>Sub-sample peak interpolation, geometry-aware delay to distance, tracking.</description>
      </entry>
    </enum>
    <enum name="PROPSONAR_STATUS_FLAGS" bitmask="true">
      <description>State bits in PROPSONAR_STATUS.</description>
      <entry value="1" name="PROPSONAR_STATUS_FLAGS_DETECTED">
        <description>The last estimate found a wall echo.</description>
      </entry>
      <entry value="2" name="PROPSONAR_STATUS_FLAGS_CALIBRATED">
        <description>A free-field calibration is stored and in use.</description>
      </entry>
      <entry value="4" name="PROPSONAR_STATUS_FLAGS_CALIBRATING">
        <description>A free-field calibration is running.</description>
      </entry>
      <entry value="8" name="PROPSONAR_STATUS_FLAGS_DELAY_SERIES">
        <description>PROPSONAR_DELAY_SERIES is being streamed.</description>
      </entry>
      <entry value="16" name="PROPSONAR_STATUS_FLAGS_CLIPPING">
        <description>At least one mic clipped since the previous status message.</description>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="53100" name="PROPSONAR_STATUS">
      <description>Health and configuration of the propsonar acoustic distance sensor, sent at about 1 Hz.</description>
      <field type="uint32_t" name="uptime_ms" units="ms">Time since the sensor booted.</field>
      <field type="uint32_t" name="sample_rate_hz" units="Hz">Audio sample rate per mic.</field>
      <field type="float" name="estimate_rate_hz" units="Hz">Estimates per second over the last status period.</field>
      <field type="uint16_t" name="frame_len">Samples per mic in one estimator frame.</field>
      <field type="uint8_t" name="method" enum="PROPSONAR_METHOD">Delay estimator in use.</field>
      <field type="uint8_t" name="extraction" enum="PROPSONAR_EXTRACTION">Distance extraction rule in use.</field>
      <field type="uint8_t" name="flags" enum="PROPSONAR_STATUS_FLAGS" display="bitmask">State bits.</field>
      <field type="float" name="delay_s" units="s">Echo delay of the last estimate.</field>
      <field type="float" name="distance_m" units="m">Distance of the last estimate (best estimate even when quality is low).</field>
      <field type="uint8_t" name="quality" units="%">Quality of the last estimate, 0..100.</field>
      <field type="float" name="peak_sidelobe_db" units="dB">Peak-to-sidelobe ratio of the last delay series.</field>
      <field type="float[2]" name="mic_level_dbfs" units="dB">RMS level per mic over the last frame, dBFS (mic 0 = front).</field>
      <field type="uint32_t[2]" name="clip_count">Clipped samples per mic since boot.</field>
      <field type="uint16_t" name="cpu_load" units="d%">Estimator CPU load, 0..1000 (as SYS_STATUS.load).</field>
      <field type="uint32_t" name="dma_overruns">Audio DMA buffers lost since boot.</field>
    </message>
    <message id="53101" name="PROPSONAR_DELAY_SERIES">
      <description>A quantised slice of the current delay series, for a live delay-time heatmap. Element j of series `sequence` covers lags [first_lag + j*lag_step, first_lag + (j+1)*lag_step) in samples and holds the largest value over them; its value is value_min + data[j - offset] * (value_max - value_min) / 255. A series is total_len elements sent as one or more slices with the same sequence; a receiver rebuilds it from offset and count.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Time of the frame the series belongs to.</field>
      <field type="uint32_t" name="sample_rate_hz" units="Hz">Sample rate: lag L is L / sample_rate_hz seconds.</field>
      <field type="float" name="value_min">Value of quantisation level 0 (same for all slices of a series).</field>
      <field type="float" name="value_max">Value of quantisation level 255 (same for all slices of a series).</field>
      <field type="uint16_t" name="sequence">Series number, increments by one per transmitted series (wraps).</field>
      <field type="uint16_t" name="first_lag">Lag in samples of element 0 of the series.</field>
      <field type="uint8_t" name="lag_step">Lags per element (at least 1).</field>
      <field type="uint16_t" name="total_len">Elements in the whole series.</field>
      <field type="uint16_t" name="offset">Index in the series of data[0].</field>
      <field type="uint8_t" name="count">Valid elements in data (1..128).</field>
      <field type="uint8_t[128]" name="data">Quantised values; elements past count are 0 (MAVLink 2 truncates them on the wire).</field>
    </message>
    <message id="53102" name="PROPSONAR_RANGE">
      <description>One estimate of the propsonar sensor at full resolution, sent with each DISTANCE_SENSOR (whose distance is whole centimetres): the distance in metres as a float, its uncertainty, and, where the microphone array can measure it, the direction of the reflector's normal. One message per tracked reflector; reflector 0 is the one DISTANCE_SENSOR reports.</description>
      <field type="uint64_t" name="time_usec" units="us">Time of the estimate (end of its audio frame) since the sensor booted.</field>
      <field type="float" name="distance_m" units="m">Distance to the reflector along its normal. NaN: none detected.</field>
      <field type="float" name="distance_std_m" units="m">One standard deviation of distance_m. NaN: unknown.</field>
      <field type="float" name="delay_s" units="s">Echo delay the distance was computed from.</field>
      <field type="float" name="azimuth_rad" units="rad">Azimuth of the reflector's normal in the sensor frame (0 = the sensor's forward axis, positive to the right). NaN: the array cannot measure it (two mics).</field>
      <field type="float" name="elevation_rad" units="rad">Elevation of the reflector's normal in the sensor frame (positive up). NaN: the array cannot measure it.</field>
      <field type="float" name="angle_std_rad" units="rad">One standard deviation of the direction. NaN: unknown.</field>
      <field type="uint8_t" name="quality" units="%">Quality of the estimate, 0..100 (as DISTANCE_SENSOR.signal_quality).</field>
      <field type="uint8_t" name="orientation" enum="MAV_SENSOR_ORIENTATION">Orientation the matching DISTANCE_SENSOR reports.</field>
      <field type="uint8_t" name="reflector">Index of this reflector, 0..reflector_count-1 (0 = the one DISTANCE_SENSOR reports).</field>
      <field type="uint8_t" name="reflector_count">Reflectors tracked in this estimate.</field>
      <field type="uint8_t" name="mic_count">Microphones the estimate used.</field>
    </message>
  </messages>
</mavlink>
