# live_view: the suite's topics on a Foxglove WebSocket server, ws://127.0.0.1:<port>
# (docs/live_view.md). Open it in the Foxglove app ("Open connection", Foxglove WebSocket)
# and import config/foxglove_layout.json once.
live_view:
  ros__parameters:
    port: 8765                        # TCP port on 127.0.0.1 (loopback only); 0 = any free port, logged
    topics: ['*']                     # fnmatch patterns of the topics offered; '*' = every topic in the graph
    exclude_topics: ['/parameter_events']   # never offered (patterns, applied after topics)
    discovery_period: 1.0             # s, how often the graph is polled for topics that come and go
    client_queue_depth: 1024          # messages buffered per client; when full its oldest are dropped
    server_name: gear_dynamics        # shown by the Foxglove app
