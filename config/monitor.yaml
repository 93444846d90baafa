# Parameters of the monitor node.
monitor:
  ros__parameters:
    building_config: ""        # building YAML (same file as the other nodes')
    overrides: [""]            # section.key=value
    rate: 200.0                # Hz, sample rate of the state stream
    wind: true                 # the excitation includes wind (exact PSD)
    earthquake: false          # the excitation includes the stationary earthquake
    segment_length: 2048       # samples per Welch segment (0.098 Hz bins at 200 Hz)
    overlap: 0.5               # fraction
    window: hann               # scipy.signal window name
    averaging: cumulative      # or exponential
    forgetting: 0.98           # exponential averaging weight kept per segment
    publish_period: 2.0        # s (node clock)
    peak_count: 3              # identified peaks per channel
