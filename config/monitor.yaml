# Parameters of the monitor node.
/**:  # any node name and namespace (a key 'monitor:' is ignored under a namespace)
  ros__parameters:
    # rate, wind and earthquake default to the building YAML's excitation: section,
    # so that one file sets the scenario for all three nodes; set them here to override.
    building_config: ""        # building YAML (same file as the other nodes')
    overrides: [""]            # section.key=value
    segment_length: 2048       # samples per Welch segment (0.098 Hz bins at 200 Hz)
    overlap: 0.5               # fraction
    window: hann               # scipy.signal window name
    averaging: cumulative      # or exponential
    forgetting: 0.98           # exponential averaging weight kept per segment
    publish_period: 2.0        # s (node clock)
    peak_count: 3              # identified peaks per channel
