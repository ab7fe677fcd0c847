recorder:
  ros__parameters:
    output: ''
    topics: ''
    regex: ''
    exclude_regex: ''
    max_bag_size: 0
    max_bag_duration: 0.0
    compression: none
    chunk_size: 262144
    flush_period: 0.5
    discovery_period: 0.5
    queue_depth: 10000

